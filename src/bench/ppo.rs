//! PPO training and the environments' speed (`bench ppo`).

use anyhow::Result;

use super::args::Args;

pub(super) fn bench_ppo(a: &Args) -> Result<()> {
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
pub(super) fn random_actions(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<f32> {
    use rand::Rng;
    (0..n).map(|_| rng.random_range(-1.0f32..=1.0)).collect()
}

/// Steps per second of the library's vector env (`envs` confrontation envs, random actions) and of the swarm's
/// agents (every UAV given a random action), timed for `min_seconds` each after a warm-up.
pub(super) fn rust_env_speeds(scenario: &str, envs: usize, min_seconds: f64) -> Result<(f64, f64)> {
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
