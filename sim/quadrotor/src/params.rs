//! A quadrotor's physical parameters, with two presets whose every number names its source.
//!
//! Units: SI throughout (kg, m, s, N, rad/s); positions in the body frame FLU relative to the centre of mass.

use glam::{DMat3, DMat4, DVec3, DVec4};
use serde::{Deserialize, Serialize};

use crate::G;
use crate::error::ParamError;

/// A named vehicle whose parameters come from a published source.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// AirSim's generic quadrotor (`MultiRotorParams::setupFrameGenericQuad` with `RotorParams` defaults): 1 kg,
    /// 0.2275 m arms in an X, GWS 9x5 propellers.
    #[default]
    AirsimGeneric,
    /// A Bitcraze Crazyflie 2.x: Förster, "System Identification of the Crazyflie 2.0 Nano Quadrocopter" (ETH,
    /// 2015), as RotorPy's `crazyflie_params.py` tabulates it (motor lag from Eschmann et al. 2024).
    Crazyflie,
}

impl Preset {
    pub fn params(self) -> QuadParams {
        match self {
            Self::AirsimGeneric => QuadParams::airsim_generic(),
            Self::Crazyflie => QuadParams::crazyflie(),
        }
    }

    pub fn gains(self) -> crate::Gains {
        match self {
            Self::AirsimGeneric => crate::Gains::default(),
            Self::Crazyflie => crate::Gains::crazyflie(),
        }
    }
}

/// The rigid body, its rotors and its drag.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct QuadParams {
    /// Total mass (kg).
    pub mass: f64,
    /// Inertia tensor about the centre of mass, body FLU axes (kg·m²), rows; symmetric positive definite.
    pub inertia: [[f64; 3]; 3],
    /// Rotor hub positions (m, body FLU), in the order the API numbers them (AirSim's `getRotorStates`).
    pub rotor_positions: [[f64; 3]; 4],
    /// Sign of each rotor's reaction torque about body +z (+1: the body is pushed counter-clockwise seen from
    /// above, i.e. the rotor spins clockwise).
    pub rotor_directions: [f64; 4],
    /// Thrust coefficient: thrust = `k_eta` ω² (N/(rad/s)²).
    pub k_eta: f64,
    /// Yaw-moment coefficient: torque = `k_m` ω² (N·m/(rad/s)²).
    pub k_m: f64,
    /// Rotor speed limits (rad/s).
    pub rotor_speed_min: f64,
    /// Highest rotor speed (rad/s).
    pub rotor_speed_max: f64,
    /// Motor time constant (s): ω̇ = (ω_cmd − ω) / τ.
    pub tau_m: f64,
    /// Linear body drag per body axis (N/(m/s)), on the airspeed.
    pub drag_linear: [f64; 3],
    /// Quadratic (parasitic) body drag per body axis (N/(m/s)²): −|v_a| diag(c) v_a, as RotorPy's `c_D`.
    pub drag_quadratic: [f64; 3],
    /// Rotor drag (H-force) in the rotor plane, ∝ rotor speed × local airspeed (N/(rad·m/s²)), RotorPy's `k_d`.
    pub k_d: f64,
    /// Induced-inflow drag along the rotor axis, RotorPy's `k_z` (N/(rad·m/s²)).
    pub k_z: f64,
    /// Translational lift, RotorPy's `k_h` (N/(m/s)²).
    pub k_h: f64,
    /// Blade-flapping moment, RotorPy's `k_flap` (N·m/(rad·m/s²)).
    pub k_flap: f64,
    /// Where the numbers come from (documentation, written to the resolved config).
    pub source: String,
}

impl Default for QuadParams {
    fn default() -> Self {
        Self::airsim_generic()
    }
}

/// Rotor hubs of an X frame with arms of `arm` metres, in AirSim's quad-X order: front-right, rear-left,
/// front-left, rear-right (FLU: y is left), `z` above the centre of mass.
pub fn x_frame_airsim_order(arm: f64, z: f64) -> [[f64; 3]; 4] {
    let a = arm * std::f64::consts::FRAC_1_SQRT_2;
    [[a, -a, z], [-a, a, z], [a, a, z], [-a, -a, z]]
}

