//! The one place where AirSim's NED frames meet the scene's ENU frame (`shared/design/airsim-rpc.md` §8).
//!
//! * Scene: metric ENU (x east, y north, z up); bodies FLU (x forward, y left, z up); heading ψ_enu counter-clockwise
//!   from east.
//! * AirSim: NED (x north, y east, z down); bodies FRD; yaw ψ_ned clockwise from north. Global NED has its origin at
//!   PlayerStart (the scene point `origin_enu`); each vehicle's local NED has its origin at its spawn point, axes
//!   parallel to global.

use glam::{DQuat, DVec3};

/// ENU vector -> NED vector: `(n, e, d) = (y, x, -z)`.
pub fn enu_to_ned(v: DVec3) -> DVec3 {
    DVec3::new(v.y, v.x, -v.z)
}

/// NED vector -> ENU vector (the same swap, its own inverse).
pub fn ned_to_enu(v: DVec3) -> DVec3 {
    DVec3::new(v.y, v.x, -v.z)
}

/// `q_P`: the rotation taking ENU axes to NED axes (w 0, x 1/√2, y 1/√2, z 0).
fn q_p() -> DQuat {
    DQuat::from_xyzw(
        std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
    )
}

/// `q_F`: FLU <-> FRD body axes (w 0, x 1, y 0, z 0).
fn q_f() -> DQuat {
    DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0)
}

/// Body attitude: FLU->ENU rotation -> FRD->NED rotation, `q_ned_frd = q_P ⊗ q_enu_flu ⊗ q_F`.
pub fn attitude_enu_to_ned(q_enu_flu: DQuat) -> DQuat {
    (q_p() * q_enu_flu * q_f()).normalize()
}

/// FRD->NED rotation -> FLU->ENU rotation.
pub fn attitude_ned_to_enu(q_ned_frd: DQuat) -> DQuat {
    (q_p().conjugate() * q_ned_frd * q_f().conjugate()).normalize()
}

/// Heading: `ψ_ned = π/2 − ψ_enu`.
pub fn yaw_enu_to_ned(psi_enu: f64) -> f64 {
    wrap(std::f64::consts::FRAC_PI_2 - psi_enu)
}

pub fn yaw_ned_to_enu(psi_ned: f64) -> f64 {
    wrap(std::f64::consts::FRAC_PI_2 - psi_ned)
}

/// Body rates: `(p, q, r)_frd = (ωx, −ωy, −ωz)_flu`.
pub fn rates_flu_to_frd(w: DVec3) -> DVec3 {
    DVec3::new(w.x, -w.y, -w.z)
}

/// Body rates: `(ωx, ωy, ωz)_flu = (p, −q, −r)_frd` (the same swap, its own inverse).
pub fn rates_frd_to_flu(w: DVec3) -> DVec3 {
    DVec3::new(w.x, -w.y, -w.z)
}

/// AirSim's roll, pitch (FRD) and yaw (NED) Euler angles (ZYX, radians) -> the scene's roll, pitch (FLU) and yaw
/// (ENU), through the attitude they describe.
pub fn euler_ned_to_enu(roll: f64, pitch: f64, yaw: f64) -> (f64, f64, f64) {
    let q_ned = DQuat::from_euler(glam::EulerRot::ZYX, yaw, pitch, roll);
    let (y, p, r) = attitude_ned_to_enu(q_ned).to_euler(glam::EulerRot::ZYX);
    (r, p, y)
}

/// The FLU->ENU attitude of a level body heading `psi_enu`.
pub fn level_attitude_enu(psi_enu: f64) -> DQuat {
    DQuat::from_rotation_z(psi_enu)
}

/// Yaw (NED, rad) of a FRD->NED attitude.
pub fn yaw_of_ned(q: DQuat) -> f64 {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = (a + std::f64::consts::PI) % t;
    if a < 0.0 {
        a += t;
    }
    a - std::f64::consts::PI
}

/// Positions: global NED (from PlayerStart at `origin_enu`) <-> scene ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NedFrame {
    pub origin_enu: DVec3,
}

impl NedFrame {
    pub fn global_ned(&self, p_enu: DVec3) -> DVec3 {
        enu_to_ned(p_enu - self.origin_enu)
    }

    pub fn enu(&self, p_global_ned: DVec3) -> DVec3 {
        self.origin_enu + ned_to_enu(p_global_ned)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nose_east_is_yaw_90() {
        let q = attitude_enu_to_ned(level_attitude_enu(0.0));
        assert!((yaw_of_ned(q) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!((yaw_enu_to_ned(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // Nose north in ENU (ψ 90°) is yaw 0 in NED.
        let q = attitude_enu_to_ned(level_attitude_enu(std::f64::consts::FRAC_PI_2));
        assert!(yaw_of_ned(q).abs() < 1e-9);
        // The body's forward axis maps consistently: FLU x rotated to ENU, then to NED, equals FRD x rotated to NED.
        for psi in [0.3, -2.0, 3.0] {
            let q_enu = level_attitude_enu(psi);
            let fwd_ned = enu_to_ned(q_enu * DVec3::X);
            let q_ned = attitude_enu_to_ned(q_enu);
            assert!((q_ned * DVec3::X - fwd_ned).length() < 1e-9);
            assert!(
                (q_ned * DVec3::Z - DVec3::Z).length() < 1e-9,
                "FRD z is down = NED z"
            );
        }
    }

    #[test]
    fn euler_angles_keep_roll_and_flip_pitch() {
        // A pure roll is the same rotation in both bodies; a pitch flips sign (FRD y is FLU −y); yaw maps as
        // headings do.
        for (r, p, y) in [(0.2, 0.0, 0.0), (0.0, 0.3, 0.0), (0.1, -0.2, 1.0)] {
            let (re, pe, ye) = euler_ned_to_enu(r, p, y);
            assert!((re - r).abs() < 1e-9, "{re} {r}");
            assert!((pe + p).abs() < 1e-9, "{pe} {p}");
            assert!((ye - yaw_ned_to_enu(y)).abs() < 1e-9, "{ye}");
        }
    }

    #[test]
    fn round_trips_are_exact() {
        let f = NedFrame {
            origin_enu: DVec3::new(3.0, -2.0, 1.5),
        };
        let mut s = 1u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200 {
            let p = DVec3::new(r(), r(), r()) * 100.0;
            assert!((f.enu(f.global_ned(p)) - p).length() < 1e-9);
            let q = DQuat::from_xyzw(r(), r(), r(), r()).normalize();
            let back = attitude_ned_to_enu(attitude_enu_to_ned(q));
            assert!(back.dot(q).abs() > 1.0 - 1e-12);
            let psi = r() * 3.0;
            assert!((yaw_ned_to_enu(yaw_enu_to_ned(psi)) - psi).abs() < 1e-9);
        }
        assert_eq!(
            enu_to_ned(DVec3::new(1.0, 2.0, 3.0)),
            DVec3::new(2.0, 1.0, -3.0)
        );
    }
}
