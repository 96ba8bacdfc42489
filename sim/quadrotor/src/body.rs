//! The rigid body: state, the wrench of rotors and drag, the state derivative, one RK4 step, ground contact.
//!
//! Equations (world ENU, body FLU, R = the attitude rotating body into world):
//! - ṗ = v; v̇ = g + R F_b / m;
//! - q̇ = ½ q ⊗ (ω, 0); ω̇ = I⁻¹ (M_b − ω × I ω);
//! - ω̇_i = (ω_cmd,i − ω_i) / τ_m for each rotor, with ω_cmd clamped to the rotor's speed range;
//! - F_b = Σ_i (T_i e_z + H_i) + D, M_b = Σ_i r_i × (T_i e_z + H_i) + Σ_i (dir_i k_m ω_i² e_z + M_flap,i), where for
//!   the airspeed v_a = Rᵀ(v − wind) and each hub's local airspeed u_i = v_a + ω × r_i:
//!   T_i = k_eta ω_i² + k_h (u_i,x² + u_i,y²), H_i = −ω_i diag(k_d, k_d, k_z) u_i, M_flap,i = −k_flap ω_i (u_i × e_z),
//!   D = −|v_a| diag(c_quad) v_a − diag(c_lin) v_a.
//!
//! This is RotorPy's `Multirotor` model (aero on) with a linear body drag added; the peer test checks it.

use glam::{DMat3, DQuat, DVec3};

use crate::G;
use crate::params::QuadParams;

/// A vehicle's full state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position of the centre of mass (world ENU, m).
    pub p: DVec3,
    /// Velocity (world ENU, m/s).
    pub v: DVec3,
    /// Attitude: body FLU → world ENU.
    pub q: DQuat,
    /// Angular velocity (body FLU, rad/s).
    pub w: DVec3,
    /// Rotor speeds (rad/s), in the parameters' rotor order.
    pub rotors: [f64; 4],
}

impl BodyState {
    /// At rest at `p` with heading `yaw` (rad, counter-clockwise from east), rotors at `rotor_speed`.
    pub fn at_rest(p: DVec3, yaw: f64, rotor_speed: f64) -> Self {
        Self {
            p,
            v: DVec3::ZERO,
            q: DQuat::from_rotation_z(yaw),
            w: DVec3::ZERO,
            rotors: [rotor_speed; 4],
        }
    }

    /// Roll, pitch, yaw (rad): the ZYX Euler angles of the FLU body in ENU.
    pub fn euler(&self) -> (f64, f64, f64) {
        let (yaw, pitch, roll) = self.q.to_euler(glam::EulerRot::ZYX);
        (roll, pitch, yaw)
    }
}

/// The forces and torques on the body (body FLU), as [`wrench`] computes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    pub force: DVec3,
    pub torque: DVec3,
    /// Each rotor's thrust along body z (N).
    pub thrusts: [f64; 4],
    /// Each rotor's reaction torque about body z (N·m).
    pub torques: [f64; 4],
}

/// Parameters the derivative reads, precomputed once (inverse inertia, vectors).
#[derive(Debug, Clone, Copy)]
pub struct Body {
    pub mass: f64,
    pub inertia: DMat3,
    pub inv_inertia: DMat3,
    pub rotors: [DVec3; 4],
    pub dirs: [f64; 4],
    pub k_eta: f64,
    pub k_m: f64,
    pub k_d: f64,
    pub k_z: f64,
    pub k_h: f64,
    pub k_flap: f64,
    pub inv_tau: f64,
    pub c_lin: DVec3,
    pub c_quad: DVec3,
    pub speed_min: f64,
    pub speed_max: f64,
    /// Whether any aerodynamic term beyond the thrust is non-zero (skips the per-rotor airspeeds when not).
    aero: bool,
}

impl Body {
    pub fn new(p: &QuadParams) -> Self {
        let inertia = p.inertia_mat();
        let c_lin = DVec3::from_array(p.drag_linear);
        let c_quad = DVec3::from_array(p.drag_quadratic);
        Self {
            mass: p.mass,
            inertia,
            inv_inertia: inertia.inverse(),
            rotors: p.rotor_positions_vec(),
            dirs: p.rotor_directions,
            k_eta: p.k_eta,
            k_m: p.k_m,
            k_d: p.k_d,
            k_z: p.k_z,
            k_h: p.k_h,
            k_flap: p.k_flap,
            inv_tau: 1.0 / p.tau_m,
            c_lin,
            c_quad,
            speed_min: p.rotor_speed_min,
            speed_max: p.rotor_speed_max,
            aero: p.k_d != 0.0 || p.k_z != 0.0 || p.k_h != 0.0 || p.k_flap != 0.0,
        }
    }