impl QuadParams {
    /// AirSim's generic quad (AirLib `MultiRotorParams.hpp`, `RotorParams.hpp`):
    /// - mass 1 kg; body box 0.180 × 0.110 × 0.040 m; four motor assemblies of 0.055 kg at the arm tips, 0.025 m
    ///   above the box centre; the inertia is AirSim's own construction (box plus point masses);
    /// - rotors: C_T 0.109919, C_P 0.040164 (GWS 9x5), air 1.225 kg/m³, 0.2286 m propellers, 6396.667 rpm maximum,
    ///   so k_eta = C_T ρ D⁴ / (2π)², k_m = C_P ρ D⁵ / (2π)³ and a maximum thrust of 4.179 N per rotor;
    /// - the motor lag is AirSim's `control_signal_filter_tc` 0.005 s (AirSim filters the thrust signal; here the
    ///   rotor speed lags, RotorPy's form);
    /// - drag: AirSim's linear drag coefficient 1.3 / 4 on its drag faces (the box's and each propeller disk's
    ///   0.01 m cylinder), as 0.5 ρ C_d A per axis: a quadratic drag.
    pub fn airsim_generic() -> Self {
        let (rho, d, c_t, c_p, rpm) = (1.225, 0.2286_f64, 0.109919, 0.040164, 6396.667);
        let two_pi = std::f64::consts::TAU;
        let k_eta = c_t * rho * d.powi(4) / (two_pi * two_pi);
        let k_m = c_p * rho * d.powi(5) / two_pi.powi(3);
        let (mass, motor_mass, arm, z) = (1.0, 0.055, 0.2275, 0.025);
        let (bx, by, bz) = (0.180, 0.110, 0.040);
        let rotors = x_frame_airsim_order(arm, z);
        let box_mass = mass - 4.0 * motor_mass;
        let mut i = [
            box_mass / 12.0 * (by * by + bz * bz),
            box_mass / 12.0 * (bx * bx + bz * bz),
            box_mass / 12.0 * (bx * bx + by * by),
        ];
        for r in rotors {
            i[0] += motor_mass * (r[1] * r[1] + r[2] * r[2]);
            i[1] += motor_mass * (r[0] * r[0] + r[2] * r[2]);
            i[2] += motor_mass * (r[0] * r[0] + r[1] * r[1]);
        }
        let c_d = 1.3 / 4.0;
        let q = 0.5 * rho * c_d;
        let disk = std::f64::consts::PI * (d / 2.0).powi(2);
        let side = d * 0.01;
        Self {
            mass,
            inertia: [[i[0], 0.0, 0.0], [0.0, i[1], 0.0], [0.0, 0.0, i[2]]],
            rotor_positions: rotors,
            // AirSim: rotors 0 and 1 turn counter-clockwise, 2 and 3 clockwise.
            rotor_directions: [-1.0, -1.0, 1.0, 1.0],
            k_eta,
            k_m,
            rotor_speed_min: 0.0,
            rotor_speed_max: rpm * two_pi / 60.0,
            tau_m: 0.005,
            drag_linear: [0.0; 3],
            drag_quadratic: [
                q * (by * bz + 4.0 * side),
                q * (bx * bz + 4.0 * side),
                q * (bx * by + 4.0 * disk),
            ],
            k_d: 0.0,
            k_z: 0.0,
            k_h: 0.0,
            k_flap: 0.0,
            source: "AirSim AirLib MultiRotorParams::setupFrameGenericQuad + RotorParams defaults"
                .into(),
        }
    }

