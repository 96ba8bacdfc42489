//! `swarmtwin validate IMAGES_DIR -o OUT_DIR`: the main job. Build the site (reconstruct -> train -> mesh), then fly
//! the same scenario with ground-truth perception, with camera perception in each requested condition, and with
//! the realistic channel, each over `--seeds N` seeds; evaluate the scenario's acceptance checks (`[expect]`) on
//! every run and seed; write `OUT_DIR/report.json` (the verdict, every run's metrics side by side, their spreads
//! over seeds, detection quality, seconds per stage), `OUT_DIR/report.html` (one self-contained page, the verdict
//! first) and, with `--junit FILE`, the verdict as JUnit XML. A failed check is exit status 1 (from the CLI).
//! Finished runs are reused on a rerun only when their key (the resolved configuration, site and policy:
//! [`crate::simulate::run_key`]) is the same; the report lists the reused ones.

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
    /// A built-in scenario or a .toml scenario file (its `[expect]` table holds acceptance checks).
    #[arg(long, default_value = "fission_fusion")]
    pub scenario: String,
    /// Weather and light for the camera runs, comma-separated (each is one camera run): clear, fog, dusk.
    #[arg(long, value_delimiter = ',', default_value = "clear")]
    pub conditions: Vec<String>,
    /// Also write every camera's frames of the first camera run (PNG per camera and tick, a mosaic per tick).
    #[arg(long)]
    pub record_frames: bool,
    /// Camera frame size WxH for the camera runs instead of the scenario's (256x144 by default; smaller is faster
    /// on a CPU adapter). Positive and even.
    #[arg(long)]
    pub camera_size: Option<String>,
    /// Perception ticks per simulated second for the camera runs instead of the scenario's.
    #[arg(long)]
    pub perception_hz: Option<f64>,
    /// Which rasteriser renders the camera runs' frames: auto (the wgpu passes on a GPU, the native CPU renderer
    /// on a CPU adapter such as lavapipe or without one), gpu, cpu.
    #[arg(long, default_value_t = splat_render::RendererKind::Auto)]
    pub renderer: splat_render::RendererKind,
    /// Detectors for the camera runs, comma-separated (each condition is flown with each): change (against the
    /// empty-site render: an oracle upper bound), egomotion (no map), onnx:PATH (your model). The first is the
    /// main one (`camera_<condition>`); the others' runs are `camera_<condition>_<detector>`, and the report
    /// compares them.
    #[arg(long, value_delimiter = ',', default_value = "change,egomotion")]
    pub detectors: Vec<String>,
    /// Fly every run for N seeds (from --seed on): the report gives each metric's mean, spread and 95 % interval
    /// and each check's pass rate (a check passes when at least its `rate` of the seeds pass, 95 % by default).
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Acceptance checks from a TOML file (an `[expect]` table, or `metric = "op value"` lines) over the
    /// scenario's own.
    #[arg(long)]
    pub expect: Option<PathBuf>,
    /// Write the verdict as JUnit XML (one test case per run and check) to this file.
    #[arg(long)]
    pub junit: Option<PathBuf>,
    /// Relative difference from the ground-truth run beyond which the comparison highlights a metric.
    #[arg(long, default_value_t = 0.1)]
    pub tolerance: f64,
    /// Fly the runs again even when finished runs with the same configuration exist.
    #[arg(long)]
    pub rerun: bool,
    /// Also fly the negative control: the first condition's camera run with the main detector made worse on purpose
    /// (`perception.detection.degrade`: half the aircraft missed, two false alarms per frame), as
    /// `camera_<condition>_negative_control`. It is left out of the verdict; the report says whether its checks
    /// failed as they should, so that a passing verdict is known to depend on perception.
    #[arg(long)]
    pub negative_control: bool,
    /// A trained confrontation policy (`swarmtwin train-policy`): the ground-truth run is flown a second time
    /// with it (`ground_truth_policy`), so the report compares the learned policy with the heuristic on the same
    /// seeds and checks.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// How many seeds of one run fly at once (0: one per core for the ground-truth runs; one at a time for the
    /// camera runs, whose renderer already takes every core). The report is the same whatever the number.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Fly the plan (every run times every seed) as tasks on the Ray cluster whose head is at HOST:PORT (as `ray
    /// start --head --port PORT` prints), through the runner sweeps use. Every node needs the site at the same
    /// path (OUT/site on a shared folder); the run folders come back here. The report is the same as here.
    #[arg(long)]
    pub address: Option<String>,
}

