//! `swarmtwin bench <stage> [--json]`: one JSON object per measurement on stdout.

use anyhow::{Context, Result, bail};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Which stage: sim | render | train | mesh | rpc | ppo | perception | python | sweep.
    pub stage: String,
    /// Print one JSON object per measurement (otherwise a table).
    #[arg(long)]
    pub json: bool,
    /// UAV counts to measure (sim).
    #[arg(long, value_delimiter = ',', default_values_t = [20usize, 1_000, 10_000, 100_000])]
    pub sizes: Vec<usize>,
    /// Splat counts to measure (render).
    #[arg(long, value_delimiter = ',', default_values_t = [10_000usize, 100_000, 1_000_000])]
    pub splats: Vec<usize>,
    /// Frame sizes WxH (render); 256x144 renders a batch of --cameras cameras, the others one camera.
    #[arg(long, value_delimiter = ',', default_values_t = ["256x144".to_string(), "640x480".into(), "1920x1080".into()])]
    pub resolutions: Vec<String>,
    /// Cameras per batch at 256x144 (render).
    #[arg(long, default_value_t = 20)]
    pub cameras: usize,
    /// Training steps for the synthetic scene (train).
    #[arg(long, default_value_t = 600)]
    pub synthetic_steps: u32,
    /// Training steps on the banana photos (train; 0 skips it).
    #[arg(long, default_value_t = 1000)]
    pub banana_steps: u32,
    /// Also train the banana photos from our own reconstruction (train).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub banana_ours: bool,
    /// Train the shipped brighton survey at the demo preset (600 steps, 320 px) from our own reconstruction (train).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub brighton: bool,
    /// The site whose collision mesh is measured (mesh) or whose splats the cameras render (perception, and the last
    /// row of render); default: the
    /// demo's site.
    #[arg(long, default_value = "out/demo/site")]
    pub site: std::path::PathBuf,
    /// Random rays to cast (mesh).
    #[arg(long, default_value_t = 1_000_000)]
    pub rays: usize,
    /// Threads for the ray casts (mesh).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Concurrent clients (rpc).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 16, 64])]
    pub clients: Vec<usize>,
    /// Parallel environment counts to time (ppo).
    #[arg(long, value_delimiter = ',', default_values_t = [16usize, 64])]
    pub envs: Vec<usize>,
    /// Scenarios whose confrontation environment is timed (ppo).
    #[arg(long, value_delimiter = ',', default_values_t = ["fission_fusion".to_string()])]
    pub scenarios: Vec<String>,
    /// Timed training iterations per row (ppo), after one warm-up iteration.
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Start pools of the confrontation environment to time (ppo): 0 re-flies every approach; a pool is filled
    /// before the timed iterations (its fill time is reported apart).
    #[arg(long, value_delimiter = ',', default_values_t = [0u64, 1024])]
    pub start_pools: Vec<u64>,
    /// Training autopilot steps (s) to time besides the scenario's own (ppo), e.g. 0.1.
    #[arg(long, value_delimiter = ',')]
    pub train_dt_autopilot: Vec<f64>,
    /// Skip the pendulum check's full 300k-step run (ppo).
    #[arg(long)]
    pub no_pendulum: bool,
    /// Simulated seconds of the 20-UAV fission-fusion run with camera perception at 2 Hz (perception).
    #[arg(long, default_value_t = 10.0)]
    pub perception_seconds: f64,
    /// Runs per measurement (sweep; the issue's figure is 10000).
    #[arg(long, default_value_t = 2000)]
    pub sweep_runs: usize,
    /// Ray worker counts of the local cluster to time (sweep).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
    pub workers: Vec<usize>,
    /// Rasterisers to measure (render, perception): gpu (the wgpu passes on the environment's adapter, lavapipe
    /// here) and cpu (the native renderer); auto measures what `auto` picks.
    #[arg(long, value_delimiter = ',', default_values_t = [splat_render::RendererKind::Gpu, splat_render::RendererKind::Cpu])]
    pub renderers: Vec<splat_render::RendererKind>,
    /// Detectors to measure (perception): change, egomotion, onnx (the built-in colour model at the camera's size,
    /// `perception::detector::onnx_model::colour_model`), or onnx:PATH (your model).
    #[arg(long, value_delimiter = ',', default_value = "change,egomotion,onnx")]
    pub detectors: Vec<String>,
    /// Camera sizes to measure (perception).
    #[arg(long, value_delimiter = ',', default_value = "128x72,256x144")]
    pub camera_sizes: Vec<String>,
    /// Seconds to time each measurement for, at least (render, rpc).
    #[arg(long, default_value_t = 2.0)]
    pub min_seconds: f64,
}

