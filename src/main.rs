//! `swarmtwin`: drone photos -> reconstructed site -> UAV swarm validation. One subcommand per stage, plus `run`
//! for the whole job. Thin: parse the flags and call the `swarmtwin` library (`src/lib.rs`), which the Python
//! package calls too.

use swarmtwin::cli::{Cli, Command};
use swarmtwin::{
    bench, dataset, detector, eval_tracks, fit_channel, import_site, mesh, ppo, reconstruct,
    render, run, serve, simulate, sweep, train, validate,
};

use anyhow::Result;
use clap::Parser;

fn main() {
    // Before any thread exists: Mesa's drivers complain without a runtime folder.
    swarmtwin::ensure_runtime_dir();
    let cli = Cli::parse();
    // The commands that run the policy network size the thread pool first (before any thread exists).
    let uses_policy = match &cli.command {
        Command::TrainPolicy(_) | Command::EvalPolicy(_) => true,
        Command::Simulate(a) => a.policy.is_some(),
        Command::Bench(a) => a.stage == "ppo",
        _ => false,
    };
    if uses_policy {
        ppo::configure_threads();
    }
    init_logging(cli.verbose);
    let result: Result<()> = match cli.command {
        Command::Reconstruct(a) => reconstruct::run(a, cli.verbose).map(|_| ()),
        Command::Train(a) => train::run(a).map(|_| ()),
        Command::Render(a) => render::run(a).map(|_| ()),
        Command::Mesh(a) => mesh::run(a, cli.verbose).map(|_| ()),
        Command::ImportSite(a) => import_site::run(a, cli.verbose).map(|_| ()),
        Command::Simulate(a) => simulate::run(a).map(|_| ()),
        Command::Run(a) => run::run(a, cli.verbose),
        Command::Validate(a) => match validate::run(a, cli.verbose) {
            // A failed acceptance check: exit status 1 (bad input stays 2).
            Ok(v) if !v.passed => std::process::exit(1),
            r => r.map(|_| ()),
        },
        Command::Dataset(a) => dataset::run(a).map(|_| ()),
        Command::TrainDetector(a) => detector::train(a).map(|_| ()),
        Command::EvalDetector(a) => detector::eval(a).map(|_| ()),
        Command::Sweep(a) => match sweep::run(a) {
            Ok(0) => Ok(()),
            Ok(code) => std::process::exit(code),
            Err(e) => Err(e),
        },
        Command::Serve(a) => serve::run(a),
        Command::TrainPolicy(a) => ppo::train(a).map(|_| ()),
        Command::EvalPolicy(a) => ppo::eval(a).map(|_| ()),
        Command::EvalTracks(a) => eval_tracks::run(a),
        Command::FitChannel(a) => fit_channel::run(a),
        Command::Bench(a) => bench::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(2);
    }
}

fn init_logging(verbose: u8) {
    // lampshade logs its (expected) choice of a slower scan path on CPU adapters as a warning.
    let default = match verbose {
        0 => "warn,lampshade=error",
        1 => "info,lampshade=error",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("SWARMTWIN_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        // Colour only for a terminal: logs piped to a file or CI carry no escape codes.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}