/// A finished validation: its report (`report.json`) and whether every check passed.
pub struct Validated {
    pub report: Value,
    pub passed: bool,
}

/// One simulation of the validation: its name, folder and what differs from the ground-truth run.
struct RunSpec {
    name: String,
    perception: PerceptionMode,
    conditions: Option<String>,
    /// The camera runs' detector (`perception.detection.detector`).
    detector: Option<String>,
    channel: Option<ChannelArg>,
    record: bool,
    /// The run flies this trained policy on top of the heuristic.
    policy: Option<PathBuf>,
    /// Config overrides (the negative control's degraded detector).
    overrides: toml::Table,
}

/// The negative control's config overrides: `Degrade::negative_control()` as `perception.detection.degrade`.
fn negative_control_overrides() -> toml::Table {
    let d = swarm::perception::Degrade::negative_control();
    let mut t = toml::Table::new();
    t.insert(
        "perception.detection.degrade.miss_rate".into(),
        d.miss_rate.into(),
    );
    t.insert(
        "perception.detection.degrade.false_alarms_per_frame".into(),
        d.false_alarms_per_frame.into(),
    );
    t
}

/// The summary metrics compared across runs (SINR in dB: the linear mean is dominated by the nearest links and
/// is not comparable between the channel models).
const COMPARED: [&str; 19] = [
    "fission_time_s",
    "fusion_time_s",
    "n_subswarms",
    "counterpoint_accuracy",
    "min_parent_distance_m",
    "collisions",
    "site_collisions",
    "final_polarization",
    "energy",
    "path_length_m",
    "mean_parent_sinr_db",
    "p5_parent_sinr_db",
    "detection.recall",
    "false_fissions",
    "missed_detections",
    "hota",
    "mota",
    "idf1",
    "id_switches",
];

/// Whether `x` differs from the ground truth's `gt` beyond `tol` (relative, with an absolute floor of `tol` for
/// values near 0); set vs unset differs.
fn differs(x: Option<f64>, gt: Option<f64>, tol: f64) -> bool {
    match (x, gt) {
        (Some(x), Some(g)) => (x - g).abs() > tol * g.abs().max(1.0),
        (None, None) => false,
        _ => true,
    }
}

/// Every run side by side, from each run's spreads over its seeds (`monte_carlo`): per metric each run's mean (the
/// value itself for one seed; none when a seed left it unset), its 95 % interval with several seeds, and whether
/// it differs from the first run's (ground truth) beyond `tol`.
fn comparison(
    groups: &[verdict::RunGroup],
    spreads: &serde_json::Map<String, Value>,
    tol: f64,
) -> Value {
    // (mean when every seed set it, 95 % interval, seeds that left it unset); None for a metric the run does
    // not produce at all (detection figures of a ground-truth run).
    let cell = |g: &verdict::RunGroup, k: &str| -> Option<(Option<f64>, Value, u64)> {
        let s = spreads.get(&g.name)?.get(k)?;
        let unset = s["unset"].as_u64().unwrap_or(g.seeds.len() as u64);
        let value = if unset == 0 { s["mean"].as_f64() } else { None };
        let ci = if g.seeds.len() > 1 && s["n"].as_u64().unwrap_or(0) > 0 {
            s["ci95"].clone()
        } else {
            Value::Null
        };
        Some((value, ci, unset))
    };
    let runs: Vec<Value> = groups.iter().map(|g| json!(g.name)).collect();
    let rows: Vec<Value> = COMPARED
        .iter()
        .map(|k| {
            let gt = groups.first().and_then(|g| cell(g, k));
            let cells: serde_json::Map<String, Value> = groups
                .iter()
                .map(|g| {
                    let v = match cell(g, k) {
                        Some((x, ci95, unset)) => json!({
                            "value": x,
                            "ci95": ci95,
                            "unset": unset,
                            // Against ground truth where it has the metric at all.
                            "differs": gt.as_ref().is_some_and(|(r, _, _)| differs(x, *r, tol)),
                        }),
                        None => {
                            json!({"value": null, "ci95": null, "unset": null, "differs": false})
                        }
                    };
                    (g.name.clone(), v)
                })
                .collect();
            json!({"metric": k, "runs": cells})
        })
        .collect();
    json!({"runs": runs, "tolerance": tol, "metrics": rows})
}

