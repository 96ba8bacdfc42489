//! `swarmtwin train-detector DATASET... -o DET_DIR` and `swarmtwin eval-detector DET_DIR DATASET`: a detector
//! learned from a site's own labelled frames ([`detnet`]), exported to `DET_DIR/model.onnx` for
//! `--detectors onnx:DET_DIR/model.onnx`, and scored with COCO's AP on frames it never saw.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use candle_core::{Device, Tensor};
use detnet::train::{ONNX, TrainConfig, Trainer};
use indicatif::{ProgressBar, ProgressStyle};

/// Frames the export is checked on (candle against tract, and onnxruntime in the package's tests).
pub const EXPORT_CHECK_FRAMES: usize = 20;
/// The export check's tolerance on every output value, relative above 1 (`ExportCheck::max_rel_diff`): the
/// scores to 1e-4 absolute, box pixels to 1e-4 of their value.
pub const EXPORT_TOLERANCE: f32 = 1e-4;

#[derive(clap::Args, Clone)]
pub struct TrainArgs {
    /// Datasets written by `swarmtwin dataset` (one camera size; their frames are pooled).
    #[arg(required = true)]
    pub datasets: Vec<PathBuf>,
    /// Detector folder to write: model.onnx, model.safetensors, det.json, det.toml (and the checkpoint files).
    #[arg(short, long)]
    pub output: PathBuf,
    /// A training config (TOML, any field of `detnet::TrainConfig`); flags given explicitly override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Optimiser steps [default: 3000].
    #[arg(long)]
    pub steps: Option<usize>,
    /// Seed of the weights and of every batch [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Continue the run in OUTPUT from its last checkpoint; --steps may raise its total.
    #[arg(long)]
    pub resume: bool,
}

fn config(a: &TrainArgs) -> Result<TrainConfig> {
    let mut c: TrainConfig = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading the training config {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("training config {}", p.display()))?
        }
        None => TrainConfig::default(),
    };
    if let Some(s) = a.steps {
        c.steps = s;
    }
    if let Some(s) = a.seed {
        c.seed = s;
    }
    c.check()?;
    Ok(c)
}

/// The datasets' frames pooled into one (they must share a camera size).
fn pooled(paths: &[PathBuf]) -> Result<detnet::data::Dataset> {
    let mut all: Option<detnet::data::Dataset> = None;
    for p in paths {
        let d = detnet::data::load(p)?;
        match &mut all {
            None => all = Some(d),
            Some(a) => {
                if (a.width, a.height) != (d.width, d.height) {
                    bail!(
                        "dataset {}: its frames are {}x{} but {}'s are {}x{}: pool datasets of one camera size",
                        p.display(),
                        d.width,
                        d.height,
                        a.dir.display(),
                        a.width,
                        a.height
                    );
                }
                a.frames.extend(d.frames);
            }
        }
    }
    let d = all.expect("clap requires one dataset");
    if d.frames.iter().all(|f| f.boxes.is_empty()) {
        bail!(
            "dataset {}: no frame has an aircraft box, so there is nothing to learn: write frames with \
             `swarmtwin dataset SITE -o DIR` (objects = [1, 4] by default)",
            d.dir.display()
        );
    }
    Ok(d)
}

/// The first `n` frames as a batch `[n, 3, H, W]` in 0..1.
fn batch_of(d: &detnet::data::Dataset, n: usize) -> Result<Tensor> {
    let n = n.min(d.frames.len());
    let mut v = Vec::with_capacity(n * 3 * (d.width * d.height) as usize);
    for f in &d.frames[..n] {
        v.extend(f.planar(d.width, d.height));
    }
    Ok(Tensor::from_vec(
        v,
        (n, 3, d.height as usize, d.width as usize),
        &Device::Cpu,
    )?)
}