    /// A Crazyflie 2.x (Förster 2015; RotorPy `crazyflie_params.py`): 30 g, 43 mm arms, k_eta 2.3e-8, k_m 7.8e-10,
    /// rotor drag k_d 1.025e-6 and k_z 7.553e-7, rotor speeds up to 2500 rad/s, motor lag 0.072 s. Its rotor order
    /// is RotorPy's: front-left, front-right, rear-right, rear-left.
    pub fn crazyflie() -> Self {
        let a = 0.043 * std::f64::consts::FRAC_1_SQRT_2;
        Self {
            mass: 0.03,
            inertia: [[1.43e-5, 0.0, 0.0], [0.0, 1.43e-5, 0.0], [0.0, 0.0, 2.89e-5]],
            rotor_positions: [[a, a, 0.0], [a, -a, 0.0], [-a, -a, 0.0], [-a, a, 0.0]],
            rotor_directions: [1.0, -1.0, 1.0, -1.0],
            k_eta: 2.3e-8,
            k_m: 7.8e-10,
            rotor_speed_min: 0.0,
            rotor_speed_max: 2500.0,
            tau_m: 0.072,
            drag_linear: [0.0; 3],
            drag_quadratic: [0.0; 3],
            k_d: 10.2506e-7,
            k_z: 7.553e-7,
            k_h: 0.0,
            k_flap: 0.0,
            source: "Crazyflie 2.x: Foerster 2015 system identification, via RotorPy crazyflie_params.py".into(),
        }
    }

    pub fn inertia_mat(&self) -> DMat3 {
        // glam is column-major; the tensor is symmetric, but transpose for clarity.
        DMat3::from_cols_array_2d(&self.inertia).transpose()
    }

    /// The largest thrust of one rotor (N).
    pub fn max_rotor_thrust(&self) -> f64 {
        self.k_eta * self.rotor_speed_max * self.rotor_speed_max
    }

    /// The largest collective thrust (N).
    pub fn max_thrust(&self) -> f64 {
        4.0 * self.max_rotor_thrust()
    }

    /// The rotor speed at which four rotors hold the weight (rad/s).
    pub fn hover_rotor_speed(&self) -> f64 {
        (self.mass * G / (4.0 * self.k_eta)).sqrt()
    }

