//! 3GPP TR 36.777 Annex B: aerial-UE line-of-sight probability, path loss and shadowing
//! (UMa-AV, UMi-AV, RMa-AV). `h` is the UAV height in metres, distances in metres, `fc` in GHz.
//! Below the aerial range (h ≤ 22.5 m for UMa/UMi, ≤ 10 m for RMa) the formulas are evaluated at the lower bound
//! of their range (a simplification of the TR 38.901 terrestrial fallback).

use serde::{Deserialize, Serialize};

use crate::pathloss::free_space_db;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AerialScenario {
    UmaAv,
    UmiAv,
    RmaAv,
}

/// `(p1, d1)` of the LOS probability, or None where LOS is certain at this height.
fn p1_d1(s: AerialScenario, h: f64) -> Option<(f64, f64)> {
    let lh = h.log10();
    match s {
        AerialScenario::UmaAv => {
            (h <= 100.0).then(|| (4300.0 * lh - 3800.0, (460.0 * lh - 700.0).max(18.0)))
        }
        AerialScenario::UmiAv => Some((233.98 * lh - 0.95, (294.05 * lh - 432.94).max(18.0))),
        AerialScenario::RmaAv => (h <= 40.0).then(|| {
            (
                (15021.0 * lh - 16053.0).max(1000.0),
                (1350.8 * lh - 1602.0).max(18.0),
            )
        }),
    }
}

fn clamp_h(s: AerialScenario, h: f64) -> f64 {
    match s {
        AerialScenario::UmaAv | AerialScenario::UmiAv => h.clamp(22.5, 300.0),
        AerialScenario::RmaAv => h.clamp(10.0, 300.0),
    }
}

/// `P_LOS = 1` for `d_2D ≤ d1`, else `d1/d_2D + e^{−d_2D/p1}(1 − d1/d_2D)`.
pub fn tr36777_los_probability(s: AerialScenario, d2d_m: f64, h_m: f64) -> f64 {
    let h = clamp_h(s, h_m);
    match p1_d1(s, h) {
        None => 1.0,
        Some((p1, d1)) => {
            if d2d_m <= d1 {
                1.0
            } else {
                d1 / d2d_m + (-d2d_m / p1).exp() * (1.0 - d1 / d2d_m)
            }
        }
    }
}

pub fn tr36777_path_loss_db(
    s: AerialScenario,
    los: bool,
    d3d_m: f64,
    h_m: f64,
    fc_ghz: f64,
) -> f64 {
    let h = clamp_h(s, h_m);
    let lh = h.log10();
    let ld = d3d_m.max(1.0).log10();
    let lf = fc_ghz.log10();
    let fs = 20.0 * (40.0 * std::f64::consts::PI * fc_ghz / 3.0).log10();
    let los_pl = match s {
        AerialScenario::UmaAv => 28.0 + 22.0 * ld + 20.0 * lf,
        AerialScenario::UmiAv => {
            free_space_db(d3d_m, fc_ghz).max(30.9 + (22.25 - 0.5 * lh) * ld + 20.0 * lf)
        }
        AerialScenario::RmaAv => (23.9 - 1.8 * lh).max(20.0) * ld + fs,
    };
    if los {
        return los_pl;
    }
    match s {
        AerialScenario::UmaAv => -17.5 + (46.0 - 7.0 * lh) * ld + fs,
        AerialScenario::UmiAv => los_pl.max(32.4 + (43.2 - 7.6 * lh) * ld + 20.0 * lf),
        AerialScenario::RmaAv => los_pl.max(-12.0 + (35.0 - 5.3 * lh) * ld + fs),
    }
}

pub fn tr36777_shadow_sigma_db(s: AerialScenario, los: bool, h_m: f64) -> f64 {
    let h = clamp_h(s, h_m);
    match (s, los) {
        (AerialScenario::UmaAv, true) => 4.64 * (-0.0066 * h).exp(),
        (AerialScenario::UmaAv, false) => 6.0,
        (AerialScenario::UmiAv, true) => (5.0 * (-0.01 * h).exp()).max(2.0),
        (AerialScenario::UmiAv, false) => 8.0,
        (AerialScenario::RmaAv, true) => 4.2 * (-0.0046 * h).exp(),
        (AerialScenario::RmaAv, false) => 6.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn design_note_oracles() {
        let (p1, d1) = p1_d1(AerialScenario::UmaAv, 50.0).unwrap();
        assert!((p1 - 3505.5).abs() < 0.1, "{p1}");
        assert!((d1 - 81.5).abs() < 0.1, "{d1}");
        assert_eq!(
            tr36777_los_probability(AerialScenario::UmaAv, 50.0, 50.0),
            1.0
        );
        assert_eq!(
            tr36777_los_probability(AerialScenario::UmaAv, 81.0, 50.0),
            1.0
        );
        let p = tr36777_los_probability(AerialScenario::UmaAv, 500.0, 50.0);
        assert!(p > 0.0 && p < 1.0);
        assert_eq!(
            tr36777_los_probability(AerialScenario::UmaAv, 5000.0, 150.0),
            1.0
        ); // 100 < h ≤ 300
        let pl = tr36777_path_loss_db(AerialScenario::UmaAv, true, 100.0, 50.0, 2.0);
        assert!((pl - 78.0206).abs() < 1e-3, "{pl}"); // 28 + 44 + 6.02
    }

    #[test]
    fn nlos_is_worse_than_los() {
        for s in [
            AerialScenario::UmaAv,
            AerialScenario::UmiAv,
            AerialScenario::RmaAv,
        ] {
            let los = tr36777_path_loss_db(s, true, 500.0, 60.0, 2.0);
            let nlos = tr36777_path_loss_db(s, false, 500.0, 60.0, 2.0);
            assert!(nlos >= los, "{s:?}: {nlos} < {los}");
            assert!(tr36777_shadow_sigma_db(s, true, 60.0) > 0.0);
        }
    }
}
