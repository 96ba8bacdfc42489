//! `swarmtwin bench <stage> [--json]`: one JSON object per measurement on stdout. One file per stage; the flags
//! in `args.rs`.

use anyhow::{Result, bail};

mod args;
mod mesh;
mod perception;
mod ppo;
mod python;
mod render;
mod rpc;
mod sim;
mod sweep;
mod train;

pub use args::Args;

pub fn run(a: Args) -> Result<()> {
    match a.stage.as_str() {
        "sim" => sim::bench_sim(&a),
        "render" => render::bench_render(&a),
        "train" => train::bench_train(&a),
        "mesh" => mesh::bench_mesh(&a),
        "rpc" => rpc::bench_rpc(&a),
        "ppo" => ppo::bench_ppo(&a),
        "perception" => perception::bench_perception(&a),
        "python" => python::bench_python(&a),
        "sweep" => sweep::bench_sweep(&a),
        other => {
            bail!(
                "unknown bench stage {other:?}; available: sim, render, train, mesh, rpc, ppo, perception, python, sweep"
            )
        }
    }
}
