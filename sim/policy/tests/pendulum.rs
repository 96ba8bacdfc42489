//! The check of the PPO implementation itself: Gymnasium's Pendulum-v1 swung up within 300k steps
//! (published PPO baselines reach about -200; the bar is -300). The full run is also `swarmtwin bench ppo`.

#![allow(unsafe_code)]

use policy::bench::pendulum_run;
use policy::ppo::PpoConfig;

#[test]
fn pendulum_swings_up_within_300k_steps() {
    // candle's kernels single-threaded (see `ppo::on_net`): the only test of this binary sets it before any
    // thread of the process reads the environment.
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    let (ret, t, seconds) = pendulum_run(PpoConfig::pendulum());
    eprintln!(
        "pendulum: mean episodic return {ret:.1} over the last 10% of {} steps, {seconds:.1} s",
        t.global_step
    );
    assert!(t.global_step <= 300_000);
    assert!(ret > -300.0, "mean episodic return {ret:.1}");
}