pub fn train(a: TrainArgs) -> Result<serde_json::Value> {
    let cfg = config(&a)?;
    let data = pooled(&a.datasets)?;
    let m = detnet::net::SIZE_MULTIPLE;
    if !data.width.is_multiple_of(m) || !data.height.is_multiple_of(m) {
        bail!(
            "dataset {}: frames of {}x{}; the detector needs sides that are multiples of {m} (e.g. 256x144): \
             write the dataset with `--size`",
            data.dir.display(),
            data.width,
            data.height
        );
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    let mut trainer = if a.resume {
        let (t, size) = Trainer::resume(&a.output, cfg.clone())?;
        if size != (data.width, data.height) {
            bail!(
                "{} was trained on {}x{} frames but the datasets are {}x{}: resume on the same datasets",
                a.output.display(),
                size.0,
                size.1,
                data.width,
                data.height
            );
        }
        t
    } else {
        Trainer::new(cfg.clone())?
    };
    crate::write_atomic(
        &a.output.join("det.toml"),
        toml::to_string(&cfg)?.as_bytes(),
    )?;
    let boxes: usize = data.frames.iter().map(|f| f.boxes.len()).sum();
    println!(
        "train-detector: {} frames ({}x{}, {} boxes) from {} dataset(s); {} steps of {} crops {}x{}{}",
        data.frames.len(),
        data.width,
        data.height,
        boxes,
        a.datasets.len(),
        cfg.steps,
        cfg.batch,
        cfg.crop[0],
        cfg.crop[1],
        if trainer.step > 0 {
            format!(", resuming at step {}", trainer.step)
        } else {
            String::new()
        }
    );
    let bar = ProgressBar::new(cfg.steps as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "train-detector [{bar:30}] {pos}/{len} steps  {msg}  {elapsed_precise} (ETA {eta})",
        )
        .expect("valid"),
    );
    bar.set_position(trainer.step as u64);
    let mut last_t = Instant::now();
    while trainer.step < cfg.steps {
        let l = trainer.train_step(&data)?;
        trainer.seconds += last_t.elapsed().as_secs_f64();
        last_t = Instant::now();
        if l.step % cfg.log_every == 0 || l.step == cfg.steps {
            trainer.history.push(l);
            bar.set_message(format!(
                "loss {:.3} (heat {:.3}, offset {:.3}, size {:.3}, 1-GIoU {:.3})",
                l.total, l.heat, l.offset, l.size, l.iou
            ));
        }
        if l.step % cfg.checkpoint_every == 0 {
            trainer.save(&a.output, data.width, data.height)?;
        }
        bar.set_position(l.step as u64);
    }
    bar.finish();
    trainer.save(&a.output, data.width, data.height)?;
    // Throughput over every invocation's training (a resumed run adds its own).
    let seconds = trainer.seconds;
    let crops = trainer.step * cfg.batch;
    let crop_px = (cfg.crop[0].min(data.width) * cfg.crop[1].min(data.height)) as f64;
    let frame_px = (data.width * data.height) as f64;

    // The export, and its check against candle on the first frames.
    let bytes = detnet::export::onnx(
        &cfg.net,
        &trainer.weights(),
        (data.width, data.height),
        cfg.confidence,
    )?;
    let onnx_path = a.output.join(ONNX);
    crate::write_atomic(&onnx_path, &bytes)?;
    let input = batch_of(&data, EXPORT_CHECK_FRAMES)?;
    let out = detnet::export::candle_outputs(&trainer.net, &input)?;
    let check = detnet::export::check(&bytes, &input, &out)?;
    let check_path = a.output.join("export_check.safetensors");
    let tmp = check_path.with_extension("tmp");
    candle_core::safetensors::save(
        &std::collections::HashMap::from([
            ("input".to_string(), input),
            ("output".to_string(), out),
        ]),
        &tmp,
    )?;
    std::fs::rename(&tmp, &check_path)?;
    if check.max_rel_diff > EXPORT_TOLERANCE {
        bail!(
            "the exported model differs from candle's by {} (relative, > {EXPORT_TOLERANCE}) on {} frames: a bug \
             in the export, please report it",
            check.max_rel_diff,
            check.frames
        );
    }
    let last = trainer.history.last().copied().unwrap_or_default();
    let report = serde_json::json!({
        "datasets": a.datasets,
        "frames": data.frames.len(),
        "boxes": boxes,
        "frame_size": [data.width, data.height],
        "config": cfg,
        "steps": trainer.step,
        "seconds": seconds,
        "crops_per_second": if seconds > 0.0 { crops as f64 / seconds } else { 0.0 },
        "images_per_second": if seconds > 0.0 { crops as f64 * crop_px / frame_px / seconds } else { 0.0 },
        "final_loss": last,
        "losses": trainer.history,
        "export_check": check,
        "files": {"onnx": ONNX, "weights": detnet::train::WEIGHTS, "optimizer": detnet::train::OPTIMIZER,
                  "state": detnet::train::STATE, "export_check": "export_check.safetensors", "config": "det.toml"},
    });
    crate::write_atomic(
        &a.output.join("det.json"),
        format!("{}\n", serde_json::to_string_pretty(&report)?).as_bytes(),
    )?;
    println!(
        "train-detector: {} steps in {:.0} s ({:.1} frame-equivalents/s), loss {:.3}; export matches candle to {:.1e} (relative)",
        trainer.step,
        seconds,
        report["images_per_second"].as_f64().unwrap_or(0.0),
        last.total,
        check.max_rel_diff
    );
    println!(
        "train-detector: {} (fly it with --detectors onnx:{})",
        a.output.join("det.json").display(),
        onnx_path.display()
    );
    Ok(report)
}

