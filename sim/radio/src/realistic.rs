//! The realistic channel: path loss (log-distance or TR 36.777) + shadowing + Rician fading + thermal noise, with
//! line of sight from the 3GPP probability or from the site geometry.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::fading::rician_amplitude;
use crate::noise::{dbm_to_mw, mw_to_dbm, thermal_noise_dbm};
use crate::pathloss::LogDistance;
use crate::tr36777::{
    AerialScenario, tr36777_los_probability, tr36777_path_loss_db, tr36777_shadow_sigma_db,
};

/// How line of sight is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LosMode {
    /// TR 36.777 LOS probability (no geometry).
    Probabilistic,
    /// Ray cast against the site mesh (the default when a site is loaded); the caller passes the result.
    Raycast,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "path_loss", rename_all = "snake_case", deny_unknown_fields)]
pub enum PathLossModel {
    /// Log-distance with shadowing; NLOS adds `nlos_extra_db`.
    LogDistance {
        #[serde(flatten)]
        law: LogDistance,
        nlos_extra_db: f64,
    },
    /// TR 36.777 aerial formulas for `scenario`.
    Tr36777 { scenario: AerialScenario },
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RealisticChannel {
    /// The path-loss model (3GPP TR 36.777 aerial, or log-distance fitted by `fit-channel`).
    pub model: PathLossModel,
    /// Carrier frequency (GHz).
    pub fc_ghz: f64,
    /// Transmit power (dBm).
    pub tx_power_dbm: f64,
    /// Sum of the transmit and receive antenna gains (dB).
    pub antenna_gains_db: f64,
    /// Channel bandwidth (Hz), for the thermal noise.
    pub bandwidth_hz: f64,
    /// Receiver noise figure (dB).
    pub noise_figure_db: f64,
    /// Rician K factor (dB) of LOS links; NLOS links fade as Rayleigh (K = 0).
    pub rician_k_db: f64,
    /// Rician small-scale fading on each link (K factor `rician_k_db`).
    pub fading: bool,
    /// Line of sight: from the path-loss model's probability, or from the site's geometry.
    pub los: LosMode,
}

impl Default for RealisticChannel {
    fn default() -> Self {
        Self {
            model: PathLossModel::LogDistance {
                law: LogDistance::default(),
                nlos_extra_db: 20.0,
            },
            fc_ghz: 2.4,
            tx_power_dbm: 20.0,
            antenna_gains_db: 0.0,
            bandwidth_hz: 1e6,
            noise_figure_db: 7.0,
            rician_k_db: 10.0,
            fading: true,
            los: LosMode::Probabilistic,
        }
    }
}

impl RealisticChannel {
    /// Received power (dBm) over one link. `los`: the geometric verdict in `Raycast` mode (ignored otherwise).
    pub fn rx_power_dbm<R: Rng + ?Sized>(
        &self,
        tx: [f64; 3],
        rx: [f64; 3],
        los: Option<bool>,
        rng: &mut R,
    ) -> f64 {
        let d2d = ((tx[0] - rx[0]).powi(2) + (tx[1] - rx[1]).powi(2)).sqrt();
        let d3d = (d2d * d2d + (tx[2] - rx[2]).powi(2)).sqrt().max(0.1);
        let h = tx[2].max(rx[2]);
        let is_los = match (self.los, los) {
            (LosMode::Raycast, Some(v)) => v,
            _ => match self.model {
                PathLossModel::Tr36777 { scenario } => {
                    rng.random::<f64>() < tr36777_los_probability(scenario, d2d, h)
                }
                PathLossModel::LogDistance { .. } => true,
            },
        };
        let pl = match self.model {
            PathLossModel::LogDistance { law, nlos_extra_db } => {
                law.sample_db(d3d, rng) + if is_los { 0.0 } else { nlos_extra_db }
            }
            PathLossModel::Tr36777 { scenario } => {
                let sigma = tr36777_shadow_sigma_db(scenario, is_los, h);
                tr36777_path_loss_db(scenario, is_los, d3d, h, self.fc_ghz)
                    + Normal::new(0.0, sigma).expect("sigma > 0").sample(rng)
            }
        };
        let fade_db = if self.fading {
            let k = if is_los {
                10f64.powf(self.rician_k_db / 10.0)
            } else {
                0.0
            };
            let r = rician_amplitude(k, rng);
            20.0 * r.max(1e-6).log10()
        } else {
            0.0
        };
        self.tx_power_dbm + self.antenna_gains_db - pl + fade_db
    }

    pub fn noise_dbm(&self) -> f64 {
        thermal_noise_dbm(self.bandwidth_hz, self.noise_figure_db)
    }

    /// SINR (dB) from the wanted signal and interferer powers (dBm).
    pub fn sinr_db(&self, signal_dbm: f64, interferers_dbm: impl IntoIterator<Item = f64>) -> f64 {
        self.sinr_db_with(signal_dbm, interferers_dbm.into_iter().map(dbm_to_mw).sum())
    }

    /// SINR (dB) from the wanted signal (dBm) and the summed interference at the receiver (mW): compute the
    /// interference once per receiver, then every link to it.
    pub fn sinr_db_with(&self, signal_dbm: f64, interference_mw: f64) -> f64 {
        signal_dbm - mw_to_dbm(dbm_to_mw(self.noise_dbm()) + interference_mw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn snr_falls_with_distance_and_blocked_links_are_weaker() {
        let ch = RealisticChannel {
            fading: false,
            ..Default::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mean = |d: f64, los: bool, rng: &mut rand_chacha::ChaCha8Rng| {
            let ch = RealisticChannel {
                los: LosMode::Raycast,
                ..ch
            };
            (0..2000)
                .map(|_| ch.rx_power_dbm([0.0, 0.0, 10.0], [d, 0.0, 10.0], Some(los), rng))
                .sum::<f64>()
                / 2000.0
        };
        let near = mean(10.0, true, &mut rng);
        let far = mean(100.0, true, &mut rng);
        assert!(
            (near - far - 20.0).abs() < 0.5,
            "n = 2: 20 dB per decade, got {}",
            near - far
        );
        assert!(mean(10.0, false, &mut rng) < near - 15.0);
        let snr = ch.sinr_db(near, []);
        assert!((snr - (near - ch.noise_dbm())).abs() < 1e-9);
        assert!(ch.sinr_db(near, [near]) < 0.1);
    }
}