    /// The wrench at rotor speeds `rotors`, body rates `w`, body-frame airspeed `va`.
    #[inline]
    pub fn wrench(&self, rotors: &[f64; 4], w: DVec3, va: DVec3) -> Wrench {
        let mut force = -va.length() * self.c_quad * va - self.c_lin * va;
        let mut torque = DVec3::ZERO;
        let mut thrusts = [0.0; 4];
        let mut torques = [0.0; 4];
        for i in 0..4 {
            let om = rotors[i];
            let om2 = om * om;
            let r = self.rotors[i];
            let mut f = DVec3::new(0.0, 0.0, self.k_eta * om2);
            if self.aero {
                let u = va + w.cross(r);
                f.z += self.k_h * (u.x * u.x + u.y * u.y);
                f -= om * DVec3::new(self.k_d * u.x, self.k_d * u.y, self.k_z * u.z);
                // −k_flap ω (u × e_z) = −k_flap ω (u_y, −u_x, 0)
                torque -= self.k_flap * om * DVec3::new(u.y, -u.x, 0.0);
            }
            thrusts[i] = f.z;
            torques[i] = self.dirs[i] * self.k_m * om2;
            force += f;
            torque += r.cross(f) + DVec3::new(0.0, 0.0, torques[i]);
        }
        Wrench {
            force,
            torque,
            thrusts,
            torques,
        }
    }

    /// The state derivative under commanded rotor speeds `cmd` (already clamped) and `wind` (world, m/s).
    #[inline]
    fn derivative(&self, s: &BodyState, cmd: &[f64; 4], wind: DVec3) -> BodyState {
        let rot = DMat3::from_quat(s.q);
        let va = rot.transpose() * (s.v - wind);
        let wr = self.wrench(&s.rotors, s.w, va);
        let v_dot = DVec3::new(0.0, 0.0, -G) + rot * wr.force / self.mass;
        let w_dot = self.inv_inertia * (wr.torque - s.w.cross(self.inertia * s.w));
        let q_dot = s.q * DQuat::from_xyzw(s.w.x, s.w.y, s.w.z, 0.0) * 0.5;
        let mut r_dot = [0.0; 4];
        for i in 0..4 {
            r_dot[i] = (cmd[i] - s.rotors[i]) * self.inv_tau;
        }
        BodyState {
            p: s.v,
            v: v_dot,
            q: q_dot,
            w: w_dot,
            rotors: r_dot,
        }
    }

    /// Clamp commanded rotor speeds to the rotor's range.
    #[inline]
    pub fn clamp(&self, cmd: [f64; 4]) -> [f64; 4] {
        cmd.map(|c| c.clamp(self.speed_min, self.speed_max))
    }

    /// One classical RK4 step of `dt` seconds with `cmd` held; the quaternion is renormalised after it.
    #[inline]
    pub fn step(&self, s: &mut BodyState, cmd: &[f64; 4], wind: DVec3, dt: f64) {
        let cmd = self.clamp(*cmd);
        let k1 = self.derivative(s, &cmd, wind);
        let k2 = self.derivative(&axpy(s, &k1, 0.5 * dt), &cmd, wind);
        let k3 = self.derivative(&axpy(s, &k2, 0.5 * dt), &cmd, wind);
        let k4 = self.derivative(&axpy(s, &k3, dt), &cmd, wind);
        let h = dt / 6.0;
        s.p += h * (k1.p + 2.0 * k2.p + 2.0 * k3.p + k4.p);
        s.v += h * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v);
        s.q = (s.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * h).normalize();
        s.w += h * (k1.w + 2.0 * k2.w + 2.0 * k3.w + k4.w);
        for i in 0..4 {
            s.rotors[i] +=
                h * (k1.rotors[i] + 2.0 * k2.rotors[i] + 2.0 * k3.rotors[i] + k4.rotors[i]);
        }
    }

    /// Ground contact at height `ground` (world z, m), after a step: the ground stops the body going through it;
    /// while the rotors cannot lift it, it rests (level, no rates) and friction holds it in place. Returns whether
    /// the vehicle is resting on the ground.
    #[inline]
    pub fn ground_contact(&self, s: &mut BodyState, ground: f64) -> bool {
        if s.p.z > ground {
            return false;
        }
        s.p.z = ground;
        let lift: f64 = s.rotors.iter().map(|om| self.k_eta * om * om).sum();
        let lifting = lift * DMat3::from_quat(s.q).z_axis.z > self.mass * G;
        if s.v.z < 0.0 {
            s.v.z = 0.0;
        }
        if !lifting {
            // Resting: level on the ground, keeping its heading.
            let (yaw, _, _) = s.q.to_euler(glam::EulerRot::ZYX);
            s.q = DQuat::from_rotation_z(yaw);
            s.w = DVec3::ZERO;
            s.v = DVec3::ZERO;
        }
        !lifting
    }
}