/// Everything `validate` refuses before any work (exit 2): unknown conditions, impossible camera sizes and
/// rates, no seeds, a negative tolerance, acceptance checks naming no metric.
fn check_args(a: &Args) -> Result<verdict::Checks> {
    if a.conditions.is_empty() {
        bail!("--conditions is empty: name at least one of clear, fog, dusk");
    }
    for c in &a.conditions {
        if swarm::perception::Conditions::preset(c).is_none() {
            bail!(
                "unknown condition {c:?} in --conditions: use any of {}",
                swarm::perception::Conditions::PRESETS.join(", ")
            );
        }
    }
    if a.detectors.is_empty() {
        bail!("--detectors is empty: name at least one of change, egomotion, onnx:PATH");
    }
    let mut names = std::collections::BTreeSet::new();
    for d in &a.detectors {
        let spec: swarm::perception::DetectorSpec =
            d.parse().map_err(|e| anyhow::anyhow!("--detectors: {e}"))?;
        match &spec {
            swarm::perception::DetectorSpec::Python => bail!(
                "--detectors python: a Python detector is a callable given to the package's simulate(detector=...)"
            ),
            swarm::perception::DetectorSpec::Onnx(p) if !p.is_file() => bail!(
                "--detectors {d}: no model file {}; export your detector to ONNX (e.g. `yolo export format=onnx`)",
                p.display()
            ),
            // Load it now: a model the decoder cannot read fails before the site is built.
            swarm::perception::DetectorSpec::Onnx(p) => {
                let cfg = swarm::load(&a.scenario, None)?.config().perception.clone();
                let size = match &a.camera_size {
                    Some(s) => crate::simulate::parse_camera_size(s)?,
                    None => (cfg.camera.width, cfg.camera.height),
                };
                perception::detector::onnx::OnnxDetector::load_for(
                    p,
                    &cfg.detection.onnx,
                    Some(size),
                )
                .map_err(|e| anyhow::anyhow!("--detectors {d}: {e}"))?;
            }
            _ => {}
        }
        if !names.insert(spec.short_name()) {
            bail!("--detectors names {} twice", spec.short_name());
        }
    }
    if let Some(size) = &a.camera_size {
        crate::simulate::parse_camera_size(size)?;
    }
    crate::simulate::check_perception_hz(a.perception_hz)?;
    if let Some(p) = &a.policy {
        // Read it now: a folder without a policy, or one trained on another scenario, fails before any work.
        let scenario = swarm::load(&a.scenario, None)?;
        crate::ppo::load_policy(p, scenario.name())
            .with_context(|| format!("--policy {}", p.display()))?;
    }
    if a.seeds == 0 {
        bail!("--seeds 0: fly at least one seed (--seeds 1 or more)");
    }
    if !(a.tolerance.is_finite() && a.tolerance >= 0.0) {
        bail!(
            "--tolerance {}: give a relative difference >= 0, e.g. 0.1",
            a.tolerance
        );
    }
    let mut table = swarm::expectations(&a.scenario)?;
    if let Some(path) = &a.expect {
        swarm::merge_expectations(&mut table, verdict::Checks::read_table(path)?);
    }
    let known = crate::simulate::metric_names(swarm::load(&a.scenario, None)?.as_ref(), true);
    let where_ = a
        .expect
        .as_ref()
        .map_or(a.scenario.clone(), |p| p.display().to_string());
    verdict::Checks::parse(&table, &known)
        .with_context(|| format!("the acceptance checks of {where_}"))
}

