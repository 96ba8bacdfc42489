//! `swarmtwin validate IMAGES_DIR -o OUT_DIR`: the main job. Build the site (reconstruct -> train -> mesh), then fly
//! the same scenario and seed with ground-truth perception, with camera perception in each requested condition,
//! and with the realistic channel; write `OUT_DIR/report.json` (detection quality, the perception and channel
//! comparisons, seconds per stage) and `OUT_DIR/report.html` (one self-contained page). Finished stages and runs are
//! reused on a rerun (a run counts as finished once its `metrics.json` exists: it is written last, atomically).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use crate::simulate::{ChannelArg, PerceptionMode};

#[derive(clap::Args, Clone)]
pub struct Args {
    #[command(flatten)]
    pub site: crate::run::SiteOptions,
    /// Output folder: the site in OUT/site, the runs in OUT/runs, the report in OUT/report.{json,html}.
    #[arg(short, long)]
    pub output: PathBuf,
    /// A built-in scenario or a .toml scenario file.
    #[arg(long, default_value = "fission_fusion")]
    pub scenario: String,
    /// Weather and light for the camera runs, comma-separated (each is one camera run): clear, fog, dusk.
    #[arg(long, value_delimiter = ',', default_value = "clear")]
    pub conditions: Vec<String>,
    /// Also write every camera's frames of the first camera run (PNG per camera and tick, a mosaic per tick).
    #[arg(long)]
    pub record_frames: bool,
    /// Camera frame size WxH for the camera runs instead of the scenario's (256x144 by default; smaller is faster
    /// on a CPU adapter).
    #[arg(long)]
    pub camera_size: Option<String>,
    /// Perception ticks per simulated second for the camera runs instead of the scenario's.
    #[arg(long)]
    pub perception_hz: Option<f64>,
    /// Fly the runs again even when their outputs exist.
    #[arg(long)]
    pub rerun: bool,
}

/// One simulation of the validation: its name, folder and what differs from the ground-truth run.
struct RunSpec {
    name: String,
    perception: PerceptionMode,
    conditions: Option<String>,
    channel: Option<ChannelArg>,
    record: bool,
}

fn read_json(path: &Path) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The summary metrics compared across runs.
const COMPARED: [&str; 8] = [
    "fission_time_s",
    "fusion_time_s",
    "counterpoint_accuracy",
    "min_parent_distance_m",
    "collisions",
    "site_collisions",
    "mean_parent_sinr",
    "subswarm_sizes",
];

fn compared(metrics: &Value) -> Value {
    let mut m = serde_json::Map::new();
    for k in COMPARED {
        m.insert(k.into(), metrics.get(k).cloned().unwrap_or(Value::Null));
    }
    Value::Object(m)
}

