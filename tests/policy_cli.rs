//! `swarmtwin train-policy`, `--resume`, `eval-policy` and `simulate --policy` end to end, on budgets small
//! enough for CI (the policies they make are not trained: the pendulum test and `bench ppo` check learning).

mod common;

use std::path::Path;

use common::{run_err, run_ok, swarmtwin};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn train_resume_eval_and_simulate_with_a_policy() {
    let d = tempfile::tempdir().unwrap();
    let pol = d.path().join("policy");
    // 2 iterations of 4 envs x 32 steps on the confrontation.
    let train = |extra: &[&str]| {
        let mut c = swarmtwin();
        c.args([
            "train-policy",
            "fission_fusion",
            "--envs",
            "4",
            "--seed",
            "3",
            "-o",
        ])
        .arg(&pol)
        .args(extra);
        c
    };
    let cfg = d.path().join("ppo.toml");
    std::fs::write(
        &cfg,
        "num_steps = 32\nnum_minibatches = 4\nupdate_epochs = 2\n",
    )
    .unwrap();
    // A training autopilot step that does not divide the swarm step is refused, naming the field.
    let bad = d.path().join("bad_dt.toml");
    std::fs::write(&bad, "[env]\ndt_autopilot = 0.3\n").unwrap();
    let err = run_err(&mut train(&[
        "--steps",
        "256",
        "--config",
        bad.to_str().unwrap(),
    ]));
    assert!(
        err.contains("env.dt_autopilot") && err.contains("divisor"),
        "{err}"
    );
    run_ok(
        train(&["--steps", "256", "--config", cfg.to_str().unwrap()])
            .args(["--checkpoint-every", "1"]),
    );
    for f in [
        "policy.safetensors",
        "optimizer.safetensors",
        "policy.json",
        "training.csv",
        "learning_curve.png",
        "report.json",
        "ppo.toml",
        "scenario.toml",
    ] {
        assert!(pol.join(f).is_file(), "{f} missing");
    }
    let meta = json(&pol.join("policy.json"));
    common::assert_documented("policy.json", &meta);
    assert_eq!(meta["env"], "fission_fusion");
    assert_eq!(meta["iteration"], 2);
    assert_eq!(
        meta["ppo"]["num_steps"], 32,
        "the config file's value is kept"
    );
    assert_eq!(meta["ppo"]["num_envs"], 4, "the flag's value wins");
    let report = json(&pol.join("report.json"));
    for k in [
        "global_steps",
        "env_steps_per_second",
        "seconds",
        "iterations",
    ] {
        assert!(report.get(k).is_some(), "report.json lacks {k}");
    }
    let csv = std::fs::read_to_string(pol.join("training.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("r_risk"), "{csv}");
    assert_eq!(csv.lines().count(), 3);
    // A second run into the same folder is refused without --resume.
    assert!(run_err(&mut train(&["--steps", "256"])).contains("--resume"));
    // --resume continues to the new total, keeping the CSV's earlier rows.
    run_ok(&mut train(&["--steps", "384", "--resume"]));
    assert_eq!(json(&pol.join("policy.json"))["iteration"], 3);
    assert_eq!(
        std::fs::read_to_string(pol.join("training.csv"))
            .unwrap()
            .lines()
            .count(),
        4
    );

    let ev = d.path().join("eval");
    let out = run_ok(
        swarmtwin()
            .args(["eval-policy"])
            .arg(&pol)
            .args(["--seeds", "2", "-o"])
            .arg(&ev),
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("risk"));
    let e = json(&ev.join("eval.json"));
    common::assert_documented("eval.json", &e);
    for side in ["ppo", "heuristic"] {
        for k in [
            "counterpoint_accuracy",
            "min_parent_distance_m",
            "mean_parent_sinr",
            "energy",
            "path_length_m",
            "risk",
            "seeds",
        ] {
            assert!(e[side].get(k).is_some(), "eval.json {side} lacks {k}");
        }
        assert_eq!(e[side]["seeds"], serde_json::json!([0, 1]));
    }
    // The seed-by-seed comparison: a difference per figure with its interval, and the breaches by seed.
    let risk = &e["paired"]["figures"][5];
    assert_eq!(risk["metric"], "risk");
    assert_eq!(risk["difference"]["n"], 2);
    let b = &e["paired"]["breaches"];
    let seeds: u64 = ["both", "only_ppo", "only_heuristic", "neither"]
        .iter()
        .map(|k| b[*k].as_u64().unwrap())
        .sum();
    assert_eq!(seeds, 2);
    let png = image::open(ev.join("eval_boxplots.png")).unwrap();
    assert!(png.width() > 100);

    let run = d.path().join("run");
    run_ok(
        swarmtwin()
            .args([
                "simulate",
                "fission_fusion",
                "--seed",
                "1",
                "--no-plots",
                "--policy",
            ])
            .arg(&pol)
            .arg("-o")
            .arg(&run),
    );
    assert!(run.join("metrics.json").is_file());
    // A policy for another scenario is refused, naming both.
    let err = run_err(
        swarmtwin()
            .args(["simulate", "sea_reconnaissance", "--no-plots", "--policy"])
            .arg(&pol)
            .arg("-o")
            .arg(d.path().join("run2")),
    );
    assert!(
        err.contains("fission_fusion") && err.contains("sea_reconnaissance"),
        "{err}"
    );
}

#[test]
fn pendulum_training_is_deterministic() {
    let d = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let out = d.path().join(name);
        run_ok(
            swarmtwin()
                .args([
                    "train-policy",
                    "pendulum",
                    "--steps",
                    "8192",
                    "--seed",
                    "5",
                    "-o",
                ])
                .arg(&out),
        );
        std::fs::read(out.join("policy.safetensors")).unwrap()
    };
    assert_eq!(run("a"), run("b"), "same seed, same weights");
}
