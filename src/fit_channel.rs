//! `swarmtwin fit-channel LINKS.csv -o PRESET.toml`: fit a log-distance + Rician-K channel preset from measured
//! link data (USRP-style logs); the preset merges into a scenario file (`[channel.realistic]`).

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// CSV rows `t, tx_x, tx_y, tx_z, rx_x, rx_y, rx_z, rx_power_dbm[, envelope samples...]` (scene ENU metres).
    pub csv: PathBuf,
    /// Transmit power of the measured links (dBm).
    #[arg(long, default_value_t = 20.0)]
    pub tx_power_dbm: f64,
    /// Output TOML preset.
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let text = std::fs::read_to_string(&a.csv)
        .with_context(|| format!("cannot read {}", a.csv.display()))?;
    let rows =
        radio::measurements::parse_csv(&text).with_context(|| format!("in {}", a.csv.display()))?;
    let (law, k_db) = radio::measurements::fit(&rows, a.tx_power_dbm, 1.0)
        .with_context(|| format!("fitting {}", a.csv.display()))?;
    let mut ch = radio::RealisticChannel {
        model: radio::PathLossModel::LogDistance {
            law,
            nlos_extra_db: 20.0,
        },
        tx_power_dbm: a.tx_power_dbm,
        ..Default::default()
    };
    if let Some(k) = k_db {
        ch.rician_k_db = k;
    }
    let mut doc = toml::Table::new();
    let mut channel = toml::Table::new();
    channel.insert("mode".into(), "realistic".into());
    channel.insert("realistic".into(), toml::Value::try_from(ch)?);
    doc.insert("channel".into(), channel.into());
    let body = format!(
        "# fitted from {} ({} rows): n = {:.3}, PL(1 m) = {:.2} dB, sigma = {:.2} dB, K = {}\n{}",
        a.csv.display(),
        rows.len(),
        law.n,
        law.pl0_db,
        law.sigma_db,
        k_db.map_or("not measured".to_string(), |k| format!("{k:.2} dB")),
        toml::to_string(&doc)?
    );
    std::fs::write(&a.output, body)
        .with_context(|| format!("cannot write {}", a.output.display()))?;
    println!(
        "n = {:.3}, PL(1 m) = {:.2} dB, sigma = {:.2} dB, Rician K = {}; preset written to {}",
        law.n,
        law.pl0_db,
        law.sigma_db,
        k_db.map_or("not measured".into(), |k| format!("{k:.2} dB")),
        a.output.display()
    );
    Ok(())
}
