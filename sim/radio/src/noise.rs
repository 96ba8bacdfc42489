//! Thermal noise and power unit conversions.

/// `N[dBm] = −174 + 10 log10(B) + NF`.
pub fn thermal_noise_dbm(bandwidth_hz: f64, noise_figure_db: f64) -> f64 {
    -174.0 + 10.0 * bandwidth_hz.log10() + noise_figure_db
}

pub fn dbm_to_mw(dbm: f64) -> f64 {
    10f64.powf(dbm / 10.0)
}

pub fn mw_to_dbm(mw: f64) -> f64 {
    ratio_to_db(mw)
}

/// A power ratio (an SINR, a gain) in dB: `10 log10(x)`.
pub fn ratio_to_db(x: f64) -> f64 {
    10.0 * x.log10()
}

#[cfg(test)]
mod tests {
    #[test]
    fn noise_floor_1mhz_7db() {
        assert!((super::thermal_noise_dbm(1e6, 7.0) - -107.0).abs() < 1e-9);
        assert!((super::dbm_to_mw(super::mw_to_dbm(3.5)) - 3.5).abs() < 1e-12);
    }
}
