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
            let rep = reconstruct(crate::reconstruct::Args {
                max_image_size: 800,
                ..crate::reconstruct::Args::defaults(&shared_dataset("banana/images")?, &ours)
            })?;
            let mut r = train_row(device, "banana (our reconstruction, 800 px)", &ours, &cfg)?;
            r["images_registered"] = rep["images_registered"].clone();
            print(&r);
        }
    }
    for survey in surveys(&a.surveys)? {
        // The drone surveys users bring, end to end: the photos, our reconstruction, then each preset on it.
        let tmp = tempfile::tempdir()?;
        let site = tmp.path().join(survey.name);
        let mut args = crate::reconstruct::Args::defaults(&survey.images()?, &site);
        args.max_image_size = survey.max_image_size.unwrap_or(args.max_image_size);
        let rep = reconstruct(args)?;
        for preset in presets(&a.presets)? {
            let mut cfg = splat_train::TrainConfig {
                seed: a.survey_seed,
                ..Default::default()
            };
            preset.apply(&mut cfg);
            let mut r = train_row(
                device,
                &format!(
                    "{} (our reconstruction, {} preset)",
                    survey.name,
                    preset.name()
                ),
                &site,
                &cfg,
            )?;
            r["survey"] = survey.name.into();
            r["preset"] = preset.name().into();
            r["seed"] = a.survey_seed.into();
            r["images_registered"] = rep["images_registered"].clone();
            // Each preset starts from the reconstruction: training reads only sparse/0 and the photos (and a
            // checkpoint only when resuming), so the previous preset's outputs are overwritten, not built on.
            print(&r);
        }
    }
    Ok(())
}

/// Reconstruct a survey for a row, its summary on stderr (stdout holds the rows).
fn reconstruct(args: crate::reconstruct::Args) -> Result<serde_json::Value> {
    let output = args.output.clone();
    let report = crate::reconstruct::run_quiet(args, 0)?;
    eprintln!("{}", crate::reconstruct::summary(&report, &output));
    Ok(report)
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

/// A shipped drone survey `bench train` reconstructs and trains.
#[derive(Debug)]
struct Survey {
    name: &'static str,
    /// Inside the repository (`true`) or in `../shared/datasets` (`false`).
    in_repo: bool,
    rel: &'static str,
    /// The reconstruction's `--max-image-size` (None: the command's default).
    max_image_size: Option<u32>,
}

impl Survey {
    fn images(&self) -> Result<std::path::PathBuf> {
        if self.in_repo {
            Ok(crate::repo_root().join(self.rel))
        } else {
            shared_dataset(self.rel)
        }
    }
}

const SURVEYS: [Survey; 2] = [
    Survey {
        name: "brighton",
        in_repo: true,
        rel: "datasets/brighton_beach/images",
        max_image_size: None,
    },
    // 75 photos: 800 px keeps its reconstruction near two minutes here (75/75 registered).
    Survey {
        name: "caliterra",
        in_repo: false,
        rel: "caliterra/images",
        max_image_size: Some(800),
    },
];

fn surveys(names: &[String]) -> Result<Vec<&'static Survey>> {
    names
        .iter()
        .filter(|n| !n.is_empty() && n.as_str() != "none")
        .map(|n| {
            SURVEYS.iter().find(|s| s.name == n).ok_or_else(|| {
                anyhow::anyhow!("--surveys: unknown survey {n:?}; use brighton, caliterra or none")
            })
        })
        .collect()
}

fn presets(names: &[String]) -> Result<Vec<splat_train::Preset>> {
    names
        .iter()
        .map(|n| {
            n.parse()
                .map_err(|e: String| anyhow::anyhow!("--presets: {e}"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn survey_and_preset_names_parse_or_say_what_is_allowed() {
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let got: Vec<_> = surveys(&names(&["caliterra", "brighton"]))
            .unwrap()
            .iter()
            .map(|s| s.name)
            .collect();
        assert_eq!(got, ["caliterra", "brighton"]);
        assert!(surveys(&names(&["none"])).unwrap().is_empty());
        let e = surveys(&names(&["lund"])).unwrap_err().to_string();
        assert!(
            e.contains("--surveys") && e.contains("\"lund\"") && e.contains("caliterra"),
            "{e}"
        );
        assert_eq!(
            presets(&names(&["quality", "demo"])).unwrap(),
            [splat_train::Preset::Quality, splat_train::Preset::Demo]
        );
        let e = presets(&names(&["fast"])).unwrap_err().to_string();
        assert!(
            e.contains("--presets") && e.contains("demo, default or quality"),
            "{e}"
        );
    }
}
