//! Training a site folder: `SITE/sparse/0` + `SITE/images` -> `SITE/splats.ply`, `SITE/train.json`,
//! `SITE/train/checkpoint.bin` and optionally `SITE/train/eval/<name>.png` (render | photo, side by side).

use std::path::{Path, PathBuf};

use gaussians::init::{InitSettings, from_points};
use glam::Vec3;
use image::RgbImage;
use serde_json::json;

use crate::checkpoint;
use crate::config::TrainConfig;
use crate::data::{self, View};
use crate::error::TrainError;
use crate::trainer::{RunFiles, StepReport, train};

/// Options of a site run beyond the hyper-parameters.
#[derive(Debug, Clone, Default)]
pub struct SiteRun {
    /// Continue from `SITE/train/checkpoint.bin` when it exists.
    pub resume: bool,
    /// Write held-out renders next to their photos.
    pub save_eval_renders: bool,
    /// Asked after every step; `true` interrupts training ([`crate::trainer::RunFiles::stop`]).
    pub stop: Option<fn() -> bool>,
}

fn write_side_by_side(path: &Path, view: &View, render: &[Vec3]) -> Result<(), TrainError> {
    let (w, h) = (view.camera.width, view.camera.height);
    let mut img = RgbImage::new(2 * w, h);
    let px = |c: Vec3| {
        image::Rgb(
            c.to_array()
                .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8),
        )
    };
    for j in 0..h {
        for i in 0..w {
            let k = (j * w + i) as usize;
            img.put_pixel(i, j, px(render[k]));
            img.put_pixel(w + i, j, px(view.pixels[k]));
        }
    }
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| TrainError::Image {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
    std::fs::rename(&tmp, path).map_err(|e| TrainError::io(path, e))
}

/// Train `site` and write its outputs; returns the `train.json` report.
/// The held-out guard's choice: the evaluation at `best_step` when its PSNR beats the last evaluation's by more than
/// `margin_db`, else `None` (keep the last).
pub fn guard_keeps(
    best_step: u32,
    evaluations: &[crate::trainer::Evaluation],
    margin_db: f32,
) -> Option<&crate::trainer::Evaluation> {
    let last = evaluations.last()?;
    let best = evaluations.iter().find(|e| e.step == best_step)?;
    (best.step != last.step && best.held_out.psnr > last.held_out.psnr + margin_db).then_some(best)
}

