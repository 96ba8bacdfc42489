//! The swarm step at scale (`bench sim`).

use anyhow::Result;

use super::args::Args;

pub(super) fn print_sim(a: &Args, b: &swarm::bench::SimBench) -> Result<()> {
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

pub(super) fn bench_sim(a: &Args) -> Result<()> {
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
