//! Radio channel models for the swarm: per-link path gain, fading, interference and SINR.
//!
//! * [`PaperSinr`]: the source paper's linear model (dimensionless powers `p_t = 12`, `p_n = 15`, `p_i = 13`,
//!   disturbances as jammers).
//! * [`RealisticChannel`]: log-distance path loss with log-normal shadowing ("USRP-style" measured fit), Rician
//!   fading, thermal noise, and line of sight from 3GPP TR 36.777 (probabilistic) or from the site mesh (ray cast).
//!
//! Units are explicit in names: `_db`, `_dbm`, `_m`, `_ghz`, `_hz`. Positions are scene ENU metres.

mod fading;
pub mod measurements;
mod noise;
mod paper;
mod pathloss;
mod realistic;
mod tr36777;

pub use fading::{rician_amplitude, rician_k_from_power_samples};
pub use noise::{dbm_to_mw, mw_to_dbm, ratio_to_db, thermal_noise_dbm};
pub use paper::PaperSinr;
pub use pathloss::{LogDistance, al_hourani_p_los, free_space_db};
pub use realistic::{LosMode, PathLossModel, RealisticChannel};
pub use tr36777::{
    AerialScenario, tr36777_los_probability, tr36777_path_loss_db, tr36777_shadow_sigma_db,
};
