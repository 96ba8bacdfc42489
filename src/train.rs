//! `swarmtwin train SITE_DIR [--preset demo|default|quality] [--steps N] [--max-resolution PX] [--seed S]`: trains
//! splats on a reconstructed site.
//! Writes `SITE/splats.ply`, `SITE/train.json` (`steps`, `splats`, `psnr_eval`, `ssim_eval`, `steps_per_second`,
//! `seconds`, `config`, ...), and `SITE/train/checkpoint.bin` every `--checkpoint-every` steps (`--resume` continues).

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use splat_train::site::{SiteRun, train_site};
use splat_train::{Preset, StrategyKind, TrainConfig};

/// Precedence, lowest first: the built-in hyper-parameters, the `default` preset (when there is no `--config`),
/// `--config FILE`, `--preset` given explicitly, then each flag given explicitly.
#[derive(clap::Args, Clone, Default)]
pub struct Args {
    /// A site folder written by `swarmtwin reconstruct` (sparse/0 + images).
    pub site: PathBuf,
    /// Training budget: demo (600 steps at 320 px, MCMC densification from step 100), default (1500 at 320 px: the
    /// same MCMC with less position noise and less D-SSIM, which generalise on sparse surveys),
    /// quality (3000 at 320 px: default's recipe for twice the steps at half the position learning rate, the
    /// held-out guard keeping the peak) [default: default, or the --config file's steps and resolution].
    #[arg(long)]
    pub preset: Option<Preset>,
    /// Training steps [default: the preset's].
    #[arg(long)]
    pub steps: Option<u32>,
    /// Longest image side in pixels for training [default: the preset's].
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
    /// default | mcmc [default: the preset's: mcmc].
    #[arg(long)]
    pub strategy: Option<String>,
    /// Hyper-parameters from a TOML file (fields of the `config` table in train.json); flags given explicitly
    /// override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Which rasteriser trains: auto (the wgpu passes on a GPU; the native CPU renderer's forward and backward,
    /// with the loss and optimiser on the CPU, on a CPU adapter such as lavapipe or without one), gpu, cpu.
    #[arg(long, default_value_t = splat_render::RendererKind::Auto)]
    pub renderer: splat_render::RendererKind,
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
        None => {
            let mut c = TrainConfig::default();
            Preset::Default.apply(&mut c);
            c
        }
    };
    if let Some(p) = a.preset {
        p.apply(&mut cfg);
    }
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
    let (ctx, why) = splat_render::select::resolve(a.renderer)?;
    let device = splat_train::Device::of(ctx.as_ref());
    eprintln!("training {} on {why}", a.site.display());
    let bar = ProgressBar::new(cfg.steps as u64);
    bar.set_style(
        ProgressStyle::with_template("train {bar:30} {pos}/{len} {msg}  eta {eta}")
            .expect("template"),
    );
    let on_cpu = ctx.as_ref().is_none_or(|c| c.is_cpu());
    let mut estimated = false;
    let report = train_site(
        device,
        &a.site,
        &cfg,
        &SiteRun {
            resume: a.resume,
            save_eval_renders: a.save_eval_renders,
            stop: Some(crate::interrupt::requested),
        },
        &mut |r| {
            if !estimated && r.step >= ESTIMATE_AFTER_STEPS && r.steps_per_second > 0.0 {
                estimated = true;
                let msg = duration_estimate(&cfg, r.step, r.steps_per_second as f64, on_cpu);
                // A hidden bar (no terminal) drops println: the estimate must reach logs too.
                if bar.is_hidden() {
                    eprintln!("{msg}");
                } else {
                    bar.println(msg);
                }
            }
            bar.set_position(r.step as u64);
            bar.set_message(format!(
                "loss {:.4}  psnr {:.2} dB  {} splats  {:.2} steps/s",
                r.loss, r.psnr, r.splats, r.steps_per_second
            ));
        },
    )?;
    bar.finish_and_clear();
    let f = |k: &str| {
        report[k]
            .as_f64()
            .map_or("-".to_string(), |v| format!("{v:.2}"))
    };
    let g = |k: &str| {
        report[k]
            .as_f64()
            .map_or("-".to_string(), |v| format!("{v:.3}"))
    };
    let figure = crate::train_plot::write_for_site(&a.site, &report);
    let kept = match (
        report["kept_step"].as_u64(),
        report["psnr_eval_last"].as_f64(),
    ) {
        (Some(k), Some(last)) if k < cfg.steps as u64 => {
            format!(
                " (the step-{k} model, kept by the held-out guard; the last step's: {last:.2} dB)"
            )
        }
        _ => String::new(),
    };
    eprintln!(
        "{} steps, {} splats, held-out PSNR {} dB / SSIM {} (interior views: {} dB / {}){kept} -> {}{}",
        report["steps"],
        report["splats"],
        f("psnr_eval"),
        g("ssim_eval"),
        f("psnr_eval_interior"),
        g("ssim_eval_interior"),
        a.site.join("splats.ply").display(),
        figure.map_or(String::new(), |p| format!(", curve {}", p.display()))
    );
    Ok(report)
}