#[derive(clap::Args, Clone)]
pub struct EvalArgs {
    /// A detector folder (`swarmtwin train-detector`), or an .onnx model of the same output layout.
    pub detector: PathBuf,
    /// A dataset written by `swarmtwin dataset`, with frames the detector never trained on.
    pub dataset: PathBuf,
    /// Folder for det_eval.json, detections.json (COCO results) and pr.png [default: DETECTOR/eval-<dataset name>].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// The score threshold of the precision/recall point [default: the one the model flies with: its own
    /// (`confidence` in the training config), else 0.25].
    #[arg(long)]
    pub confidence: Option<f32>,
}

fn trained_on(det_dir: &Path, dataset: &Path) -> bool {
    let Ok(report) = crate::read_json(&det_dir.join("det.json")) else {
        return false;
    };
    let same = |p: &Path| {
        p.canonicalize()
            .ok()
            .is_some_and(|p| Some(p) == dataset.canonicalize().ok())
    };
    report["datasets"].as_array().is_some_and(|v| {
        v.iter()
            .filter_map(|d| d.as_str())
            .any(|d| same(Path::new(d)))
    })
}

pub fn eval(a: EvalArgs) -> Result<serde_json::Value> {
    let (model, det_dir) = if a.detector.is_dir() {
        (a.detector.join(ONNX), a.detector.clone())
    } else {
        (
            a.detector.clone(),
            a.detector.parent().unwrap_or(Path::new(".")).to_path_buf(),
        )
    };
    let data = detnet::data::load(&a.dataset)?;
    let name = a
        .dataset
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "dataset".into());
    let out = a
        .output
        .clone()
        .unwrap_or_else(|| det_dir.join(format!("eval-{name}")));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let seen = trained_on(&det_dir, &a.dataset);
    if seen {
        eprintln!(
            "eval-detector: warning: {} trained on {}: these are not held-out figures",
            det_dir.display(),
            a.dataset.display()
        );
    }
    let bar = ProgressBar::new(data.frames.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "eval-detector [{bar:30}] {pos}/{len} frames {elapsed_precise}",
        )
        .expect("valid"),
    );
    let ev = detnet::eval::evaluate(&model, &data, a.confidence, |k| {
        bar.set_position(k.min(data.frames.len()) as u64)
    })?;
    bar.finish();
    let headline = &ev.bands[1];
    let all = &ev.bands[0];
    let report = serde_json::json!({
        "detector": model,
        "dataset": a.dataset,
        "frames": ev.frames,
        "held_out": !seen,
        "map50": headline.ap50,
        "map": headline.ap,
        "headline_band": headline.band.name,
        "map50_all": all.ap50,
        "map_all": all.ap,
        "confidence": ev.confidence,
        "bands": ev.bands,
        "detector_frames_per_second": ev.frames_per_second,
        "files": {"detections": "detections.json", "pr_curve": "pr.png"},
    });
    crate::write_atomic(
        &out.join("detections.json"),
        serde_json::to_string(&ev.detections)?.as_bytes(),
    )?;
    let drawn: Vec<&detnet::eval::BandResult> = ev
        .bands
        .iter()
        .filter(|b| {
            matches!(
                b.band.name,
                "all" | ">=16px2" | "0-10m" | "10-20m" | "20-40m" | ">=40m"
            )
        })
        .collect();
    detnet::plots::pr_curves(
        &out.join("pr.png"),
        &format!("{} on {}", det_dir.display(), name),
        &drawn,
    )?;
    crate::write_atomic(
        &out.join("det_eval.json"),
        format!("{}\n", serde_json::to_string_pretty(&report)?).as_bytes(),
    )?;
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "eval-detector: mAP@0.5 {} over boxes >= 16 px² ({} boxes), {} over all {} boxes; mAP@[.5:.95] {}{}",
        f(headline.ap50),
        headline.truths,
        f(all.ap50),
        all.truths,
        f(headline.ap),
        if seen { " (frames trained on)" } else { "" }
    );
    for b in &ev.bands[2..] {
        println!(
            "  {:>9}: AP50 {:>5}  P {:>5} R {:>5} at score {}  ({} boxes)",
            b.band.name,
            f(b.ap50),
            f(b.precision),
            f(b.recall),
            ev.confidence,
            b.truths
        );
    }
    println!("eval-detector: {}", out.join("det_eval.json").display());
    Ok(report)
}
