//! `swarmtwin train-policy [SCENARIO] -o POLICY_DIR` and `swarmtwin eval-policy POLICY_DIR [SCENARIO] -o EVAL_DIR`:
//! the PPO confrontation policy (§7 of the swarm model) trained and compared with the heuristic.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use policy::ppo::{IterationLog, PpoConfig, Trainer};
use policy::{Confrontation, Env, Pendulum, Policy};

/// Size the global thread pool (from `RAYON_NUM_THREADS` or the cores), then make candle's kernels
/// single-threaded: at the policy's network sizes they are faster on one thread (`policy::ppo::on_net`), and the
/// environments keep the pool. Call first thing in `main`, before any thread exists.
#[allow(unsafe_code)]
pub fn configure_threads() {
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    // Fails only when the pool already exists, which `main` rules out; then it stays as it is.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global();
    // SAFETY: called by `main` before it starts any thread; the pool's threads never read the environment.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
}

#[derive(clap::Args, Clone)]
pub struct TrainArgs {
    /// The environment: a built-in scenario (fission_fusion, sea_reconnaissance), a .toml scenario file, or
    /// `pendulum` (Gymnasium's Pendulum-v1, the check of the PPO implementation).
    #[arg(default_value = "fission_fusion")]
    pub scenario: String,
    /// Policy folder to write (policy.safetensors, policy.json, training.csv, learning_curve.png, report.json).
    #[arg(short, long)]
    pub output: PathBuf,
    /// A PPO config file (TOML, any field of `PpoConfig`); flags given explicitly override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Total environment steps [default: 200000; pendulum 300000].
    #[arg(long)]
    pub steps: Option<u64>,
    /// Parallel environments [default: 16; pendulum 4].
    #[arg(long)]
    pub envs: Option<usize>,
    /// Seed of the weights, the action noise and every episode [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Continue the run in OUTPUT (weights, Adam moments, statistics); --steps raises its total.
    #[arg(long)]
    pub resume: bool,
    /// Write a checkpoint every this many iterations (and at the end).
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: usize,
}

/// `cfg.num_envs` environments; confrontation ones share one pool of episode starts (`cfg.env`).
fn make_envs(scenario: &str, cfg: &PpoConfig) -> Result<Vec<Box<dyn Env>>> {
    let n = cfg.num_envs;
    if scenario == "pendulum" {
        return Ok((0..n)
            .map(|_| Box::new(Pendulum::default()) as Box<dyn Env>)
            .collect());
    }
    let sc = swarm::load(scenario, None)?;
    Confrontation::check(sc.as_ref(), &cfg.env)?;
    let starts = policy::confront::Starts::new();
    let ground: Arc<dyn site::Obstacles> = Arc::new(site::GroundPlane::default());
    (0..n)
        .map(|_| -> Result<Box<dyn Env>> {
            Ok(Box::new(Confrontation::configured(
                swarm::load(scenario, None)?,
                ground.clone(),
                cfg.env.clone(),
                starts.clone(),
            )))
        })
        .collect()
}