pub fn run(a: Args) -> Result<()> {
    match a.stage.as_str() {
        "sim" => bench_sim(&a),
        "render" => bench_render(&a),
        "train" => bench_train(&a),
        "mesh" => bench_mesh(&a),
        "rpc" => bench_rpc(&a),
        "ppo" => bench_ppo(&a),
        "perception" => bench_perception(&a),
        "python" => bench_python(&a),
        "sweep" => bench_sweep(&a),
        other => {
            bail!(
                "unknown bench stage {other:?}; available: sim, render, train, mesh, rpc, ppo, perception, python, sweep"
            )
        }
    }
}

/// Camera perception in the loop: 20 UAVs, one camera each, a tick every 0.5 s of simulated time (the swarm step
/// set to 0.5 s so that 2 Hz is reached), on the site's trained splats; a row per renderer, camera size and
/// detector.
fn bench_perception(a: &Args) -> Result<()> {
    let models = tempfile::tempdir()?;
    for size in &a.camera_sizes {
        let (w, h) = crate::simulate::parse_camera_size(size)?;
        for d in &a.detectors {
            let detector = if d == "onnx" {
                let stride = [4u32, 2, 1]
                    .into_iter()
                    .find(|s| w.is_multiple_of(*s) && h.is_multiple_of(*s))
                    .unwrap_or(1);
                let p = models.path().join(format!("colour_{w}x{h}.onnx"));
                std::fs::write(
                    &p,
                    perception::detector::onnx_model::colour_model(
                        w,
                        h,
                        stride,
                        swarm::perception::Bodies::default().colour,
                        0.1,
                        8.0,
                    ),
                )?;
                format!("onnx:{}", p.display())
            } else {
                d.clone()
            };
            for &renderer in &a.renderers {
                bench_perception_on(a, renderer, (w, h), &detector, d)?;
            }
        }
    }
    Ok(())
}

fn bench_perception_on(
    a: &Args,
    renderer: splat_render::RendererKind,
    (w, h): (u32, u32),
    detector: &str,
    detector_label: &str,
) -> Result<()> {
    let site = a.site.clone();
    let mut scenario = swarm::load("fission_fusion", Some(0))?;
    let mut cfg = scenario.config().clone();
    cfg.perception.mode = swarm::threats::ThreatSource::Camera;
    cfg.perception.rate_hz = 2.0;
    cfg.time.dt_swarm = 0.5;
    cfg.time.duration = a.perception_seconds;
    cfg.perception.camera.width = w;
    cfg.perception.camera.height = h;
    cfg.perception.detection.detector = detector.to_string();
    cfg.validate()?;
    scenario = scenario.with_config(cfg.clone());
    let obstacles = crate::simulate::site_for_sim(Some(&site))?.obstacles;
    let sensor =
        crate::simulate::camera_sensor(&cfg, Some(&site), obstacles.clone(), None, renderer, None)
            .with_context(|| format!("bench perception renders the site {}", site.display()))?;
    let adapter = sensor.renderer_description().to_string();
    let t = std::time::Instant::now();
    let mut r = swarm::run_scenario_with_sensor(
        scenario.as_ref(),
        obstacles,
        None,
        Some(Box::new(sensor)),
        |_, _, _| {},
    );
    let wall = t.elapsed().as_secs_f64();
    let tmp = tempfile::tempdir()?;
    let cam = r.world.camera.as_mut().context("camera perception")?;
    if let Some(e) = &cam.error {
        bail!("camera perception failed {e}");
    }
    let stats = cam
        .sensor
        .finish(tmp.path())
        .map_err(|e| anyhow::anyhow!(e))?;
    let ticks = stats["ticks"].as_f64().unwrap_or(0.0);
    let sensor_seconds = stats["seconds"].as_f64().unwrap_or(wall);
    let row = serde_json::json!({
        "uavs": cfg.world.n_uavs,
        "width": cfg.perception.camera.width,
        "height": cfg.perception.camera.height,
        "rate_hz": cfg.perception.rate_hz,
        "splats": stats["splats"],
        // Camera frames (each rendered with its prior map) turned into detections per wall second of the sensor.
        "frames_per_second": ticks * cfg.world.n_uavs as f64 / sensor_seconds.max(1e-9),
        "sim_seconds_per_wall_second": cfg.time.duration / wall,
        "sensor_share": sensor_seconds / wall,
        "renderer": stats["renderer"],
        "adapter": adapter,
        "detector": detector_label,
    });
    if a.json {
        println!("{row}");
    } else {
        println!(
            "perception: {} UAVs x {}x{} at {} Hz, {}: {:.1} camera frames/s, {:.3} simulated s per wall s ({}: {})",
            row["uavs"],
            row["width"],
            row["height"],
            row["rate_hz"],
            detector_label,
            row["frames_per_second"].as_f64().unwrap_or(0.0),
            row["sim_seconds_per_wall_second"].as_f64().unwrap_or(0.0),
            row["renderer"],
            row["adapter"]
        );
    }
    Ok(())
}

