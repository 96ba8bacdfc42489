//! The Python package's environments against the Rust ones (`bench python`).

use anyhow::{Context, Result, bail};

use super::args::Args;
use super::ppo::rust_env_speeds;

pub(super) fn bench_python(a: &Args) -> Result<()> {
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