/// `over`'s values into `base`, tables key by key (a file's `[env]` with one key keeps the preset's others).
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The resolved PPO config: the environment's preset, then the file, then the flags given.
fn resolve_config(a: &TrainArgs) -> Result<PpoConfig> {
    let mut cfg = if a.scenario == "pendulum" {
        PpoConfig::pendulum()
    } else {
        PpoConfig::confrontation()
    };
    if let Some(path) = &a.config {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading PPO config {}", path.display()))?;
        let over: toml::Table = toml::from_str(&text)
            .with_context(|| format!("{} is not valid TOML", path.display()))?;
        let mut base = toml::Table::try_from(&cfg)?;
        merge_tables(&mut base, over);
        cfg = base.try_into().with_context(|| {
            format!(
                "{}: not a PPO config (fields: total_steps, num_envs, num_steps, learning_rate, ...)",
                path.display()
            )
        })?;
    }
    if let Some(s) = a.steps {
        cfg.total_steps = s;
    }
    if let Some(n) = a.envs {
        cfg.num_envs = n;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    cfg.validate()?;
    Ok(cfg)
}

const CSV_HEADER: &str = "iteration,global_step,sps,episodes,episodic_return,episodic_length,learning_rate,pg_loss,v_loss,entropy,approx_kl,clipfrac,explained_variance,lambda";

fn csv_row(l: &IterationLog) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let mut row = format!(
        "{},{},{:.1},{},{},{},{:.6e},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
        l.iteration,
        l.global_step,
        l.sps,
        l.episodes,
        opt(l.episodic_return),
        opt(l.episodic_length),
        l.learning_rate,
        l.pg_loss,
        l.v_loss,
        l.entropy,
        l.approx_kl,
        l.clipfrac,
        l.explained_variance,
        l.lambda
    );
    for (_, v) in &l.reward_terms {
        row += &format!(",{v:.6}");
    }
    row
}

/// The learning curve's points from `training.csv` (iterations with finished episodes).
fn curve_points(csv: &Path) -> Vec<(f64, f64)> {
    std::fs::read_to_string(csv)
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some((f.get(1)?.parse().ok()?, f.get(4)?.parse().ok()?))
        })
        .collect()
}

