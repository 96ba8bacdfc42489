//! `swarmtwin bench ppo`: training speed (collection + update) on the confrontation environment with 16 and 64
//! parallel environments, and the pendulum check's return.

use std::time::Instant;

use serde::Serialize;

use std::sync::Arc;

use crate::confront::{Confrontation, Starts};
use crate::env::{Env, EnvConfig};
use crate::pendulum::Pendulum;
use crate::ppo::{PpoConfig, Trainer};

#[derive(Debug, Clone, Serialize)]
pub struct PpoBench {
    pub env: String,
    pub envs: usize,
    pub threads: usize,
    pub iterations: usize,
    pub env_steps: u64,
    /// Environment steps per second over whole iterations (rollout + update), the first iteration excluded.
    pub env_steps_per_second: f64,
    /// Share of the time spent collecting (the rest is the update).
    pub collect_share: f64,
    /// The pendulum check only: mean episodic return over the last 10% of the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pendulum_mean_return: Option<f64>,
    pub seconds: f64,
    /// Confrontation rows: the environment's start pool (0: every reset re-flies its approach) and training
    /// autopilot step (none: the scenario's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_pool: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_autopilot: Option<f64>,
    /// Seconds spent flying the pool's starts before the timed iterations (each start is flown once per run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pool_fill_seconds: Option<f64>,
}

/// Train on `envs` for `iterations` (+ one warm-up iteration not counted).
pub fn time_training(
    name: &str,
    cfg: PpoConfig,
    envs: Vec<Box<dyn Env>>,
    iterations: usize,
) -> PpoBench {
    let n = envs.len();
    let mut cfg = cfg;
    cfg.total_steps = (cfg.batch_size() * (iterations + 1)) as u64;
    let mut t = Trainer::new(cfg, envs).expect("valid bench config");
    t.iterate().expect("warm-up iteration");
    let (mut collect, mut total) = (0.0, 0.0);
    let start = Instant::now();
    let step0 = t.global_step;
    for _ in 0..iterations {
        let l = t.iterate().expect("training iteration");
        collect += l.collect_seconds;
        total += l.collect_seconds + l.update_seconds;
    }
    let seconds = start.elapsed().as_secs_f64();
    PpoBench {
        env: name.to_string(),
        envs: n,
        threads: rayon::current_num_threads(),
        iterations,
        env_steps: t.global_step - step0,
        env_steps_per_second: (t.global_step - step0) as f64 / seconds,
        collect_share: collect / total.max(1e-12),
        pendulum_mean_return: None,
        seconds,
        start_pool: None,
        dt_autopilot: None,
        pool_fill_seconds: None,
    }
}

/// The confrontation environment of `scenario` with `envs` parallel copies sharing one start pool, with the
/// environment settings `env` (CleanRL settings otherwise).
pub fn confrontation(
    scenario: &str,
    envs: usize,
    iterations: usize,
    env: EnvConfig,
) -> Result<PpoBench, crate::PolicyError> {
    Confrontation::check(swarm::builtin(scenario, None)?.as_ref(), &env)?;
    let cfg = PpoConfig {
        num_envs: envs,
        env: env.clone(),
        ..PpoConfig::confrontation()
    };
    let starts = Starts::new();
    let ground: Arc<dyn site::Obstacles> = Arc::new(site::GroundPlane::default());
    let list = (0..envs)
        .map(|_| -> Result<Box<dyn Env>, crate::PolicyError> {
            Ok(Box::new(Confrontation::configured(
                swarm::builtin(scenario, None)?,
                ground.clone(),
                env.clone(),
                starts.clone(),
            )))
        })
        .collect::<Result<Vec<_>, _>>()?;
    // Fill the pool first (in parallel), so the timed iterations see the steady state of a long run.
    let fill = Instant::now();
    if env.start_pool > 0 {
        use rayon::prelude::*;
        (0..env.start_pool).into_par_iter().try_for_each(
            |k| -> Result<(), crate::PolicyError> {
                let mut c = Confrontation::configured(
                    swarm::builtin(scenario, None)?,
                    ground.clone(),
                    env.clone(),
                    starts.clone(),
                );
                c.reset(k);
                Ok(())
            },
        )?;
    }
    let pool_fill_seconds = (env.start_pool > 0).then(|| fill.elapsed().as_secs_f64());
    let mut b = time_training(&format!("confrontation/{scenario}"), cfg, list, iterations);
    b.start_pool = Some(env.start_pool);
    b.dt_autopilot = env.dt_autopilot;
    b.pool_fill_seconds = pool_fill_seconds;
    Ok(b)
}

/// The pendulum check, whole: 300k steps with [`PpoConfig::pendulum`].
pub fn pendulum() -> PpoBench {
    let cfg = PpoConfig::pendulum();
    let (ret, t, seconds) = pendulum_run(cfg.clone());
    PpoBench {
        env: "pendulum".into(),
        envs: cfg.num_envs,
        threads: rayon::current_num_threads(),
        iterations: t.iteration,
        env_steps: t.global_step,
        env_steps_per_second: t.global_step as f64 / seconds,
        collect_share: f64::NAN,
        pendulum_mean_return: Some(ret),
        seconds,
        start_pool: None,
        dt_autopilot: None,
        pool_fill_seconds: None,
    }
}

/// Train on the pendulum with `cfg`: the mean episodic return of the episodes that ended in the last 10% of the
/// iterations, the trainer, and the seconds it took.
pub fn pendulum_run(cfg: PpoConfig) -> (f64, Trainer, f64) {
    let envs: Vec<Box<dyn Env>> = (0..cfg.num_envs)
        .map(|_| Box::new(Pendulum::default()) as Box<dyn Env>)
        .collect();
    let start = Instant::now();
    let mut t = Trainer::new(cfg, envs).expect("valid pendulum config");
    let n = t.cfg.iterations();
    let mut tail = Vec::new();
    while !t.done_training() {
        let log = t.iterate().expect("training iteration");
        if log.iteration * 10 > n * 9 {
            tail.extend(log.episodic_return);
        }
    }
    let ret = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    (ret, t, start.elapsed().as_secs_f64())
}
