//! `swarmtwin reconstruct IMAGES_DIR -o SITE_DIR`: runs the Python stage (`recon/drone_sfm`) and draws its
//! progress. The report is `SITE_DIR/reconstruct.json`; COLMAP's own log goes to `SITE_DIR/reconstruct.log`.

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result};
use serde_json::Value;

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Folder of photos (JPEG/PNG/TIFF; EXIF GPS makes the site metric ENU).
    pub images: PathBuf,
    /// Site folder to write (rerunning on it resumes).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Longest image side in pixels for the copies COLMAP uses (0: keep the originals' size).
    #[arg(long, default_value_t = 1600)]
    pub max_image_size: u32,
    /// auto | exhaustive | spatial | sequential.
    #[arg(long, default_value = "auto")]
    pub matcher: String,
    /// auto | incremental | global (auto: incremental, falling back to global when it registers too few).
    #[arg(long, default_value = "auto")]
    pub mapper: String,
    /// Image screening before SfM: auto (drop only clear blur/exposure outliers of the set), strict, off.
    #[arg(long, default_value = "auto")]
    pub screen: String,
    /// COLMAP camera model.
    #[arg(long, default_value = "SIMPLE_RADIAL")]
    pub camera_model: String,
    /// Ignore EXIF GPS (arbitrary scale).
    #[arg(long)]
    pub no_gps: bool,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl Args {
    /// The command's own defaults for `images` -> `output`, as `swarmtwin reconstruct IMAGES -o OUTPUT` parses them
    /// (the defaults live in the flags' attributes only).
    pub fn defaults(images: &std::path::Path, output: &std::path::Path) -> Self {
        #[derive(clap::Parser)]
        struct Cmd {
            #[command(flatten)]
            args: Args,
        }
        use clap::Parser;
        Cmd::parse_from([
            std::ffi::OsStr::new("reconstruct"),
            images.as_os_str(),
            std::ffi::OsStr::new("-o"),
            output.as_os_str(),
        ])
        .args
    }
}

/// Run the stage; returns the parsed report.
pub fn run(a: Args, verbose: u8) -> Result<Value> {
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "drone_sfm, pycolmap")?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    let log_path = a.output.join("reconstruct.log");
    let mut cmd = Command::new(&python);
    cmd.args(["-m", "drone_sfm", "reconstruct"])
        .arg(&a.images)
        .arg("-o")
        .arg(&a.output)
        .args(["--max-image-size", &a.max_image_size.to_string()])
        .args([
            "--matcher",
            &a.matcher,
            "--mapper",
            &a.mapper,
            "--screen",
            &a.screen,
            "--camera-model",
            &a.camera_model,
        ])
        .args(["--seed", &a.seed.to_string(), "--progress", "json"]);
    if a.no_gps {
        cmd.arg("--no-gps");
    }
    for _ in 0..verbose {
        cmd.arg("-v");
    }
    crate::python::run_stage(cmd, &log_path, verbose > 1, "reconstruction")?;
    let report_path = a.output.join("reconstruct.json");
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(&report_path)
            .with_context(|| format!("reading {}", report_path.display()))?,
    )
    .with_context(|| format!("parsing {}", report_path.display()))?;
    let g = |k: &str| report.get(k).cloned().unwrap_or(Value::Null);
    println!(
        "reconstructed {}/{} images, {} points, reprojection {:.2} px, frame {}, gps_rmse_m {} ({} / {}, {:.0} s)",
        g("images_registered"),
        g("images_total"),
        g("points3d"),
        g("mean_reprojection_error_px").as_f64().unwrap_or(f64::NAN),
        g("frame")
            .get("type")
            .and_then(Value::as_str)
            .unwrap_or("?"),
        g("gps_rmse_m"),
        g("matcher").as_str().unwrap_or("?"),
        g("mapper").as_str().unwrap_or("?"),
        g("seconds")
            .get("total")
            .and_then(Value::as_f64)
            .unwrap_or(0.0),
    );
    println!(
        "site: {} (report: {})",
        a.output.display(),
        report_path.display()
    );
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_flags_defaults() {
        let a = Args::defaults(std::path::Path::new("imgs"), std::path::Path::new("site"));
        assert_eq!(a.images, PathBuf::from("imgs"));
        assert_eq!(a.output, PathBuf::from("site"));
        assert_eq!(
            (
                a.max_image_size,
                a.matcher.as_str(),
                a.screen.as_str(),
                a.no_gps
            ),
            (1600, "auto", "auto", false)
        );
    }
}