pub fn run(a: Args, verbose: u8) -> Result<Value> {
    for c in &a.conditions {
        if swarm::perception::Conditions::preset(c).is_none() {
            bail!(
                "unknown condition {c:?} in --conditions: use any of {}",
                swarm::perception::Conditions::PRESETS.join(", ")
            );
        }
    }
    if a.conditions.is_empty() {
        bail!("--conditions is empty: name at least one of clear, fog, dusk");
    }
    let t_all = std::time::Instant::now();
    let site = a.output.join("site");
    let mut seconds: Vec<(String, f64)> = crate::run::build_site(&site, &a.site, verbose)?
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    let mut specs = vec![RunSpec {
        name: "ground_truth".into(),
        perception: PerceptionMode::GroundTruth,
        conditions: None,
        channel: None,
        record: false,
    }];
    for (k, c) in a.conditions.iter().enumerate() {
        specs.push(RunSpec {
            name: format!("camera_{c}"),
            perception: PerceptionMode::Camera,
            conditions: Some(c.clone()),
            channel: None,
            record: a.record_frames && k == 0,
        });
    }
    specs.push(RunSpec {
        name: "ground_truth_realistic_channel".into(),
        perception: PerceptionMode::GroundTruth,
        conditions: None,
        channel: Some(ChannelArg::Realistic),
        record: false,
    });
    let runs = a.output.join("runs");
    let mut metrics: Vec<(String, Value)> = Vec::new();
    for s in &specs {
        let dir = runs.join(&s.name);
        if a.rerun || !dir.join("metrics.json").is_file() {
            println!("validate: simulating {} ...", s.name);
            let t = std::time::Instant::now();
            crate::simulate::run(crate::simulate::Args {
                seed: Some(a.site.seed),
                perception: Some(s.perception),
                conditions: s.conditions.clone(),
                channel: s.channel,
                record_frames: s.record,
                camera_size: a.camera_size.clone(),
                perception_hz: a.perception_hz,
                ..crate::simulate::Args::defaults(&a.scenario, Some(site.clone()), dir.clone())
            })
            .with_context(|| format!("the {} run", s.name))?;
            seconds.push((format!("simulate_{}", s.name), t.elapsed().as_secs_f64()));
        } else {
            println!("validate: reusing {}", dir.display());
        }
        metrics.push((s.name.clone(), read_json(&dir.join("metrics.json"))?));
    }
    let get = |name: &str| {
        metrics
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m.clone())
            .unwrap_or(Value::Null)
    };
    let first_camera = format!("camera_{}", a.conditions[0]);
    let mut by_condition = serde_json::Map::new();
    for c in &a.conditions {
        let d = get(&format!("camera_{c}"))
            .get("detection")
            .cloned()
            .unwrap_or(Value::Null);
        by_condition.insert(c.clone(), d);
    }
    let main = get(&first_camera)
        .get("detection")
        .cloned()
        .unwrap_or(Value::Null);
    let seconds_obj: serde_json::Map<String, Value> =
        seconds.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
    let report = json!({
        "images": a.site.images,
        "site": site,
        "scenario": a.scenario,
        "seed": a.site.seed,
        "detection": {
            "conditions": a.conditions[0],
            "precision": main.get("precision"),
            "recall": main.get("recall"),
            "range_error_m": main.get("range_error_m"),
            "by_distance": main.get("by_distance"),
            "by_condition": by_condition,
        },
        "perception_comparison": {
            "ground_truth": compared(&get("ground_truth")),
            "camera": compared(&get(&first_camera)),
            "camera_conditions": a.conditions[0],
        },
        "channel_comparison": {
            "paper": compared(&get("ground_truth")),
            "realistic": compared(&get("ground_truth_realistic_channel")),
        },
        "runs": specs.iter().map(|s| (s.name.clone(), json!(runs.join(&s.name)))).collect::<serde_json::Map<_, _>>(),
        "seconds": seconds_obj,
        "seconds_total": t_all.elapsed().as_secs_f64(),
    });
    let json_path = a.output.join("report.json");
    swarm::output::write_atomic(
        &json_path,
        format!("{}\n", serde_json::to_string_pretty(&report)?).as_bytes(),
    )?;
    let html_path = a.output.join("report.html");
    let html = crate::report::html(&report, &site, &runs, &first_camera)?;
    swarm::output::write_atomic(&html_path, html.as_bytes())?;
    let f = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.2}"));
    println!(
        "\nvalidate: detection ({}) precision {} recall {} range error {} m; fission at {} s (ground truth) vs {} s (camera)",
        a.conditions[0],
        f(&report["detection"]["precision"]),
        f(&report["detection"]["recall"]),
        f(&report["detection"]["range_error_m"]),
        f(&report["perception_comparison"]["ground_truth"]["fission_time_s"]),
        f(&report["perception_comparison"]["camera"]["fission_time_s"]),
    );
    println!("  report  {}", html_path.display());
    println!("  json    {}", json_path.display());
    println!("  site    {}", site.display());
    println!("  runs    {}", runs.display());
    Ok(report)
}
