//! Measured link data ("USRP-style" logs) and fitting a `LogDistance` + Rician-K preset from them.
//!
//! CSV rows: `t, tx_x, tx_y, tx_z, rx_x, rx_y, rx_z, rx_power_dbm[, envelope samples...]` (positions in scene ENU
//! metres; a header line is allowed). Path loss per row is `tx_power_dbm − rx_power_dbm`.

use crate::fading::rician_k_from_power_samples;
use crate::pathloss::LogDistance;

#[derive(Debug, thiserror::Error)]
pub enum MeasurementError {
    #[error(
        "line {line}: {message}; rows are t, tx_x, tx_y, tx_z, rx_x, rx_y, rx_z, rx_power_dbm[, envelope...]"
    )]
    Row { line: usize, message: String },
    #[error("{0} usable rows at distinct distances; a fit needs at least 2")]
    TooFew(usize),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    pub distance_m: f64,
    pub rx_power_dbm: f64,
    pub envelope: Vec<f64>,
}

/// Parse the CSV text (a first line that does not start with a number is a header).
pub fn parse_csv(text: &str) -> Result<Vec<Measurement>, MeasurementError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let Ok(v) = nums else {
            if i == 0 {
                continue; // header
            }
            return Err(MeasurementError::Row {
                line: i + 1,
                message: "a field is not a number".into(),
            });
        };
        if v.len() < 8 {
            return Err(MeasurementError::Row {
                line: i + 1,
                message: format!("{} fields, need at least 8", v.len()),
            });
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(MeasurementError::Row {
                line: i + 1,
                message: "NaN or infinite value".into(),
            });
        }
        let d = ((v[1] - v[4]).powi(2) + (v[2] - v[5]).powi(2) + (v[3] - v[6]).powi(2)).sqrt();
        out.push(Measurement {
            distance_m: d,
            rx_power_dbm: v[7],
            envelope: v[8..].to_vec(),
        });
    }
    Ok(out)
}

/// Fit the log-distance law (and, when envelopes are present, the Rician K factor in dB).
pub fn fit(
    rows: &[Measurement],
    tx_power_dbm: f64,
    d0_m: f64,
) -> Result<(LogDistance, Option<f64>), MeasurementError> {
    let samples: Vec<(f64, f64)> = rows
        .iter()
        .filter(|m| m.distance_m > 0.0)
        .map(|m| (m.distance_m, tx_power_dbm - m.rx_power_dbm))
        .collect();
    let law = LogDistance::fit(&samples, d0_m).ok_or(MeasurementError::TooFew(samples.len()))?;
    // Envelopes normalised to unit mean power per row, then pooled.
    let mut env = Vec::new();
    for m in rows.iter().filter(|m| m.envelope.len() >= 2) {
        let p = m.envelope.iter().map(|x| x * x).sum::<f64>() / m.envelope.len() as f64;
        if p > 0.0 {
            env.extend(m.envelope.iter().map(|x| x / p.sqrt()));
        }
    }
    let k_db =
        (!env.is_empty()).then(|| 10.0 * rician_k_from_power_samples(&env).max(1e-6).log10());
    Ok((law, k_db))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fading::rician_amplitude;
    use rand::SeedableRng;

    #[test]
    fn fit_recovers_a_synthetic_campaign() {
        let truth = LogDistance {
            pl0_db: 40.0,
            n: 2.4,
            sigma_db: 2.5,
            d0_m: 1.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut csv =
            String::from("t,tx_x,tx_y,tx_z,rx_x,rx_y,rx_z,rx_power_dbm,e0,e1,e2,e3,e4,e5,e6,e7\n");
        for k in 0..3000 {
            let d = 2.0 + (k % 300) as f64;
            let rx = 20.0 - truth.sample_db(d, &mut rng);
            let env: Vec<String> = (0..8)
                .map(|_| format!("{:.6}", rician_amplitude(10.0, &mut rng)))
                .collect();
            csv.push_str(&format!("{k},0,0,30,{d},0,30,{rx:.4},{}\n", env.join(",")));
        }
        let rows = parse_csv(&csv).unwrap();
        let (law, k_db) = fit(&rows, 20.0, 1.0).unwrap();
        assert!(
            (law.n - 2.4).abs() < 0.05
                && (law.pl0_db - 40.0).abs() < 0.7
                && (law.sigma_db - 2.5).abs() < 0.15,
            "{law:?}"
        );
        assert!((k_db.unwrap() - 10.0).abs() < 1.0, "{k_db:?}");
    }

    #[test]
    fn bad_rows_name_the_line() {
        let e = parse_csv("t,a\n1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("need at least 8"), "{e}");
        let e = parse_csv("0,0,0,0,1,0,0,-50\n1,0,0,0,x,0,0,-50\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
        assert!(matches!(
            fit(&parse_csv("0,0,0,0,1,0,0,-50\n").unwrap(), 20.0, 1.0),
            Err(MeasurementError::TooFew(1))
        ));
    }
}