fn bench_ppo(a: &Args) -> Result<()> {
    let print = |b: &policy::bench::PpoBench| -> Result<()> {
        if a.json {
            println!("{}", serde_json::to_string(b)?);
        } else {
            println!(
                "{:<32} {:>3} envs  {:>9.0} env-steps/s  (collect {:>4.0}%, {} threads){}",
                b.env,
                b.envs,
                b.env_steps_per_second,
                b.collect_share * 100.0,
                b.threads,
                b.pendulum_mean_return
                    .map_or(String::new(), |r| format!("  mean return {r:.1}")),
            );
            if let Some(pool) = b.start_pool {
                println!(
                    "{:<32}      start pool {pool} (filled in {:.1} s), autopilot step {}",
                    "",
                    b.pool_fill_seconds.unwrap_or(0.0),
                    b.dt_autopilot
                        .map_or("the scenario's".into(), |d| format!("{d} s"))
                );
            }
        }
        Ok(())
    };
    let dts: Vec<Option<f64>> = std::iter::once(None)
        .chain(a.train_dt_autopilot.iter().map(|&d| Some(d)))
        .collect();
    for s in &a.scenarios {
        for &n in &a.envs {
            for &pool in &a.start_pools {
                for &dt in &dts {
                    let env = policy::env::EnvConfig {
                        start_pool: pool,
                        dt_autopilot: dt,
                        ..policy::PpoConfig::confrontation().env
                    };
                    print(&policy::bench::confrontation(s, n, a.iterations, env)?)?;
                }
            }
        }
    }
    if !a.no_pendulum {
        print(&policy::bench::pendulum())?;
    }
    Ok(())
}

/// Random actions in [-1, 1], the same stream for the Rust and the Python rows.
fn random_actions(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<f32> {
    use rand::Rng;
    (0..n).map(|_| rng.random_range(-1.0f32..=1.0)).collect()
}

/// Steps per second of the library's vector env (`envs` confrontation envs, random actions) and of the swarm's
/// agents (every UAV given a random action), timed for `min_seconds` each after a warm-up.
fn rust_env_speeds(scenario: &str, envs: usize, min_seconds: f64) -> Result<(f64, f64)> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut v = policy::VecConfrontation::new(
        (0..envs)
            .map(|_| -> Result<_> { Ok(policy::Confrontation::new(swarm::load(scenario, None)?)) })
            .collect::<Result<Vec<_>>>()?,
    );
    let od = swarm::OBS_DIM;
    let mut obs = vec![0.0; envs * od];
    v.reset(0, &mut obs);
    let (mut r, mut te, mut tr, mut terms) = (
        vec![0.0; envs],
        vec![false; envs],
        vec![false; envs],
        vec![0.0; envs * policy::vec_env::TERMS],
    );
    let mut step = |v: &mut policy::VecConfrontation, a: &[f32]| {
        v.step(
            a,
            policy::vec_env::Batch {
                obs: &mut obs,
                reward: &mut r,
                terminated: &mut te,
                truncated: &mut tr,
                terms: &mut terms,
            },
        )
    };
    for _ in 0..20 {
        step(&mut v, &random_actions(&mut rng, envs * 3));
    }
    let t = std::time::Instant::now();
    let mut k = 0usize;
    while t.elapsed().as_secs_f64() < min_seconds {
        step(&mut v, &random_actions(&mut rng, envs * 3));
        k += 1;
    }
    let vec_sps = (k * envs) as f64 / t.elapsed().as_secs_f64();
    let mut agents = swarm::agents::SwarmAgents::new(
        swarm::load(scenario, None)?,
        std::sync::Arc::new(site::GroundPlane::default()),
    );
    let n = agents.n_agents();
    let mut o = vec![0.0; n * swarm::agents::UAV_OBS_DIM];
    agents.reset(0);
    let t = std::time::Instant::now();
    let mut k = 0usize;
    while t.elapsed().as_secs_f64() < min_seconds {
        let a = random_actions(&mut rng, n * 3);
        let acts: Vec<(usize, [f64; 3])> = a
            .chunks_exact(3)
            .enumerate()
            .map(|(i, c)| (i, [c[0] as f64, c[1] as f64, c[2] as f64]))
            .collect();
        if agents.step(&acts) {
            agents.reset(k as u64);
        }
        agents.observe_into(&mut o);
        let _ = agents.rewards();
        k += 1;
    }
    Ok((vec_sps, k as f64 / t.elapsed().as_secs_f64()))
}

