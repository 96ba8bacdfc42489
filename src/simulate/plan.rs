//! A plan of runs and where it flies: each run one seed of one configuration, into its own folder, flown here
//! (`--jobs` at once) or on a Ray cluster (`--address`) through the runner sweeps use (the Python package's
//! `swarmtwin._ray`). `simulate --seeds` and `validate` build their plan once and fly it with [`fly_plan`].

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result, bail};

use super::{Args, resolve, run};

/// Where a plan's runs fly.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Runner {
    /// In this process, `jobs` seeds of a run at once (0: [`parallel_jobs`]' choice per run).
    Local { jobs: usize },
    /// As tasks on the Ray cluster whose head is at `address` (`HOST:PORT`, as `ray start --head` prints). Every
    /// node needs the site at the same path (a shared folder, as for sweeps); the run folders come back to this
    /// machine.
    Ray { address: String },
}

impl Runner {
    /// `--address` when given, else `--jobs`.
    pub fn new(address: Option<&str>, jobs: usize) -> Self {
        match address {
            Some(a) => Runner::Ray {
                address: a.to_string(),
            },
            None => Runner::Local { jobs },
        }
    }
}

/// One run flown: its metrics (`metrics.json`) and its own wall seconds.
#[derive(Clone, Debug)]
pub struct Flown {
    pub metrics: serde_json::Value,
    pub seconds: f64,
}

/// How many runs of `a` fly at once for `jobs` (`--jobs`; 0: one per core for ground-truth runs, one for camera
/// runs, whose renderer already takes every core).
pub fn parallel_jobs(a: &Args, jobs: usize) -> Result<usize> {
    if jobs > 0 {
        return Ok(jobs);
    }
    let camera = resolve(a)?.config().perception.mode == swarm::threats::ThreatSource::Camera;
    Ok(if camera {
        1
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    })
}

/// Fly every run of `runs` (each one seed of one run, into its own folder, with its label), `jobs` at once, and
/// give each one's result in the order of `runs` whatever the order they finish in: each run is a function of
/// its arguments and seed alone, so the metrics are the same as one after the other. `stage` names the command in
/// the line each run prints as it starts. Beside others a run draws no progress bar of its own. The first failure
/// stops the runs not yet started and is returned, naming its run.
pub fn fly_all(stage: &str, runs: Vec<(String, Args)>, jobs: usize) -> Result<Vec<Flown>> {
    use rayon::prelude::*;
    let fly = |(label, a): (String, Args)| {
        println!("{stage}: simulating {label} ...");
        let t = std::time::Instant::now();
        let metrics = run(a).with_context(|| format!("the {label} run"))?;
        Ok(Flown {
            metrics,
            seconds: t.elapsed().as_secs_f64(),
        })
    };
    if jobs <= 1 || runs.len() <= 1 {
        return runs.into_iter().map(fly).collect();
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("starting the worker threads")?;
    pool.install(|| {
        runs.into_par_iter()
            .map(|(label, a)| {
                fly((
                    label,
                    Args {
                        no_progress: true,
                        ..a
                    },
                ))
            })
            .collect()
    })
}

/// Fly the plan `runs` on `runner`, results in the order of `runs`. Here, the runs that may fly side by side
/// ([`parallel_jobs`] > 1: ground truth) fly first, `jobs` at once, then the others one at a time. On Ray, the
/// plan is written to `plan_file` (JSON lines: `label`, `args`) and handed to `python -m swarmtwin.plan`, which
/// flies each run as a task and writes its folder here as it finishes; `plan_file` with `.results.jsonl` gets
/// each run's status and seconds.
pub fn fly_plan(
    stage: &str,
    runs: Vec<(String, Args)>,
    runner: &Runner,
    plan_file: &Path,
) -> Result<Vec<Flown>> {
    match runner {
        Runner::Local { jobs } => {
            // Per number at once: (position in the plan, run).
            type Indexed = Vec<(usize, (String, Args))>;
            let mut by_jobs: std::collections::BTreeMap<usize, Indexed> = Default::default();
            for (i, r) in runs.into_iter().enumerate() {
                by_jobs
                    .entry(parallel_jobs(&r.1, *jobs)?)
                    .or_default()
                    .push((i, r));
            }
            let mut out: Vec<(usize, Flown)> = Vec::new();
            // The most parallel first: the short ground-truth runs, then the camera runs.
            for (j, group) in by_jobs.into_iter().rev() {
                let (index, runs): (Vec<usize>, Vec<_>) = group.into_iter().unzip();
                out.extend(index.into_iter().zip(fly_all(stage, runs, j)?));
            }
            out.sort_by_key(|(i, _)| *i);
            Ok(out.into_iter().map(|(_, f)| f).collect())
        }
        Runner::Ray { address } => fly_on_ray(stage, runs, address, plan_file),
    }
}

/// The results file of a plan file: `plan.jsonl` -> `plan.results.jsonl`.
fn results_file(plan_file: &Path) -> std::path::PathBuf {
    plan_file.with_extension("results.jsonl")
}

fn fly_on_ray(
    stage: &str,
    runs: Vec<(String, Args)>,
    address: &str,
    plan_file: &Path,
) -> Result<Vec<Flown>> {
    if runs.is_empty() {
        return Ok(Vec::new());
    }
    if runs.iter().any(|(_, a)| a.custom_detector.is_some()) {
        bail!(
            "a detector built in code (a Python callable) cannot fly on a Ray cluster: leave --address out"
        );
    }
    let mut text = String::new();
    for (label, a) in &runs {
        text.push_str(&serde_json::to_string(
            &serde_json::json!({"label": label, "args": a}),
        )?);
        text.push('\n');
    }
    if let Some(dir) = plan_file.parent() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the folder of {}", plan_file.display()))?;
    }
    crate::write_atomic(plan_file, text.as_bytes())
        .with_context(|| format!("writing the plan {}", plan_file.display()))?;
    let results = results_file(plan_file);
    let _ = std::fs::remove_file(&results);
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "swarmtwin, ray")?;
    println!(
        "{stage}: flying {} runs on the Ray cluster at {address}",
        runs.len()
    );
    let status = Command::new(&python)
        .args(["-m", "swarmtwin.plan"])
        .arg(plan_file)
        .args(["--address", address, "--stage", stage])
        .status()
        .with_context(|| format!("running {} -m swarmtwin.plan", python.display()))?;
    match status.code() {
        Some(0) => {}
        Some(2) => {
            bail!("the Ray cluster at {address} refused the plan (the message above says why)")
        }
        _ => bail!(
            "some runs of the plan failed on the Ray cluster at {address} (named above); the finished ones are \
             kept, and a rerun flies the rest"
        ),
    }
    let done = std::fs::read_to_string(&results)
        .with_context(|| format!("reading the plan's results {}", results.display()))?;
    let mut seconds: std::collections::HashMap<String, f64> = Default::default();
    for line in done.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("a line of {}", results.display()))?;
        if let (Some(l), Some(s)) = (v["label"].as_str(), v["seconds"].as_f64()) {
            seconds.insert(l.to_string(), s);
        }
    }
    runs.into_iter()
        .map(|(label, a)| {
            let metrics = crate::read_json(&a.output.join("metrics.json"))
                .with_context(|| format!("the {label} run flown on Ray"))?;
            Ok(Flown {
                metrics,
                seconds: seconds.get(&label).copied().unwrap_or(f64::NAN),
            })
        })
        .collect()
}
