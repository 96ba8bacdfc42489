//! The paper's linear SINR (model choice): `SINR_i = p_t β0 d_ir^{−α} / (p_n + Σ_{o, d_io < R_c} p_i β0 d_io^{−α})`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PaperSinr {
    /// Transmit power (dimensionless, Table 1).
    pub pt: f64,
    /// Noise power.
    pub pn: f64,
    /// Interference (jammer) power of each disturbance.
    pub pi: f64,
    /// Reference channel gain at unit distance.
    pub beta0: f64,
    /// Path-loss exponent.
    pub alpha: f64,
    /// Distances are floored at this value (the expected spacing d0).
    pub d_floor: f64,
    /// Only disturbances closer than this jam a receiver (the confrontation range R_c).
    pub jam_range: f64,
}

impl Default for PaperSinr {
    fn default() -> Self {
        Self {
            pt: 12.0,
            pn: 15.0,
            pi: 13.0,
            beta0: 1.0,
            alpha: 2.0,
            d_floor: 0.3,
            jam_range: 10.0,
        }
    }
}

impl PaperSinr {
    /// Channel gain `β0 · max(d, d_floor)^−α` of a link of length `d`.
    pub fn gain(&self, d: f64) -> f64 {
        self.beta0 * d.max(self.d_floor).powf(-self.alpha)
    }

    /// Interference power at a receiver from jammers at distances `d_jammers` (only those within `jam_range`).
    pub fn interference(&self, d_jammers: impl IntoIterator<Item = f64>) -> f64 {
        d_jammers
            .into_iter()
            .filter(|&d| d < self.jam_range)
            .map(|d| self.pi * self.gain(d))
            .sum()
    }

    /// SINR (linear) of a link of length `d_link` at a receiver that suffers `interference` (from
    /// [`Self::interference`]): compute the interference once per receiver, then every link to it.
    pub fn sinr_with(&self, d_link: f64, interference: f64) -> f64 {
        self.pt * self.gain(d_link) / (self.pn + interference)
    }

    /// SINR (linear) of a link of length `d_link` with jammers at distances `d_jammers` from the receiver.
    pub fn sinr(&self, d_link: f64, d_jammers: impl IntoIterator<Item = f64>) -> f64 {
        self.sinr_with(d_link, self.interference(d_jammers))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_values() {
        let m = PaperSinr::default();
        assert!((m.sinr(1.0, []) - 0.8).abs() < 1e-12); // 12/15
        assert!((m.sinr(1.0, [20.0]) - 0.8).abs() < 1e-12); // out of range: no jamming
        let with = m.sinr(1.0, [2.0]);
        assert!((with - 12.0 / (15.0 + 13.0 / 4.0)).abs() < 1e-12);
        assert!((m.sinr(0.01, []) - 12.0 / 0.09 / 15.0).abs() < 1e-9); // floored at d0
    }
}