/// The Python package against the library it wraps: the vector env (`--envs`, random actions) and the PettingZoo
/// swarm env (20 agents, random actions) stepped from Python vs the same Rust calls alone, `--min-seconds` each,
/// in 3 interleaved rounds (medians).
/// Sweeps on Ray (`swarmtwin.sweep.bench`): `--sweep-runs` fission_fusion runs in a loop of library calls, then on
/// Ray's local cluster with each of `--workers`; one JSON line each (runs/s, overhead per run against the loop).
fn bench_sweep(a: &Args) -> Result<()> {
    if a.sweep_runs == 0 || a.workers.contains(&0) {
        bail!("bench sweep: --sweep-runs and every --workers value must be >= 1");
    }
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "swarmtwin, ray, pyarrow")?;
    let workers: Vec<String> = a.workers.iter().map(|w| w.to_string()).collect();
    let code = format!(
        "import json, swarmtwin.sweep as s\nfor r in s.bench({}, [{}]): print(json.dumps(r), flush=True)",
        a.sweep_runs,
        workers.join(", ")
    );
    let out = std::process::Command::new(&python)
        .args(["-c", &code])
        // The loop on one core, as each Ray worker runs.
        .env("RAYON_NUM_THREADS", "1")
        .stderr(std::process::Stdio::inherit())
        .output()
        .with_context(|| format!("running {}", python.display()))?;
    if !out.status.success() {
        bail!("the sweep benchmark failed (its error is above)");
    }
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        if a.json {
            println!("{v}");
        } else {
            println!("{v:#}");
        }
    }
    Ok(())
}