pub fn train(a: TrainArgs) -> Result<serde_json::Value> {
    let dir = &a.output;
    let has_policy = dir.join(policy::checkpoint::META).is_file();
    if has_policy && !a.resume {
        bail!(
            "{} already holds a policy; pass --resume to continue it, or choose another folder",
            dir.display()
        );
    }
    if a.resume && !has_policy {
        bail!(
            "--resume: {} holds no policy.json to continue; train without --resume first",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut trainer = if a.resume {
        let meta = policy::checkpoint::load_meta(dir)?;
        let envs = make_envs(&a.scenario, &meta.ppo)?;
        policy::checkpoint::resume(dir, envs, a.steps)?
    } else {
        let cfg = resolve_config(&a)?;
        let envs = make_envs(&a.scenario, &cfg)?;
        Trainer::new(cfg, envs)?
    };
    std::fs::write(dir.join("ppo.toml"), toml::to_string(&trainer.cfg)?)?;
    if a.scenario != "pendulum" {
        let s = swarm::load(&a.scenario, None)?;
        std::fs::write(dir.join("scenario.toml"), toml::to_string(s.config())?)?;
    }
    // training.csv: on --resume its header and the rows up to the checkpoint's iteration are kept.
    let csv_path = dir.join("training.csv");
    let old = if a.resume {
        std::fs::read_to_string(&csv_path).unwrap_or_default()
    } else {
        String::new()
    };
    let mut csv = std::fs::File::create(&csv_path)?;
    let mut header_written = false;
    if let Some(header) = old.lines().next() {
        writeln!(csv, "{header}")?;
        header_written = true;
        for l in old.lines().skip(1).filter(|l| {
            l.split(',')
                .next()
                .and_then(|i| i.parse::<usize>().ok())
                .is_some_and(|i| i <= trainer.iteration)
        }) {
            writeln!(csv, "{l}")?;
        }
    }
    let total = trainer.cfg.iterations() as u64 * trainer.cfg.batch_size() as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "train-policy [{bar:30}] {pos}/{len} steps {elapsed_precise} (eta {eta}) {msg}",
        )
        .expect("valid template"),
    );
    bar.set_position(trainer.global_step);
    let start = Instant::now();
    let step0 = trainer.global_step;
    let mut last_return = None;
    while !trainer.done_training() {
        let log = trainer.iterate()?;
        if !header_written {
            let terms: String = log
                .reward_terms
                .iter()
                .map(|(k, _)| format!(",r_{k}"))
                .collect();
            writeln!(csv, "{CSV_HEADER}{terms}")?;
            header_written = true;
        }
        writeln!(csv, "{}", csv_row(&log))?;
        if let Some(r) = log.episodic_return {
            last_return = Some(r);
        }
        bar.set_position(log.global_step);
        bar.set_message(format!(
            "return {} | {:.0} SPS",
            last_return.map_or("-".into(), |r: f64| format!("{r:.2}")),
            log.sps
        ));
        if trainer.iteration % a.checkpoint_every.max(1) == 0 || trainer.done_training() {
            csv.flush()?;
            policy::checkpoint::save(dir, &trainer)?;
        }
    }
    bar.finish();
    csv.flush()?;
    policy::checkpoint::save(dir, &trainer)?;
    let points = curve_points(&csv_path);
    let curve = dir.join("learning_curve.png");
    policy::plots::learning_curve(&curve, &format!("PPO on {}", a.scenario), &points)?;
    let seconds = start.elapsed().as_secs_f64();
    // The last 10% of the run's iterations with finished episodes (from the CSV, so a resumed run counts whole).
    let returns: Vec<f64> = points.iter().map(|p| p.1).collect();
    let tail = &returns[returns.len() - returns.len().div_ceil(10)..];
    let report = serde_json::json!({
        "env": a.scenario,
        "iterations": trainer.iteration,
        "global_steps": trainer.global_step,
        "seconds": seconds,
        "env_steps_per_second": (trainer.global_step - step0) as f64 / seconds.max(1e-9),
        "final_mean_return": if tail.is_empty() { None } else { Some(tail.iter().sum::<f64>() / tail.len() as f64) },
        "threads": rayon::current_num_threads(),
        "resumed": a.resume,
    });
    std::fs::write(
        dir.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    println!(
        "policy: {} ({} steps, {:.0} steps/s, final mean return {}; training.csv, learning_curve.png)",
        dir.display(),
        trainer.global_step,
        report["env_steps_per_second"].as_f64().unwrap_or(0.0),
        report["final_mean_return"]
    );
    Ok(report)
}

/// Load a policy folder for `scenario` (refusing one trained on another environment).
pub fn load_policy(dir: &Path, scenario: &str) -> Result<Policy> {
    let p = Policy::load(dir)?;
    p.check(dir, scenario, swarm::OBS_DIM, 3)?;
    Ok(p)
}

#[derive(clap::Args, Clone)]
pub struct EvalArgs {
    /// A policy folder from `swarmtwin train-policy`.
    pub policy: PathBuf,
    /// The scenario [default: the one the policy was trained on].
    pub scenario: Option<String>,
    /// Folder to write eval.json, eval_table.txt, eval_runs.csv and eval_boxplots.png into.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Evaluation seeds: 0, 1, ..., N-1 (the same for both policies).
    #[arg(long, default_value_t = 100)]
    pub seeds: u64,
    /// More policy folders (e.g. trained at other risk budgets), evaluated on the same seeds: each gets its row in
    /// eval.json's `others` with its paired comparison against the heuristic, and a point in pareto.png.
    #[arg(long, value_delimiter = ',')]
    pub also: Vec<PathBuf>,
}

/// A policy's label for tables and figures: its folder name, with its risk budget when it was trained under one.
fn policy_label(dir: &Path) -> String {
    let name = dir.file_name().map_or_else(
        || dir.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    match policy::checkpoint::load_meta(dir)
        .ok()
        .and_then(|m| m.ppo.constraint)
    {
        Some(c) => format!("{name} (budget {})", c.budget),
        None => name,
    }
}

pub fn eval(a: EvalArgs) -> Result<serde_json::Value> {
    let meta = policy::checkpoint::load_meta(&a.policy)?;
    let name = a.scenario.clone().unwrap_or(meta.env.clone());
    let scenario = swarm::load(&name, None)?;
    let p = load_policy(&a.policy, scenario.name())?;
    // Every --also folder is read before any run: a bad one fails before the evaluation's work.
    let also = a
        .also
        .iter()
        .map(|dir| load_policy(dir, scenario.name()))
        .collect::<Result<Vec<_>>>()?;
    let seeds: Vec<u64> = (0..a.seeds).collect();
    let ground: Arc<dyn site::Obstacles> = Arc::new(site::GroundPlane::default());
    let bar = ProgressBar::new_spinner();
    bar.set_message(format!(
        "eval-policy: {} seeds x 2 policies on {name}",
        seeds.len()
    ));
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let ppo_runs = policy::eval::run_seeds(scenario.as_ref(), ground.clone(), Some(&p), &seeds);
    let heur_runs = policy::eval::run_seeds(scenario.as_ref(), ground, None, &seeds);
    bar.finish_and_clear();
    let (pf, hf) = (
        policy::eval::PolicyFigures::of(&ppo_runs),
        policy::eval::PolicyFigures::of(&heur_runs),
    );
    let paired = policy::eval::Comparison::of(&ppo_runs, &heur_runs);
    std::fs::create_dir_all(&a.output)?;
    let mut json = policy::eval::eval_json(&pf, &hf, &paired);
    let mut others = Vec::new();
    for (dir, q) in a.also.iter().zip(&also) {
        let runs = policy::eval::run_seeds(
            scenario.as_ref(),
            Arc::new(site::GroundPlane::default()),
            Some(q),
            &seeds,
        );
        others.push((
            policy_label(dir),
            policy::eval::PolicyFigures::of(&runs),
            runs,
        ));
    }
    let mut rows = Vec::new();
    let mut points = vec![
        ("heuristic".to_string(), &hf),
        (policy_label(&a.policy), &pf),
    ];
    for (label, f, runs) in &others {
        let c = policy::eval::Comparison::of(runs, &heur_runs);
        rows.push(serde_json::json!({ "label": label, "figures": f, "paired": c }));
        points.push((label.clone(), f));
    }
    json["others"] = serde_json::Value::Array(rows);
    policy::plots::pareto(&a.output.join("pareto.png"), &points)?;
    std::fs::write(
        a.output.join("eval.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    let table = policy::eval::table(&pf, &hf, &paired);
    std::fs::write(a.output.join("eval_table.txt"), &table)?;
    let mut csv = String::from(
        "policy,seed,counterpoint_accuracy,min_parent_distance_m,mean_parent_sinr,energy,path_length_m,risk,breach,fission_time_s,fusion_time_s\n",
    );
    let mut labelled = vec![
        ("ppo".to_string(), &ppo_runs),
        ("heuristic".to_string(), &heur_runs),
    ];
    labelled.extend(others.iter().map(|(l, _, r)| (l.clone(), r)));
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.1}"));
    for (label, runs) in labelled {
        for r in runs.iter() {
            csv += &format!(
                "{label},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{}\n",
                r.seed,
                r.counterpoint_accuracy,
                r.min_parent_distance_m,
                r.mean_parent_sinr,
                r.energy,
                r.path_length_m,
                r.risk,
                r.breach,
                opt(r.fission_time_s),
                opt(r.fusion_time_s)
            );
        }
    }
    std::fs::write(a.output.join("eval_runs.csv"), csv)?;
    policy::plots::box_plots(&a.output.join("eval_boxplots.png"), &pf, &hf)?;
    print!("{table}");
    for (label, f, _) in &others {
        println!(
            "{label}: risk {:.4} [{:.4}, {:.4}], path {:.1} m, breaches {}, median fusion {:.1} s",
            f.risk.mean,
            f.risk.ci95[0],
            f.risk.ci95[1],
            f.path_length_m.mean,
            f.breaches,
            f.fusion_time_s.median
        );
    }
    println!(
        "eval: {} (eval.json, eval_table.txt, eval_runs.csv, eval_boxplots.png, pareto.png)",
        a.output.display()
    );
    Ok(json)
}
