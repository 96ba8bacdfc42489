//! `swarmtwin train SITE_DIR [--steps N] [--max-resolution PX] [--seed S]`: trains splats on a reconstructed site.
//! Writes `SITE/splats.ply`, `SITE/train.json` (`steps`, `splats`, `psnr_eval`, `ssim_eval`, `steps_per_second`,
//! `seconds`, `config`, ...), and `SITE/train/checkpoint.bin` every `--checkpoint-every` steps (`--resume` continues).

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use splat_train::site::{SiteRun, train_site};
use splat_train::{StrategyKind, TrainConfig};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// A site folder written by `swarmtwin reconstruct` (sparse/0 + images).
    pub site: PathBuf,
    #[arg(long, default_value_t = 30_000)]
    pub steps: u32,
    /// Longest image side in pixels for training.
    #[arg(long, default_value_t = 1600)]
    pub max_resolution: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Evaluate on the held-out views (every 8th image) every N steps; 0: at the end only.
    #[arg(long, default_value_t = 0)]
    pub eval_every: u32,
    /// Checkpoint every N steps (a killed run resumed with --resume loses at most N steps).
    #[arg(long, default_value_t = 500)]
    pub checkpoint_every: u32,
    /// Continue from SITE/train/checkpoint.bin.
    #[arg(long)]
    pub resume: bool,
    /// default | mcmc.
    #[arg(long, default_value = "default")]
    pub strategy: String,
    /// Hyper-parameters from a TOML file (fields of the `config` table in train.json); flags above override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Save held-out renders beside their photos in SITE/train/eval/.
    #[arg(long)]
    pub save_eval_renders: bool,
}

pub fn config(a: &Args) -> Result<TrainConfig> {
    let mut cfg = match &a.config {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str(&text)
                .with_context(|| format!("{}: not a training config", p.display()))?
        }
        None => TrainConfig::default(),
    };
    cfg.steps = a.steps;
    cfg.max_resolution = a.max_resolution;
    cfg.seed = a.seed;
    cfg.eval_every = a.eval_every;
    cfg.checkpoint_every = a.checkpoint_every;
    cfg.strategy = match a.strategy.as_str() {
        "default" => StrategyKind::Default,
        "mcmc" => StrategyKind::Mcmc,
        other => anyhow::bail!("--strategy {other:?}: use default or mcmc"),
    };
    cfg.validate()?;
    Ok(cfg)
}

pub fn run(a: Args) -> Result<serde_json::Value> {
    let cfg = config(&a)?;
    let ctx = splat_render::GpuContext::new()?;
    eprintln!(
        "training {} on {}",
        a.site.display(),
        ctx.adapter_description()
    );
    let bar = ProgressBar::new(cfg.steps as u64);
    bar.set_style(
        ProgressStyle::with_template("train {bar:30} {pos}/{len} {msg}  eta {eta}")
            .expect("template"),
    );
    let report = train_site(
        &ctx,
        &a.site,
        &cfg,
        &SiteRun {
            resume: a.resume,
            save_eval_renders: a.save_eval_renders,
        },
        &mut |r| {
            bar.set_position(r.step as u64);
            bar.set_message(format!(
                "loss {:.4}  psnr {:.2} dB  {} splats  {:.2} steps/s",
                r.loss, r.psnr, r.splats, r.steps_per_second
            ));
        },
    )?;
    bar.finish_and_clear();
    eprintln!(
        "{} steps, {} splats, held-out PSNR {} dB / SSIM {} -> {}",
        report["steps"],
        report["splats"],
        report["psnr_eval"],
        report["ssim_eval"],
        a.site.join("splats.ply").display()
    );
    Ok(report)
}
