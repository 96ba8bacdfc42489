//! `swarmtwin reconstruct IMAGES_DIR -o SITE_DIR`: runs the Python stage (`recon/drone_sfm`) and draws its
//! progress. The report is `SITE_DIR/reconstruct.json`; COLMAP's own log goes to `SITE_DIR/reconstruct.log`.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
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
    /// COLMAP camera model.
    #[arg(long, default_value = "SIMPLE_RADIAL")]
    pub camera_model: String,
    /// Ignore EXIF GPS (arbitrary scale).
    #[arg(long)]
    pub no_gps: bool,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

struct Bars {
    multi: MultiProgress,
    current: Option<(String, ProgressBar)>,
}

impl Bars {
    fn bar(&mut self, step: &str, total: u64) -> &ProgressBar {
        if self.current.as_ref().map(|(s, _)| s.as_str()) != Some(step) {
            if let Some((_, b)) = self.current.take() {
                b.finish();
            }
            let b = self.multi.add(ProgressBar::new(total.max(1)));
            b.set_style(
                ProgressStyle::with_template(
                    "{prefix:>8} [{bar:30}] {pos}/{len} {elapsed_precise} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b.set_prefix(step.to_string());
            self.current = Some((step.to_string(), b));
        }
        &self.current.as_ref().expect("set above").1
    }
}

/// Run the stage; returns the parsed report.
pub fn run(a: Args, verbose: u8) -> Result<Value> {
    let python = crate::python::interpreter()?;
    crate::python::check(&python)?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create {}", a.output.display()))?;
    let log_path = a.output.join("reconstruct.log");
    let mut log = std::fs::File::create(&log_path)
        .with_context(|| format!("cannot write {}", log_path.display()))?;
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
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("cannot start {}", python.display()))?;
    let stderr = child.stderr.take().expect("piped");
    let echo = verbose > 1;
    let err_thread = std::thread::spawn(move || {
        let mut lines = Vec::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if echo {
                eprintln!("{line}");
            }
            lines.push(line);
        }
        lines
    });
    let mut bars = Bars {
        multi: MultiProgress::new(),
        current: None,
    };
    let mut error: Option<Value> = None;
    for line in BufReader::new(child.stdout.take().expect("piped")).lines() {
        let line = line.context("reading the reconstruction's output")?;
        let Ok(ev) = serde_json::from_str::<Value>(&line) else {
            writeln!(log, "{line}").ok();
            continue;
        };
        let s = |k: &str| ev.get(k).and_then(Value::as_str).unwrap_or("").to_string();
        match s("event").as_str() {
            "step" => {
                let total = ev.get("total").and_then(Value::as_u64).unwrap_or(1);
                let b = bars.bar(&s("step"), total);
                b.set_message(s("detail"));
                if s("state") == "done" {
                    b.finish_with_message(s("detail"));
                }
            }
            "progress" => {
                let total = ev.get("total").and_then(Value::as_u64).unwrap_or(1);
                let b = bars.bar(&s("step"), total);
                b.set_length(total.max(1));
                b.set_position(ev.get("done").and_then(Value::as_u64).unwrap_or(0));
                b.set_message(s("detail"));
            }
            "log" => {
                let msg = s("message");
                match s("level").as_str() {
                    "warn" => bars.multi.suspend(|| tracing::warn!("{msg}")),
                    "info" => bars.multi.suspend(|| tracing::info!("{msg}")),
                    _ => bars.multi.suspend(|| tracing::debug!("{msg}")),
                }
            }
            "error" => error = Some(ev),
            _ => {}
        }
    }
    if let Some((_, b)) = bars.current.take() {
        b.finish();
    }
    let status = child.wait().context("waiting for the reconstruction")?;
    let stderr_lines = err_thread.join().unwrap_or_default();
    for l in &stderr_lines {
        writeln!(log, "{l}").ok();
    }
    if let Some(e) = error {
        let msg = e
            .get("message")
            .and_then(Value::as_str)
            .unwrap_or("reconstruction failed");
        let hint = e.get("hint").and_then(Value::as_str).unwrap_or("");
        bail!("{msg}\n  hint: {hint}");
    }
    if !status.success() {
        let tail: Vec<&String> = stderr_lines
            .iter()
            .rev()
            .take(15)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        bail!(
            "the reconstruction stage failed ({status}); last lines of {}:\n{}",
            log_path.display(),
            tail.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("\n")
        );
    }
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
