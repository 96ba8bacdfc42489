//! `swarmtwin train SITE_DIR [--steps N] [--max-resolution PX] [--seed S]`: trains splats on a reconstructed site.
//! Writes `SITE/splats.ply`, `SITE/train.json` (`steps`, `splats`, `psnr_eval`, `ssim_eval`, `steps_per_second`,
//! `seconds`, `config`, ...), and `SITE/train/checkpoint.bin` every `--checkpoint-every` steps (`--resume` continues).

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use splat_train::site::{SiteRun, train_site};
use splat_train::{StrategyKind, TrainConfig};

/// Flags left out keep the value of `--config FILE` (or the built-in default); a flag given explicitly overrides it.
#[derive(clap::Args, Clone, Default)]
pub struct Args {
    /// A site folder written by `swarmtwin reconstruct` (sparse/0 + images).
    pub site: PathBuf,
    /// Training steps [default 30000].
    #[arg(long)]
    pub steps: Option<u32>,
    /// Longest image side in pixels for training [default 1600].
    #[arg(long)]
    pub max_resolution: Option<u32>,
    /// [default 0]
    #[arg(long)]
    pub seed: Option<u64>,
    /// Evaluate on the held-out views (every 8th image) every N steps; 0: at the end only [default 0].
    #[arg(long)]
    pub eval_every: Option<u32>,
    /// Checkpoint every N steps (a killed run resumed with --resume loses at most N steps) [default 500].
    #[arg(long)]
    pub checkpoint_every: Option<u32>,
    /// Continue from SITE/train/checkpoint.bin.
    #[arg(long)]
    pub resume: bool,
    /// default | mcmc [default: default].
    #[arg(long)]
    pub strategy: Option<String>,
    /// Hyper-parameters from a TOML file (fields of the `config` table in train.json); flags given explicitly
    /// override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Save held-out renders beside their photos in SITE/train/eval/.
    #[arg(long)]
    pub save_eval_renders: bool,
}

/// The resolved training config: the file (or the defaults), then every flag that was given.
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
    if let Some(v) = a.steps {
        cfg.steps = v;
    }
    if let Some(v) = a.max_resolution {
        cfg.max_resolution = v;
    }
    if let Some(v) = a.seed {
        cfg.seed = v;
    }
    if let Some(v) = a.eval_every {
        cfg.eval_every = v;
    }
    if let Some(v) = a.checkpoint_every {
        cfg.checkpoint_every = v;
    }
    if let Some(s) = &a.strategy {
        cfg.strategy = match s.as_str() {
            "default" => StrategyKind::Default,
            "mcmc" => StrategyKind::Mcmc,
            other => anyhow::bail!("--strategy {other:?}: use default or mcmc"),
        };
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_file_is_kept_where_no_flag_overrides_it() {
        let d = tempfile::tempdir().unwrap();
        let file = d.path().join("train.toml");
        let from_file = TrainConfig {
            steps: 1234,
            max_resolution: 400,
            seed: 9,
            checkpoint_every: 77,
            strategy: StrategyKind::Mcmc,
            ..Default::default()
        };
        std::fs::write(&file, toml::to_string(&from_file).unwrap()).unwrap();
        let a = Args {
            config: Some(file.clone()),
            ..Default::default()
        };
        let cfg = config(&a).unwrap();
        assert_eq!(
            (
                cfg.steps,
                cfg.max_resolution,
                cfg.seed,
                cfg.checkpoint_every,
                cfg.strategy
            ),
            (1234, 400, 9, 77, StrategyKind::Mcmc)
        );
        // An explicit flag wins over the file.
        let a = Args {
            config: Some(file),
            steps: Some(50),
            strategy: Some("default".into()),
            ..Default::default()
        };
        let cfg = config(&a).unwrap();
        assert_eq!(
            (cfg.steps, cfg.max_resolution, cfg.strategy),
            (50, 400, StrategyKind::Default)
        );
        // No file, no flags: the built-in defaults.
        assert_eq!(
            config(&Args::default()).unwrap().steps,
            TrainConfig::default().steps
        );
    }
}