    /// Every field in its range, or an error naming it and the fix.
    pub fn validate(&self) -> Result<(), ParamError> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParamError::new(field, v, "must be a finite number > 0"))
            }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ParamError::new(field, v, "must be a finite number >= 0"))
            }
        };
        pos("vehicle.params.mass", self.mass)?;
        pos("vehicle.params.k_eta", self.k_eta)?;
        nonneg("vehicle.params.k_m", self.k_m)?;
        pos("vehicle.params.tau_m", self.tau_m)?;
        pos("vehicle.params.rotor_speed_max", self.rotor_speed_max)?;
        nonneg("vehicle.params.rotor_speed_min", self.rotor_speed_min)?;
        if self.rotor_speed_min >= self.rotor_speed_max {
            return Err(ParamError::new(
                "vehicle.params.rotor_speed_min",
                self.rotor_speed_min,
                "must be below rotor_speed_max",
            ));
        }
        for (k, c) in self.drag_linear.iter().enumerate() {
            nonneg(&format!("vehicle.params.drag_linear[{k}]"), *c)?;
        }
        for (k, c) in self.drag_quadratic.iter().enumerate() {
            nonneg(&format!("vehicle.params.drag_quadratic[{k}]"), *c)?;
        }
        for (name, v) in [
            ("k_d", self.k_d),
            ("k_z", self.k_z),
            ("k_h", self.k_h),
            ("k_flap", self.k_flap),
        ] {
            nonneg(&format!("vehicle.params.{name}"), v)?;
        }
        for (k, d) in self.rotor_directions.iter().enumerate() {
            if d.abs() != 1.0 {
                return Err(ParamError::new(
                    &format!("vehicle.params.rotor_directions[{k}]"),
                    d,
                    "must be +1 or -1 (the sign of the rotor's reaction torque about body +z)",
                ));
            }
        }
        let i = self.inertia;
        let symmetric = (0..3)
            .all(|r| (0..3).all(|c| (i[r][c] - i[c][r]).abs() <= 1e-12 * i[r][r].abs().max(1e-30)));
        // Sylvester's criterion: the leading principal minors are all positive.
        let m1 = i[0][0];
        let m2 = i[0][0] * i[1][1] - i[0][1] * i[1][0];
        let m3 = self.inertia_mat().determinant();
        let finite = i.iter().flatten().all(|v| v.is_finite());
        if !(symmetric && finite && m1 > 0.0 && m2 > 0.0 && m3 > 0.0) {
            return Err(ParamError::new(
                "vehicle.params.inertia",
                format!("{i:?}"),
                "must be a symmetric positive-definite 3x3 tensor (kg m^2): check the diagonal is positive and the \
                 products of inertia are small",
            ));
        }
        if self.allocation().determinant().abs() < 1e-18 {
            return Err(ParamError::new(
                "vehicle.params.rotor_positions",
                format!("{:?}", self.rotor_positions),
                "the rotors cannot produce independent roll, pitch and yaw torques: place them in an X or + \
                 around the centre of mass, with diagonal rotors turning the same way",
            ));
        }
        let weight = self.mass * G;
        if self.max_thrust() <= weight {
            return Err(ParamError::new(
                "vehicle.params.mass",
                self.mass,
                &format!(
                    "the rotors' maximum thrust {:.3} N cannot hold the weight {weight:.3} N: lower the mass or \
                     raise k_eta / rotor_speed_max",
                    self.max_thrust()
                ),
            ));
        }
        Ok(())
    }

    /// The control allocation: rotor thrusts (N) → [collective thrust (N), roll, pitch, yaw torques (N·m, body)].
    /// Torques: r_i × (0, 0, f_i) = (y_i f_i, −x_i f_i, 0), and the reaction torque `dir_i k_m / k_eta f_i`.
    pub fn allocation(&self) -> DMat4 {
        let k = self.k_m / self.k_eta;
        let col = |i: usize| {
            let r = self.rotor_positions[i];
            DVec4::new(1.0, r[1], -r[0], self.rotor_directions[i] * k)
        };
        DMat4::from_cols(col(0), col(1), col(2), col(3))
    }

    pub fn rotor_positions_vec(&self) -> [DVec3; 4] {
        self.rotor_positions.map(DVec3::from_array)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn airsim_generic_matches_airsims_own_figures() {
        let p = QuadParams::airsim_generic();
        // RotorParams.hpp: max_thrust 4.179446268 N, max_torque 0.055562 N m, 6396.667 rpm.
        assert!(
            (p.max_rotor_thrust() - 4.179446268).abs() < 1e-4,
            "{}",
            p.max_rotor_thrust()
        );
        let max_torque = p.k_m * p.rotor_speed_max.powi(2);
        assert!((max_torque - 0.055562).abs() < 1e-5, "{max_torque}");
        p.validate().unwrap();
        // Hover needs about 59 % of the maximum thrust.
        let frac = p.mass * G / p.max_thrust();
        assert!((0.55..0.62).contains(&frac), "{frac}");
        QuadParams::crazyflie().validate().unwrap();
    }

    #[test]
    fn allocation_maps_hover_to_pure_thrust() {
        let p = QuadParams::airsim_generic();
        let f = DVec4::splat(p.mass * G / 4.0);
        let w = p.allocation() * f;
        assert!((w.x - p.mass * G).abs() < 1e-12);
        assert!(
            w.y.abs() < 1e-12 && w.z.abs() < 1e-12 && w.w.abs() < 1e-12,
            "{w}"
        );
    }

    #[test]
    fn bad_parameters_name_their_field() {
        let mut p = QuadParams::airsim_generic();
        p.mass = 0.0;
        assert_eq!(p.validate().unwrap_err().field(), "vehicle.params.mass");
        let mut p = QuadParams::airsim_generic();
        p.inertia[0][0] = -1e-3;
        assert_eq!(p.validate().unwrap_err().field(), "vehicle.params.inertia");
        let mut p = QuadParams::airsim_generic();
        p.inertia[0][1] = 1.0;
        assert_eq!(p.validate().unwrap_err().field(), "vehicle.params.inertia");
        let mut p = QuadParams::airsim_generic();
        p.mass = 2.0;
        let e = p.validate().unwrap_err();
        assert_eq!(e.field(), "vehicle.params.mass");
        assert!(e.to_string().contains("maximum thrust"), "{e}");
        let mut p = QuadParams::airsim_generic();
        p.rotor_directions = [1.0; 4];
        assert_eq!(
            p.validate().unwrap_err().field(),
            "vehicle.params.rotor_positions"
        );
    }
}