/// A camera run's name: `camera_<condition>` for the main detector, `camera_<condition>_<detector>` for the others.
fn camera_run_name(condition: &str, detector: &str, main: bool) -> String {
    if main {
        return format!("camera_{condition}");
    }
    let short = detector
        .parse::<swarm::perception::DetectorSpec>()
        .map_or_else(|_| detector.to_string(), |s| s.short_name());
    format!("camera_{condition}_{short}")
}

fn cell_str(v: &Value) -> String {
    v.as_str().map_or_else(|| v.to_string(), str::to_string)
}

/// The folder of one seed of a run: `runs/<name>` with one seed, `runs/<name>/seed_<s>` with several.
fn seed_dir(runs: &Path, name: &str, seed: u64, several: bool) -> PathBuf {
    if several {
        runs.join(name).join(format!("seed_{seed}"))
    } else {
        runs.join(name)
    }
}

pub fn run(a: Args, verbose: u8) -> Result<Validated> {
    let checks = check_args(&a)?;
    let seeds = crate::simulate::seed_list(Some(a.site.seed), &a.scenario, a.seeds)?;
    let several = seeds.len() > 1;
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
        detector: None,
        channel: None,
        record: false,
        policy: None,
        overrides: toml::Table::new(),
    }];
    if let Some(p) = &a.policy {
        specs.push(RunSpec {
            name: "ground_truth_policy".into(),
            perception: PerceptionMode::GroundTruth,
            conditions: None,
            detector: None,
            channel: None,
            record: false,
            policy: Some(p.clone()),
            overrides: toml::Table::new(),
        });
    }
    for (j, d) in a.detectors.iter().enumerate() {
        for (k, c) in a.conditions.iter().enumerate() {
            specs.push(RunSpec {
                name: camera_run_name(c, d, j == 0),
                perception: PerceptionMode::Camera,
                conditions: Some(c.clone()),
                detector: Some(d.clone()),
                channel: None,
                record: a.record_frames && k == 0 && j == 0,
                policy: None,
                overrides: toml::Table::new(),
            });
        }
    }
    let control_name = format!("camera_{}_negative_control", a.conditions[0]);
    if a.negative_control {
        specs.push(RunSpec {
            name: control_name.clone(),
            perception: PerceptionMode::Camera,
            conditions: Some(a.conditions[0].clone()),
            detector: Some(a.detectors[0].clone()),
            channel: None,
            record: false,
            policy: None,
            overrides: negative_control_overrides(),
        });
    }
    specs.push(RunSpec {
        name: "ground_truth_realistic_channel".into(),
        perception: PerceptionMode::GroundTruth,
        conditions: None,
        detector: None,
        channel: Some(ChannelArg::Realistic),
        record: false,
        policy: None,
        overrides: toml::Table::new(),
    });
    let runs = a.output.join("runs");
    // The plan: every run times every seed, the finished ones reused, built once and flown as one.
    let mut reused: Vec<String> = Vec::new();
    let mut flown: Vec<String> = Vec::new();
    let mut todo = Vec::new();
    // Per run: (seed, folder, index into the flown results when flown now).
    let mut planned: Vec<Vec<(u64, PathBuf, Option<usize>)>> = Vec::new();
    for s in &specs {
        let mut mine = Vec::new();
        for (k, &seed) in seeds.iter().enumerate() {
            let dir = seed_dir(&runs, &s.name, seed, several);
            // The camera's size and rate are camera runs' settings: the others' configuration (and so their key)
            // does not change with them.
            let camera = s.perception == PerceptionMode::Camera;
            let sim = crate::simulate::Args {
                seed: Some(seed),
                perception: Some(s.perception),
                conditions: s.conditions.clone(),
                channel: s.channel,
                record_frames: s.record && k == 0,
                camera_size: a.camera_size.clone().filter(|_| camera),
                perception_hz: a.perception_hz.filter(|_| camera),
                renderer: a.renderer,
                detector: s.detector.clone(),
                policy: s.policy.clone(),
                overrides: s.overrides.clone(),
                ..crate::simulate::Args::defaults(&a.scenario, Some(site.clone()), dir.clone())
            };
            let key = crate::simulate::run_key(&sim, crate::simulate::resolve(&sim)?.as_ref())?;
            let label = if several {
                format!("{} seed {seed}", s.name)
            } else {
                s.name.clone()
            };
            if !a.rerun && crate::simulate::is_finished(&dir, &key) {
                println!("validate: reusing {label} ({})", dir.display());
                reused.push(label);
                mine.push((seed, dir, None));
            } else {
                flown.push(label.clone());
                mine.push((seed, dir, Some(todo.len())));
                todo.push((label, sim));
            }
        }
        planned.push(mine);
    }
    let t = std::time::Instant::now();
    let runner = crate::simulate::Runner::new(a.address.as_deref(), a.jobs);
    let results = crate::simulate::fly_plan("validate", todo, &runner, &runs.join("plan.jsonl"))?;
    seconds.push(("simulate".into(), t.elapsed().as_secs_f64()));
    let mut groups: Vec<verdict::RunGroup> = Vec::new();
    for (s, mine) in specs.iter().zip(planned) {
        let mut group = verdict::RunGroup {
            name: s.name.clone(),
            seeds: Vec::new(),
        };
        // Each run's own seconds, its seeds' summed (they may have flown side by side).
        let mut own = 0.0;
        for (seed, dir, index) in mine {
            if let Some(i) = index {
                own += results[i].seconds;
            }
            group
                .seeds
                .push((seed, crate::read_json(&dir.join("metrics.json"))?));
        }
        seconds.push((format!("simulate_{}", s.name), own));
        groups.push(group);
    }
    // The negative control stands apart: its checks should fail, and it is no part of the verdict.
    let (control, groups): (Vec<_>, Vec<_>) =
        groups.into_iter().partition(|g| g.name == control_name);
    let verdict = verdict::Verdict::evaluate(&checks, &groups);
    let control = control.first().map(|g| {
        let v = verdict::Verdict::evaluate(&checks, std::slice::from_ref(g));
        let seeds_failing = g
            .seeds
            .iter()
            .filter(|(seed, m)| {
                let one = verdict::RunGroup {
                    name: g.name.clone(),
                    seeds: vec![(*seed, m.clone())],
                };
                !verdict::Verdict::evaluate(&checks, &[one]).passed
            })
            .count();
        let d = swarm::perception::Degrade::negative_control();
        json!({
            "run": g.name,
            "setting": {"miss_rate": d.miss_rate, "false_alarms_per_frame": d.false_alarms_per_frame},
            "failed_as_it_should": !v.passed,
            "seeds_failing": seeds_failing,
            "seeds": g.seeds.len(),
            "verdict": v,
        })
    });
    let get = |name: &str| {
        groups
            .iter()
            .find(|g| g.name == name)
            .and_then(|g| g.seeds.first())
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
    // Each detector's detection quality in each condition (first seed), the main detector first.
    let by_detector: Vec<Value> = a
        .detectors
        .iter()
        .enumerate()
        .flat_map(|(j, d)| {
            let get = &get;
            a.conditions.iter().map(move |c| {
                let m = get(&camera_run_name(c, d, j == 0))
                    .get("detection")
                    .cloned()
                    .unwrap_or(Value::Null);
                json!({
                    "detector": d,
                    "run": camera_run_name(c, d, j == 0),
                    "conditions": c,
                    "precision": m.get("precision"),
                    "recall": m.get("recall"),
                    "range_error_m": m.get("range_error_m"),
                    "by_distance": m.get("by_distance"),
                    "frames_per_second": m.get("frames_per_second"),
                })
            })
        })
        .collect();
    let seconds_obj: serde_json::Map<String, Value> =
        seconds.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
    let scenario = swarm::load(&a.scenario, None)?;
    let spreads: serde_json::Map<String, Value> = groups
        .iter()
        .map(|g| {
            let ms: Vec<Value> = g.seeds.iter().map(|(_, m)| m.clone()).collect();
            (
                g.name.clone(),
                crate::simulate::spreads_json(scenario.as_ref(), &ms),
            )
        })
        .collect();
    let report = json!({
        "verdict": verdict,
        "images": a.site.images,
        "site": site,
        "scenario": a.scenario,
        "seed": a.site.seed,
        "seeds": seeds,
        "comparison": comparison(&groups, &spreads, a.tolerance),
        "monte_carlo": spreads,
        "negative_control": control,
        "detection": {
            "conditions": a.conditions[0],
            "precision": main.get("precision"),
            "recall": main.get("recall"),
            "range_error_m": main.get("range_error_m"),
            "by_distance": main.get("by_distance"),
            "by_condition": by_condition,
            "detector": a.detectors[0],
            "by_detector": by_detector,
        },
        "runs": specs.iter().map(|s| (s.name.clone(), json!(runs.join(&s.name)))).collect::<serde_json::Map<_, _>>(),
        "reused": reused,
        "flown": flown,
        "seconds": seconds_obj,
        "seconds_total": t_all.elapsed().as_secs_f64(),
    });
    let json_path = a.output.join("report.json");
    crate::write_atomic(
        &json_path,
        format!("{}\n", serde_json::to_string_pretty(&report)?).as_bytes(),
    )?;
    let pictures = seed_dir(&runs, &first_camera, seeds[0], several);
    let gt_pictures = seed_dir(&runs, "ground_truth", seeds[0], several);
    let html_path = a.output.join("report.html");
    let html = crate::report::html(&report, &site, &gt_pictures, &pictures)?;
    crate::write_atomic(&html_path, html.as_bytes())?;
    if let Some(path) = &a.junit {
        let xml = verdict::junit::junit_xml(&verdict, "swarmtwin.validate");
        crate::write_atomic(path, xml.as_bytes())
            .with_context(|| format!("writing the JUnit file {}", path.display()))?;
    }
    let f = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.2}"));
    println!(
        "\nvalidate: detection ({}, {}) precision {} recall {} range error {} m",
        a.conditions[0],
        a.detectors[0],
        f(&report["detection"]["precision"]),
        f(&report["detection"]["recall"]),
        f(&report["detection"]["range_error_m"]),
    );
    if a.detectors.len() > 1 {
        println!(
            "\n{:<24} {:<8} {:>9} {:>7} {:>11} {:>9}",
            "detector", "cond.", "precision", "recall", "range err m", "frames/s"
        );
        for r in &by_detector {
            println!(
                "{:<24} {:<8} {:>9} {:>7} {:>11} {:>9}",
                cell_str(&r["detector"]),
                cell_str(&r["conditions"]),
                f(&r["precision"]),
                f(&r["recall"]),
                f(&r["range_error_m"]),
                f(&r["frames_per_second"]),
            );
        }
    }
    println!("\n{}", verdict.table());
    if let Some(c) = &report["negative_control"].as_object() {
        println!(
            "  negative control ({}: half the aircraft missed, 2 false alarms per frame): {} on {} of {} seeds{}",
            cell_str(&c["run"]),
            if c["failed_as_it_should"] == true {
                "FAIL"
            } else {
                "PASS"
            },
            c["seeds_failing"],
            c["seeds"],
            if c["failed_as_it_should"] == true {
                ", as it should: the verdict depends on perception"
            } else {
                ": the checks do not notice a degraded detector"
            }
        );
    }
    println!("  report  {}", html_path.display());
    println!("  json    {}", json_path.display());
    if let Some(p) = &a.junit {
        println!("  junit   {}", p.display());
    }
    println!("  site    {}", site.display());
    println!("  runs    {}", runs.display());
    Ok(Validated {
        passed: verdict.passed,
        report,
    })
}
