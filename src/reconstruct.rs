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
    /// Seed of COLMAP's random draws (RANSAC, the mapper's initial pair) and the arbitrary frame.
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

/// Run the stage and print its summary and where the site is; returns the parsed report.
pub fn run(a: Args, verbose: u8) -> Result<Value> {
    let output = a.output.clone();
    let report = run_quiet(a, verbose)?;
    println!("{}", summary(&report, &output));
    Ok(report)
}

/// [`run`] without printing (a benchmark's stdout is its JSON rows): the parsed report.
pub fn run_quiet(a: Args, verbose: u8) -> Result<Value> {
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
    crate::python::read_report(&report_path)
}

/// The two lines `reconstruct` prints: what it registered and in which frame, and where the site and report are.
pub fn summary(report: &Value, output: &std::path::Path) -> String {
    let g = |k: &str| report.get(k).cloned().unwrap_or(Value::Null);
    format!(
        "reconstructed {}/{} images, {} points, reprojection {:.2} px, {} ({} / {}, {:.0} s)\nsite: {} (report: {})",
        g("images_registered"),
        g("images_total"),
        g("points3d"),
        g("mean_reprojection_error_px").as_f64().unwrap_or(f64::NAN),
        frame_summary(&g("frame"), g("gps_rmse_m").as_f64()),
        g("matcher").as_str().unwrap_or("?"),
        g("mapper").as_str().unwrap_or("?"),
        g("seconds")
            .get("total")
            .and_then(Value::as_f64)
            .unwrap_or(0.0),
        output.display(),
        output.join("reconstruct.json").display()
    )
}

/// The frame `reconstruct` chose and the figure the choice rests on, rounded, with its unit: the 3-D GPS fit for a
/// full georeference, the horizontal one when the altitudes drift (they are not used then), none without GPS.
pub fn frame_summary(frame: &Value, gps_rmse_m: Option<f64>) -> String {
    let f = |k: &str| frame.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
    match (
        frame.get("type").and_then(Value::as_str),
        frame.get("georeference").and_then(Value::as_str),
    ) {
        (Some("enu"), Some("horizontal")) => format!(
            "ENU frame fitted to GPS horizontally (the altitudes drift), {} m horizontal RMSE",
            metres(f("gps_rmse_horizontal_m"))
        ),
        (Some("enu"), _) => format!(
            "ENU frame fitted to GPS, {} m RMSE",
            metres(gps_rmse_m.unwrap_or(f64::NAN))
        ),
        _ => "arbitrary frame (no usable GPS: no metric scale)".to_string(),
    }
}

/// A length rounded as it is read: centimetres below a metre, decimetres above.
fn metres(x: f64) -> String {
    if x.abs() < 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_names_the_figure_the_frame_rests_on() {
        let horizontal = serde_json::json!({"type": "enu", "georeference": "horizontal",
            "gps_rmse_horizontal_m": 16.84, "gps_rmse_vertical_m": 36.0});
        assert_eq!(
            frame_summary(&horizontal, Some(39.75299432865704)),
            "ENU frame fitted to GPS horizontally (the altitudes drift), 16.8 m horizontal RMSE"
        );
        let full = serde_json::json!({"type": "enu", "georeference": "full"});
        assert_eq!(
            frame_summary(&full, Some(0.0412)),
            "ENU frame fitted to GPS, 0.04 m RMSE"
        );
        let none = serde_json::json!({"type": "arbitrary"});
        assert!(frame_summary(&none, None).starts_with("arbitrary frame"));
    }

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