/// Steps measured before the duration estimate is printed.
const ESTIMATE_AFTER_STEPS: u32 = 20;

/// Longest run on a CPU adapter that passes without a suggestion (seconds).
const CPU_PATIENCE_S: f64 = 1800.0;

fn human(seconds: f64) -> String {
    match seconds {
        s if s < 90.0 => format!("{s:.0} s"),
        s if s < 5400.0 => format!("{:.0} min", s / 60.0),
        s if s < 172_800.0 => format!("{:.1} h", s / 3600.0),
        s => format!("{:.1} days", s / 86_400.0),
    }
}

/// "about T for N steps" after the first steps; on a CPU adapter, when that is long, the preset that fits.
/// Step time scales with the pixels per view (the other presets' figures are estimated that way).
fn duration_estimate(cfg: &TrainConfig, step: u32, steps_per_second: f64, on_cpu: bool) -> String {
    let left = cfg.steps.saturating_sub(step) as f64 / steps_per_second;
    let mut msg = format!(
        "{:.2} steps/s after {step} steps: about {} for the remaining {} of {} steps at {} px",
        steps_per_second,
        human(left),
        cfg.steps.saturating_sub(step),
        cfg.steps,
        cfg.max_resolution
    );
    if on_cpu && left > CPU_PATIENCE_S {
        // A preset's time at the measured speed, scaled by its pixels per view against this run's.
        let seconds = |p: Preset| {
            let (steps, res) = p.budget();
            let px = (res.min(cfg.max_resolution) as f64 / cfg.max_resolution as f64).powi(2);
            steps as f64 / steps_per_second * px
        };
        let fits = Preset::ALL
            .into_iter()
            .rev()
            .find(|p| seconds(*p) <= CPU_PATIENCE_S);
        msg.push_str(&format!(
            "\nthis adapter is a CPU (no GPU found): {}",
            match fits {
                Some(p) => format!(
                    "--preset {} ({} steps at {} px) fits in about {}",
                    p.name(),
                    p.budget().0,
                    p.budget().1,
                    human(seconds(p))
                ),
                None => "even --preset demo takes over 30 min here; use a GPU".to_string(),
            }
        ));
    }
    msg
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
        // No file, no flags: the `default` preset over the built-in hyper-parameters.
        let bare = config(&Args::default()).unwrap();
        assert_eq!((bare.steps, bare.max_resolution), Preset::Default.budget());
        assert_eq!(bare.lr_position, TrainConfig::default().lr_position);
        // A preset given explicitly wins over the file; a flag wins over the preset.
        let a = Args {
            config: Some(d.path().join("train.toml")),
            preset: Some(Preset::Demo),
            max_resolution: Some(256),
            ..Default::default()
        };
        let cfg = config(&a).unwrap();
        assert_eq!((cfg.steps, cfg.max_resolution, cfg.seed), (600, 256, 9));
        // The demo preset densifies with MCMC from step 100 without regularisers, unless --strategy says otherwise.
        assert_eq!(
            (cfg.strategy, cfg.mcmc.refine_start),
            (StrategyKind::Mcmc, 100)
        );
        assert_eq!((cfg.mcmc.opacity_reg, cfg.mcmc.scale_reg), (0.0, 0.0));
        let a = Args {
            preset: Some(Preset::Demo),
            strategy: Some("default".into()),
            ..Default::default()
        };
        assert_eq!(config(&a).unwrap().strategy, StrategyKind::Default);
    }

    #[test]
    fn the_estimate_suggests_a_preset_that_fits_on_a_cpu() {
        // The published 3DGS budget, asked for with flags.
        let mut cfg = TrainConfig {
            steps: 30_000,
            max_resolution: 1_600,
            ..Default::default()
        };
        // 1 step/s at 1600 px: 30 000 steps are ~8 h; quality (3 000 steps, 320 px: 1/25 the pixels) takes ~2 min.
        let m = duration_estimate(&cfg, 20, 1.0, true);
        assert!(m.contains("8.3 h"), "{m}");
        assert!(m.contains("--preset quality"), "{m}");
        // At 0.05 steps/s quality (40 min) does not fit in 30 min, default (20 min) does.
        assert!(duration_estimate(&cfg, 20, 0.05, true).contains("--preset default"));
        // On a GPU, or when the run is short, no suggestion.
        assert!(!duration_estimate(&cfg, 20, 1.0, false).contains("--preset"));
        Preset::Demo.apply(&mut cfg);
        assert!(!duration_estimate(&cfg, 20, 10.0, true).contains("--preset"));
    }
}