/// `s + h k`, for the RK4 stages (the quaternion is not renormalised inside a step).
#[inline]
fn axpy(s: &BodyState, k: &BodyState, h: f64) -> BodyState {
    let mut r = *s;
    r.p += h * k.p;
    r.v += h * k.v;
    r.q = s.q + k.q * h;
    r.w += h * k.w;
    for i in 0..4 {
        r.rotors[i] += h * k.rotors[i];
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_holds_still() {
        let p = QuadParams::airsim_generic();
        let b = Body::new(&p);
        let om = p.hover_rotor_speed();
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.3, om);
        for _ in 0..2000 {
            b.step(&mut s, &[om; 4], DVec3::ZERO, 1e-3);
        }
        assert!(
            (s.p - DVec3::new(0.0, 0.0, 10.0)).length() < 1e-9,
            "{:?}",
            s.p
        );
        assert!(s.w.length() < 1e-9);
    }

    #[test]
    fn falls_follow_newton_with_and_without_drag() {
        let p = QuadParams::airsim_generic();
        let b = Body::new(&p);
        // Rotors stopped: a fall under quadratic drag, z(t) = z0 − ln(cosh(t √(g k))) / k with k = c_z / m.
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 100.0), 0.0, 0.0);
        for _ in 0..1000 {
            b.step(&mut s, &[0.0; 4], DVec3::ZERO, 1e-3);
        }
        let k = p.drag_quadratic[2] / p.mass;
        let fall = (1.0 * (G * k).sqrt()).cosh().ln() / k;
        assert!(
            (s.p.z - (100.0 - fall)).abs() < 1e-6,
            "{} vs {}",
            s.p.z,
            100.0 - fall
        );
        // No drag: exactly g t² / 2.
        let mut q = p.clone();
        q.drag_quadratic = [0.0; 3];
        let b = Body::new(&q);
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 100.0), 0.0, 0.0);
        for _ in 0..1000 {
            b.step(&mut s, &[0.0; 4], DVec3::ZERO, 1e-3);
        }
        assert!((s.p.z - (100.0 - G / 2.0)).abs() < 1e-9, "{}", s.p.z);
    }

    #[test]
    fn a_rotor_imbalance_rolls_the_body_the_right_way() {
        let p = QuadParams::airsim_generic();
        let b = Body::new(&p);
        let om = p.hover_rotor_speed();
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.0, om);
        // The right-hand rotors (FLU y < 0: 0 and 3) faster: τ_x = Σ y_i f_i < 0, the right side rises.
        let cmd = [om * 1.01, om, om, om * 1.01];
        for _ in 0..100 {
            b.step(&mut s, &cmd, DVec3::ZERO, 1e-3);
        }
        assert!(s.w.x < 0.0, "{:?}", s.w);
        // Faster clockwise rotors (dir +1: 2, 3) push the body counter-clockwise: yaw rate > 0.
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.0, om);
        let cmd = [om, om, om * 1.01, om * 1.01];
        for _ in 0..100 {
            b.step(&mut s, &cmd, DVec3::ZERO, 1e-3);
        }
        assert!(s.w.z > 0.0, "{:?}", s.w);
    }

    #[test]
    fn ground_holds_a_resting_vehicle() {
        let p = QuadParams::airsim_generic();
        let b = Body::new(&p);
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 0.05), 0.0, 0.0);
        for _ in 0..1000 {
            b.step(&mut s, &[0.0; 4], DVec3::ZERO, 1e-3);
            b.ground_contact(&mut s, 0.0);
        }
        assert_eq!(s.p.z, 0.0);
        assert_eq!(s.v, DVec3::ZERO);
    }

    #[test]
    fn wind_pushes_a_hovering_body_downwind() {
        let p = QuadParams::airsim_generic();
        let b = Body::new(&p);
        let om = p.hover_rotor_speed();
        let mut s = BodyState::at_rest(DVec3::new(0.0, 0.0, 10.0), 0.0, om);
        for _ in 0..500 {
            b.step(&mut s, &[om; 4], DVec3::new(5.0, 0.0, 0.0), 1e-3);
        }
        assert!(s.v.x > 0.0, "{:?}", s.v);
    }
}