pub fn train_site(
    device: crate::trainer::Device<'_>,
    site: &Path,
    cfg: &TrainConfig,
    run: &SiteRun,
    progress: &mut dyn FnMut(&StepReport),
) -> Result<serde_json::Value, TrainError> {
    cfg.validate()?;
    let model_dir = site.join("sparse/0");
    let model = sparse_model::SparseModel::read(&model_dir).map_err(|e| TrainError::NoModel {
        path: site.to_path_buf(),
        detail: e.to_string(),
    })?;
    if model.points3d.is_empty() {
        return Err(TrainError::NoPoints { path: model_dir });
    }
    let frame = sparse_model::Reconstruction::open(site)
        .map(|s| s.frame)
        .ok();
    let data = data::load(
        &site.join("images"),
        &model,
        cfg.max_resolution,
        cfg.holdout_every,
        cfg.eval_max_resolution,
    )?;
    let (all_points, all_colours) = model.point_cloud();
    let keep = crate::robust::screen_points(&all_points);
    let points_dropped = all_points.len() - keep.len();
    if points_dropped > 0 {
        tracing::warn!(
            "{points_dropped} of {} sparse points lie far outside the scene (or are not finite) and do not seed \
             splats",
            all_points.len()
        );
    }
    let mut points: Vec<Vec3> = keep.iter().map(|&i| all_points[i]).collect();
    let mut colours: Vec<Vec3> = keep.iter().map(|&i| all_colours[i]).collect();
    let sparse_points = points.len();
    let (fill, fill_colours) = crate::depth_init::fill_points(
        &data.train,
        &points,
        &crate::depth_init::DepthFill {
            grid_px: cfg.init_fill_grid_px,
            max_gap_fraction: crate::depth_init::MAX_GAP_FRACTION,
            max_points: cfg.init_fill_max_points,
        },
    );
    if !fill.is_empty() {
        tracing::info!(
            "{} extra initial points where the {sparse_points} sparse points leave holes in the views",
            fill.len()
        );
    }
    let fill_points = fill.len();
    points.extend(fill);
    colours.extend(fill_colours);
    let init = from_points(
        &points,
        &colours,
        &InitSettings {
            init_scale: cfg.init_scale,
            init_opacity: cfg.init_opacity,
            sh_degree: cfg.sh_degree,
        },
    );
    let train_dir = site.join("train");
    std::fs::create_dir_all(&train_dir).map_err(|e| TrainError::io(&train_dir, e))?;
    let ckpt: PathBuf = train_dir.join("checkpoint.bin");
    let resume = if run.resume && ckpt.is_file() {
        let c = checkpoint::load(&ckpt)?;
        if c.config.seed != cfg.seed || c.config.strategy != cfg.strategy {
            tracing::warn!(
                "resuming a checkpoint made with another seed or strategy; its state is used as is"
            );
        }
        Some(c)
    } else {
        None
    };
    let resumed_from = resume.as_ref().map(|c| c.step);
    let result = train(
        device,
        cfg,
        &data,
        init,
        RunFiles {
            checkpoint: Some(ckpt.clone()),
            resume,
            stop_after: None,
            stop: run.stop,
        },
        progress,
    )?;
    let ply = site.join("splats.ply");
    let frame_comment = match frame {
        Some(f) if f.is_metric() => "frame ENU z-up metres (site sparse/0)".to_string(),
        _ => "frame: the site's sparse/0 frame (arbitrary scale)".to_string(),
    };
    let degree_comment = format!("sh_degree {}", result.model.splats.sh_degree);
    let write = |path: &Path, splats: &gaussians::Gaussians, which: &str| {
        gaussians::write_ply(
            path,
            splats,
            &[
                &frame_comment,
                &degree_comment,
                "trained by swarmtwin train",
                which,
            ],
        )
    };
    // The held-out guard: the best evaluation, when it beats the last by more than the margin.
    let last = result.evaluations.last();
    let kept = result.best.as_ref().and_then(|b| {
        guard_keeps(b.step, &result.evaluations, cfg.keep_best_margin_db).map(|e| (b, e))
    });
    let last_ply = train_dir.join("splats_last.ply");
    let (kept_eval, renders) = match kept {
        Some((b, e)) => {
            tracing::warn!(
                "held-out PSNR peaked at step {} ({:.2} dB) and ended at {:.2} dB at step {}: {} is the step-{} \
                 model, the last one is {}",
                b.step,
                b.psnr,
                last.map_or(f32::NAN, |l| l.held_out.psnr),
                cfg.steps,
                ply.display(),
                b.step,
                last_ply.display()
            );
            write(&ply, &b.splats, &format!("held-out best, step {}", b.step))?;
            write(
                &last_ply,
                &result.model.splats,
                &format!("last step {}", cfg.steps),
            )?;
            (Some(e), &b.renders)
        }
        None => {
            write(
                &ply,
                &result.model.splats,
                &format!("last step {}", cfg.steps),
            )?;
            if last_ply.is_file() {
                std::fs::remove_file(&last_ply).map_err(|e| TrainError::io(&last_ply, e))?;
            }
            (last, &result.eval_renders)
        }
    };
    if run.save_eval_renders {
        let dir = train_dir.join("eval");
        std::fs::create_dir_all(&dir).map_err(|e| TrainError::io(&dir, e))?;
        for (v, r) in data.eval.iter().zip(renders) {
            let stem = Path::new(&v.name)
                .file_stem()
                .map_or(v.name.clone(), |s| s.to_string_lossy().into_owned());
            write_side_by_side(&dir.join(format!("{stem}.png")), v, r)?;
        }
    }
    let splats_kept = kept.map_or(result.model.len(), |(b, _)| b.splats.len());
    let report = json!({
        "steps": cfg.steps,
        "splats": splats_kept,
        // The kept model's held-out scores (the best evaluation's when the guard kept it, else the last's).
        "psnr_eval": kept_eval.map(|e| e.held_out.psnr),
        "ssim_eval": kept_eval.map(|e| e.held_out.ssim),
        "psnr_eval_interior": kept_eval.and_then(|e| e.held_out.interior()).map(|i| i.0),
        "ssim_eval_interior": kept_eval.and_then(|e| e.held_out.interior()).map(|i| i.1),
        "kept_step": kept_eval.map(|e| e.step),
        // The last step's, always.
        "psnr_eval_last": last.map(|e| e.held_out.psnr),
        "ssim_eval_last": last.map(|e| e.held_out.ssim),
        "psnr_eval_interior_last": last.and_then(|e| e.held_out.interior()).map(|i| i.0),
        "splats_last": result.model.len(),
        "splats_last_ply": kept.map(|_| last_ply.display().to_string()),
        "eval_views_interior": data.eval_interior.iter().filter(|i| **i).count(),
        "steps_per_second": result.steps_run as f64 / result.seconds.max(1e-9),
        "seconds": result.seconds,
        "config": cfg,
        "evaluations": result.evaluations,
        "adapter": result.adapter,
        "train_views": data.train.len(),
        "eval_views": data.eval.len(),
        "width": data.train[0].camera.width,
        "height": data.train[0].camera.height,
        "eval_width": data.eval.first().map(|v| v.camera.width),
        "eval_height": data.eval.first().map(|v| v.camera.height),
        "scene_scale": data.scene_scale,
        "ignored_cameras": data.ignored_cameras,
        "init_points": points.len(),
        "init_points_sparse": sparse_points,
        "init_points_fill": fill_points,
        "init_points_dropped": points_dropped,
        "final_loss": result.final_loss,
        "resumed_from_step": resumed_from,
        "splats_ply": ply.display().to_string(),
        "checkpoint": ckpt.display().to_string(),
    });
    let path = site.join("train.json");
    let tmp = path.with_extension("json.tmp");
    let text =
        serde_json::to_string_pretty(&report).map_err(|e| TrainError::io(&path, e.into()))?;
    std::fs::write(&tmp, text).map_err(|e| TrainError::io(&path, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| TrainError::io(&path, e))?;
    Ok(report)
}