fn bench_python(a: &Args) -> Result<()> {
    let python = crate::python::interpreter()?;
    crate::python::check(&python, "swarmtwin, gymnasium, pettingzoo")?;
    let scenario = a.scenarios.first().map_or("fission_fusion", |s| s.as_str());
    for &envs in &a.envs {
        let code = format!(
            r#"
import json, time, numpy as np, gymnasium, swarmtwin
from swarmtwin import swarm_v0
v = gymnasium.make_vec("swarmtwin/Confrontation-v0", num_envs={envs}, scenario="{scenario}")
v.reset(seed=0); rng = np.random.default_rng(0)
for _ in range(20): v.step(rng.uniform(-1, 1, ({envs}, 3)).astype(np.float32))
t = time.perf_counter(); k = 0
while time.perf_counter() - t < {secs}:
    v.step(rng.uniform(-1, 1, ({envs}, 3)).astype(np.float32)); k += 1
vec = k * {envs} / (time.perf_counter() - t)
p = swarm_v0.parallel_env(scenario="{scenario}"); p.reset(seed=0)
t = time.perf_counter(); k = 0
while time.perf_counter() - t < {secs}:
    if not p.agents: p.reset(seed=k)
    a = rng.uniform(-1, 1, (len(p.agents), 3)).astype(np.float32)
    p.step(dict(zip(p.agents, a))); k += 1
print(json.dumps(dict(vec=vec, swarm=k / (time.perf_counter() - t), agents=len(p.possible_agents))))
"#,
            secs = a.min_seconds,
        );
        let run_python = || -> Result<serde_json::Value> {
            let out = std::process::Command::new(&python)
                .args(["-c", &code])
                .output()
                .with_context(|| format!("running {}", python.display()))?;
            if !out.status.success() {
                bail!(
                    "the Python benchmark failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            Ok(serde_json::from_slice(&out.stdout)?)
        };
        // Rounds of Rust then Python, interleaved (this machine's speed drifts over minutes): medians of 3.
        let (mut rv, mut rs, mut pv, mut ps) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut agents = serde_json::Value::Null;
        for _ in 0..3 {
            let (v, s) = rust_env_speeds(scenario, envs, a.min_seconds)?;
            rv.push(v);
            rs.push(s);
            let py = run_python()?;
            pv.push(py["vec"].as_f64().unwrap_or(f64::NAN));
            ps.push(py["swarm"].as_f64().unwrap_or(f64::NAN));
            agents = py["agents"].clone();
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (rust_vec, rust_swarm, py_vec, py_swarm) = (
            median(&mut rv),
            median(&mut rs),
            median(&mut pv),
            median(&mut ps),
        );
        let rows = [
            serde_json::json!({
                "env": "swarmtwin/Confrontation-v0 (make_vec)",
                "envs": envs,
                "python_env_steps_per_second": py_vec,
                "rust_env_steps_per_second": rust_vec,
                "python_overhead": rust_vec / py_vec - 1.0,
                "runs": 3,
            }),
            serde_json::json!({
                "env": "swarm_v0.parallel_env",
                "agents": agents,
                "python_steps_per_second": py_swarm,
                "rust_steps_per_second": rust_swarm,
                "python_overhead": rust_swarm / py_swarm - 1.0,
                "runs": 3,
            }),
        ];
        for r in rows {
            if a.json {
                println!("{r}");
            } else {
                println!("{r:#}");
            }
        }
    }
    Ok(())
}

fn print_sim(a: &Args, b: &swarm::bench::SimBench) -> Result<()> {
    if a.json {
        println!("{}", serde_json::to_string(b)?);
    } else {
        println!(
            "{:>9} {:>8} UAVs  {:>12.0} UAV-steps/s of {} ms  ({:>10.0} control steps/s, {} threads)",
            b.vehicle,
            b.uavs,
            b.uav_steps_per_second,
            b.dt_physics * 1e3,
            b.uav_control_steps_per_second,
            b.threads
        );
    }
    Ok(())
}

fn bench_sim(a: &Args) -> Result<()> {
    let mut points = Vec::new();
    for &n in &a.sizes {
        // Enough swarm steps for a stable figure, bounded in time.
        let steps = (2_000_000 / n.max(1)).clamp(3, 500);
        let b = swarm::bench::bench_world(n, steps, swarm::vehicle::VehicleModel::Autopilot);
        print_sim(a, &b)?;
        points.push((n as f64, b.seconds / (b.swarm_steps as f64)));
    }
    // The rigid-body quadrotor: 1 ms physics steps with the cascaded controller, 1,000 per swarm step.
    for &n in &a.sizes {
        let steps = (5_000 / n.max(1)).clamp(2, 50);
        let b = swarm::bench::bench_world(n, steps, swarm::vehicle::VehicleModel::Quadrotor);
        print_sim(a, &b)?;
    }
    // Scaling exponent: least-squares slope of log(time per step) on log(N) over N >= 1000.
    let big: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.0 >= 1000.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    if big.len() >= 2 {
        let n = big.len() as f64;
        let mx = big.iter().map(|p| p.0).sum::<f64>() / n;
        let my = big.iter().map(|p| p.1).sum::<f64>() / n;
        let slope = big.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / big.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        if a.json {
            println!(
                "{}",
                serde_json::json!({"measurement": "scaling_exponent", "exponent": slope, "sizes": big.len()})
            );
        } else {
            println!("cost grows as N^{slope:.3}");
        }
    }
    Ok(())
}

fn bench_render(a: &Args) -> Result<()> {
    let site_splats = a.site.join("splats.ply");
    let site = if site_splats.is_file() {
        Some(gaussians::read_ply(&site_splats)?)
    } else {
        eprintln!(
            "bench render: no {} (run `make demo` or pass --site) - the site rows are skipped",
            site_splats.display()
        );
        None
    };
    for &renderer in &a.renderers {
        for &n in &a.splats {
            for res in &a.resolutions {
                let Some((w, h)) = res
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                else {
                    bail!("--resolutions takes WxH values such as 640x480, not {res:?}");
                };
                let cameras = if (w, h) == (256, 144) {
                    a.cameras.max(1)
                } else {
                    1
                };
                let b =
                    splat_render::bench::bench_render(renderer, n, w, h, cameras, a.min_seconds)?;
                print_render_row(&b, a.json)?;
            }
        }
        // The demo site's trained splats seen by a 20-UAV swarm's cameras (what camera perception renders each
        // tick).
        if let Some(g) = &site {
            let cams = splat_render::bench::site_cameras(g, a.cameras.max(1), 256, 144);
            let label = site_splats.display().to_string();
            let b = splat_render::bench::bench_scene(renderer, &label, g, &cams, a.min_seconds)?;
            print_render_row(&b, a.json)?;
        }
    }
    Ok(())
}

fn print_render_row(b: &splat_render::bench::RenderBench, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(b)?);
    } else {
        let work = b.work.map_or(String::new(), |w| {
            let frames = b.cameras.max(1) as f64;
            format!(
                "  [{:.2} M blends/frame, {:.2} M lane-rows/frame]",
                w.blends as f64 / frames / 1e6,
                w.rows as f64 * 16.0 / frames / 1e6
            )
        });
        println!(
            "{:>9} splats  {:>4}x{:<4} x{:<3} {:>8.2} frames/s  {} {}  ({}){work}",
            b.splats,
            b.width,
            b.height,
            b.cameras,
            b.frames_per_second,
            b.renderer,
            b.scene,
            b.adapter
        );
    }
    Ok(())
}

/// A site folder for the banana photos with the COLMAP model Brush trained from (`shared/datasets/banana_brush`).
/// A folder of `../shared/datasets` (beside the repository), or an error saying where it was looked for.
fn shared_dataset(rel: &str) -> Result<std::path::PathBuf> {
    let p = crate::repo_root().join("../shared/datasets").join(rel);
    if !p.is_dir() {
        bail!(
            "{} is missing (the shared datasets are expected beside the repository)",
            p.display()
        );
    }
    Ok(p)
}

fn banana_site(dir: &std::path::Path) -> Result<std::path::PathBuf> {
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

fn bench_train(a: &Args) -> Result<()> {
    for &renderer in &a.renderers {
        let (ctx, why) = splat_render::select::resolve(renderer)?;
        eprintln!("bench train: {why}");
        bench_train_on(a, splat_train::Device::of(ctx.as_ref()))?;
    }
    Ok(())
}

fn bench_train_on(a: &Args, device: splat_train::Device<'_>) -> Result<()> {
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
fn train_row(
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

/// Ray casts against a site's collision mesh: `rays` random rays (origins uniform in the mesh's bounds grown by
/// 10 %, directions uniform on the sphere, seed 0) on `threads` threads, after building the BVH.
fn bench_mesh(a: &Args) -> Result<()> {
    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;

    let path = ["collision.ply", "collision.obj"]
        .iter()
        .map(|n| a.site.join(n))
        .find(|p| p.is_file())
        .with_context(|| {
            format!(
                "{} has no collision mesh: run `make demo` (or `swarmtwin mesh SITE`), or pass --site",
                a.site.display()
            )
        })?;
    let (vertices, triangles) = site::SiteMesh::load(&path)?.triangles();
    let t = std::time::Instant::now();
    let mesh = site::SiteMesh::from_triangles(vertices, triangles, "collision")?;
    let build_seconds = t.elapsed().as_secs_f64();
    let (lo, hi) = mesh.bounds();
    let (lo, hi) = (lo - (hi - lo) * 0.05, hi + (hi - lo) * 0.05);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let rays: Vec<(glam::Vec3, glam::Vec3)> = (0..a.rays)
        .map(|_| {
            let o = glam::Vec3::new(
                rng.random_range(lo.x..=hi.x),
                rng.random_range(lo.y..=hi.y),
                rng.random_range(lo.z..=hi.z),
            );
            let z: f32 = rng.random_range(-1.0..=1.0);
            let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
            let r = (1.0 - z * z).max(0.0).sqrt();
            (o, glam::Vec3::new(r * phi.cos(), r * phi.sin(), z))
        })
        .collect();
    let max_dist = (hi - lo).length();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.max(1))
        .build()?;
    // Median of 3 runs each: distances only (range sensors), and with the surface normal.
    let time = |f: &dyn Fn() -> usize| {
        let mut runs: Vec<(f64, usize)> = (0..3)
            .map(|_| {
                let t = std::time::Instant::now();
                let hits = f();
                (t.elapsed().as_secs_f64(), hits)
            })
            .collect();
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        runs[1]
    };
    let (best, hits) = time(&|| {
        pool.install(|| mesh.hit_distances(&rays, max_dist))
            .par_iter()
            .filter(|h| h.is_some())
            .count()
    });
    let (with_normals, _) = time(&|| {
        pool.install(|| mesh.first_hits(&rays, max_dist))
            .par_iter()
            .filter(|h| h.is_some())
            .count()
    });
    let report: serde_json::Value = std::fs::read_to_string(a.site.join("mesh.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let row = serde_json::json!({
        "bench": "mesh",
        "mesh": path.display().to_string(),
        "triangles": mesh.num_triangles(),
        "rays": a.rays,
        "threads": a.threads,
        "hit_share": hits as f64 / a.rays.max(1) as f64,
        "rays_per_second": a.rays as f64 / best,
        "rays_per_second_with_normals": a.rays as f64 / with_normals,
        "build_seconds": build_seconds,
        "mesh_stage_seconds": report.get("seconds"),
    });
    if a.json {
        println!("{row}");
    } else {
        println!(
            "{} triangles: {:.2} M rays/s on {} threads ({:.0} % hit), BVH built in {:.3} s",
            mesh.num_triangles(),
            a.rays as f64 / best / 1e6,
            a.threads,
            100.0 * hits as f64 / a.rays.max(1) as f64,
            build_seconds
        );
    }
    Ok(())
}

/// The AirSim server under load from in-process Rust clients over loopback TCP: each client calls, waits for the
/// answer, calls again; requests/s over all clients and the latency percentiles of single calls.
fn bench_rpc(a: &Args) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        let settings = airsim::Settings::parse(
            r#"{"SettingsVersion": 1.2, "Vehicles": {"Drone1": {"VehicleType": "SimpleFlight"}}}"#,
            "bench",
        )?;
        let shared = airsim::Shared::open_world(&settings);
        let server = airsim::Server::bind("127.0.0.1:0".parse()?, shared).await?;
        let addr = server.local_addr()?;
        tokio::spawn(server.serve());
        for (method, params) in [
            ("ping", vec![]),
            ("getMultirotorState", vec![rmpv::Value::from("Drone1")]),
        ] {
            for &clients in &a.clients {
                let secs = a.min_seconds;
                let tasks: Vec<_> = (0..clients)
                    .map(|_| {
                        let params = params.clone();
                        tokio::spawn(async move {
                            let mut c = airsim::client::Client::connect(addr).await?;
                            let mut lat = Vec::new();
                            let t0 = std::time::Instant::now();
                            while t0.elapsed().as_secs_f64() < secs {
                                let t = std::time::Instant::now();
                                if !c.call_unparsed(method, params.clone()).await? {
                                    return Err(std::io::Error::other(format!("{method}: an error response")));
                                }
                                lat.push(t.elapsed().as_secs_f64());
                            }
                            Ok::<_, std::io::Error>(lat)
                        })
                    })
                    .collect();
                let t0 = std::time::Instant::now();
                let mut all = Vec::new();
                for t in tasks {
                    all.extend(t.await??);
                }
                let wall = t0.elapsed().as_secs_f64();
                all.sort_by(f64::total_cmp);
                let pct = |q: f64| all[((all.len() - 1) as f64 * q) as usize] * 1e3;
                let row = serde_json::json!({
                    "bench": "rpc", "method": method, "clients": clients, "requests": all.len(),
                    "requests_per_second": all.len() as f64 / wall, "p50_ms": pct(0.5), "p99_ms": pct(0.99),
                });
                if a.json {
                    println!("{row}");
                } else {
                    println!(
                        "{method:>20} {clients:>4} clients: {:>9.0} requests/s, p50 {:.3} ms, p99 {:.3} ms",
                        all.len() as f64 / wall,
                        pct(0.5),
                        pct(0.99)
                    );
                }
            }
        }
        Ok(())
    })
}
