//! The radio channel in the loop (swarm-model §9).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ChannelMode {
    Paper,
    Realistic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Receiver {
    ParentCentroid,
    NearestNeighbour,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ChannelConfig {
    /// Which channel model gives each link's SINR: `paper` (the source paper's SINR, swarm-model §9) or `realistic` (a measured path-loss model with fading).
    pub mode: ChannelMode,
    /// The paper's SINR model.
    pub paper: radio::PaperSinr,
    /// The realistic channel (path loss, fading, line of sight).
    pub realistic: radio::RealisticChannel,
    /// Jammer transmit power of a disturbance in realistic mode (dBm).
    pub jammer_power_dbm: f64,
    /// Where each UAV's link ends: `parent_centroid` (the paper's) or `nearest_neighbour`.
    pub receiver: Receiver,
    /// Neighbour information (and camera detections) only over working links, as `link` decides from each link's
    /// SINR in the channel `mode`; off: every link works.
    pub in_the_loop: bool,
    /// SINR (dB) at which a link works (`link = "threshold"`), or delivers half its packets (`logistic`).
    pub link_threshold_db: f64,
    /// How a link's SINR decides whether a packet gets through.
    pub link: LinkModel,
    /// Width (dB) of the `logistic` packet-error curve: 10 %–90 % delivery over about 4.4 widths.
    pub link_width_db: f64,
}

/// Packet delivery from a link's SINR.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LinkModel {
    /// Delivered when the SINR is at least `link_threshold_db`.
    Threshold,
    /// Delivered with probability `1 / (1 + exp(−(SINR_dB − link_threshold_db) / link_width_db))` (a packet-error
    /// curve; one draw per link and step from the receiver's stream).
    Logistic,
}

impl Default for ChannelConfig {
    fn default() -> Self {
        Self {
            mode: ChannelMode::Paper,
            paper: radio::PaperSinr::default(),
            realistic: radio::RealisticChannel::default(),
            jammer_power_dbm: 20.0,
            receiver: Receiver::ParentCentroid,
            in_the_loop: true,
            link_threshold_db: -15.0,
            link: LinkModel::Threshold,
            link_width_db: 2.0,
        }
    }
}
