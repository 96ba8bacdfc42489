//! Splat training on the shipped surveys (`bench train`).

use anyhow::{Result, bail};

use super::args::Args;

/// A site folder for the banana photos with the COLMAP model Brush trained from (`shared/datasets/banana_brush`).
/// A folder of `../shared/datasets` (beside the repository), or an error saying where it was looked for.
pub(super) fn shared_dataset(rel: &str) -> Result<std::path::PathBuf> {
    let p = crate::repo_root().join("../shared/datasets").join(rel);
    if !p.is_dir() {
        bail!(
            "{} is missing (the shared datasets are expected beside the repository)",
            p.display()
        );
    }
    Ok(p)
}

pub(super) fn banana_site(dir: &std::path::Path) -> Result<std::path::PathBuf> {
    let model = shared_dataset("banana_brush/sparse/0")?;
    let images = shared_dataset("banana/images")?;
    let site = dir.join("banana_site");
    std::fs::create_dir_all(site.join("sparse/0"))?;
    for f in std::fs::read_dir(&model)? {
        let f = f?;
        std::fs::copy(f.path(), site.join("sparse/0").join(f.file_name()))?;
    }
    if !site.join("images").exists() {
        std::os::unix::fs::symlink(images.canonicalize()?, site.join("images"))?;
    }
    std::fs::write(
        site.join("reconstruct.json"),
        r#"{"frame": {"type": "arbitrary"}}"#,
    )?;
    Ok(site)
}

pub(super) fn bench_train(a: &Args) -> Result<()> {
    for &renderer in &a.renderers {
        let (ctx, why) = splat_render::select::resolve(renderer)?;
        eprintln!("bench train: {why}");
        bench_train_on(a, splat_train::Device::of(ctx.as_ref()))?;
    }
    Ok(())
}

pub(super) fn bench_train_on(a: &Args, device: splat_train::Device<'_>) -> Result<()> {
    let print = |b: &serde_json::Value| {
        if a.json {
            println!("{b}");
        } else {
            println!(
                "{:<28} {}x{}  {} steps  {} splats  {:.2} steps/s  held-out {:.2} dB / {:.3} SSIM",
                b["scene"].as_str().unwrap_or(""),
                b["width"],
                b["height"],
                b["steps"],
                b["splats"],
                b["steps_per_second"].as_f64().unwrap_or(0.0),
                b["psnr_eval"].as_f64().unwrap_or(f64::NAN),
                b["ssim_eval"].as_f64().unwrap_or(f64::NAN)
            );
        }
    };
    let mut b = serde_json::to_value(splat_train::bench::synthetic_run(
        device,
        128,
        a.synthetic_steps,
        0,
    )?)?;
    b["renderer"] = device.path().to_string().into();
    print(&b);
    if a.banana_steps > 0 {
        let tmp = tempfile::tempdir()?;
        let cfg = splat_train::TrainConfig {
            steps: a.banana_steps,
            max_resolution: 200,
            seed: 42,
            ..Default::default()
        };
        print(&train_row(
            device,
            "banana (Brush's COLMAP model)",
            &banana_site(tmp.path())?,
            &cfg,
        )?);
        // End to end as a user runs it: our own reconstruction of the photos (800 px), then the same training.
        if a.banana_ours {
            let ours = tmp.path().join("banana_ours");
            let rep = crate::reconstruct::run(
                crate::reconstruct::Args {
                    max_image_size: 800,
                    ..crate::reconstruct::Args::defaults(&shared_dataset("banana/images")?, &ours)
                },
                0,
            )?;
            let mut r = train_row(device, "banana (our reconstruction, 800 px)", &ours, &cfg)?;
            r["images_registered"] = rep["images_registered"].clone();
            print(&r);
        }
    }
    if a.brighton {
        // The drone survey users bring: the shipped photos, our reconstruction, the demo budget.
        let tmp = tempfile::tempdir()?;
        let site = tmp.path().join("brighton");
        let images = crate::repo_root().join("datasets/brighton_beach/images");
        crate::reconstruct::run(crate::reconstruct::Args::defaults(&images, &site), 0)?;
        let mut cfg = splat_train::TrainConfig::default();
        splat_train::Preset::Demo.apply(&mut cfg);
        print(&train_row(
            device,
            "brighton (our reconstruction, demo preset)",
            &site,
            &cfg,
        )?);
    }
    Ok(())
}

/// Train `site` with `cfg` and return the benchmark row (the keys of `train.json` that compare runs).
pub(super) fn train_row(
    device: splat_train::Device<'_>,
    scene: &str,
    site: &std::path::Path,
    cfg: &splat_train::TrainConfig,
) -> Result<serde_json::Value> {
    let r = splat_train::site::train_site(device, site, cfg, &Default::default(), &mut |_| {})?;
    let mut row = serde_json::json!({ "scene": scene, "renderer": device.path().to_string() });
    for k in [
        "width",
        "height",
        "steps",
        "splats",
        "steps_per_second",
        "psnr_eval",
        "ssim_eval",
        "psnr_eval_interior",
        "ssim_eval_interior",
        "kept_step",
        "psnr_eval_last",
        "adapter",
        "seconds",
        "train_views",
        "ignored_cameras",
    ] {
        row[k] = r[k].clone();
    }
    Ok(row)
}
