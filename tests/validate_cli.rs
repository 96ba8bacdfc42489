//! `swarmtwin validate` as a gate: acceptance checks, the PASS/FAIL verdict in the table, report.json and JUnit,
//! exit status 1 on a failed check and 2 on bad input, every run in the comparison, reuse keyed on the
//! configuration. End to end on a small rendered survey (reconstruct -> train -> mesh -> runs).

mod common;

use std::process::Command;

use common::{run_err, swarmtwin, synthetic_survey};

fn status(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.output().expect("run swarmtwin");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_input_exits_2_before_any_work() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("val");
    let cases: [(&[&str], &[&str]); 8] = [
        (&["--camera-size", "0x0"], &["0x0", "positive and even"]),
        (&["--camera-size", "127x72"], &["127x72", "even"]),
        (&["--perception-hz", "0"], &["--perception-hz", "positive"]),
        (&["--seeds", "0"], &["--seeds 0"]),
        (&["--tolerance=-1"], &["--tolerance"]),
        (&["--conditions", "snow"], &["snow", "clear, fog, dusk"]),
        (&["--detectors", "yolo"], &["unknown detector", "onnx:PATH"]),
        (&["--detectors", "change,change"], &["change twice"]),
    ];
    for (flags, words) in cases {
        let (code, _, err) = status(
            swarmtwin()
                .args(["validate", "photos", "-o"])
                .arg(&out)
                .args(flags),
        );
        assert_eq!(code, 2, "{flags:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{flags:?}: {err}");
        }
    }
    // An unknown metric names the check and lists the metrics; a malformed expression says how to write one.
    let file = d.path().join("bad.toml");
    let bad_checks: [(&str, &[&str]); 2] = [
        (
            "colisions = \"== 0\"",
            &["colisions", "min_parent_distance_m"],
        ),
        ("collisions = \"= 0\"", &["`collisions`", "<= 120"]),
    ];
    for (check, words) in bad_checks {
        std::fs::write(
            &file,
            format!("base = \"fission_fusion\"\n[expect]\n{check}\n"),
        )
        .unwrap();
        let err = run_err(
            swarmtwin()
                .args(["validate", "photos", "--scenario"])
                .arg(&file)
                .arg("-o")
                .arg(&out),
        );
        for w in words {
            assert!(err.contains(w), "{check}: {err}");
        }
    }
    assert!(!out.exists(), "nothing is built before the checks are read");
}

#[test]
fn failing_expectation_exits_1_naming_the_check_everywhere() {
    let d = tempfile::tempdir().unwrap();
    let images = synthetic_survey(&d.path().join("survey"), 3, 3);
    let scenario = d.path().join("short.toml");
    // One check the swarm passes, one it cannot (fusion within a second of the start); the scenario's other
    // default checks are turned off.
    std::fs::write(
        &scenario,
        "base = \"fission_fusion\"\n[time]\nduration = 60\n[expect]\ncollisions = \"== 0\"\n\
         fusion_time_s = \"<= 1\"\nfinal_polarization = \"off\"\nfission_time_s = \"off\"\n\
         counterpoint_accuracy = \"off\"\nmin_parent_distance_m = \"off\"\nsite_collisions = \"off\"\n",
    )
    .unwrap();
    let out = d.path().join("val");
    let junit = d.path().join("junit.xml");
    let validate = |size: &str| {
        let mut c = swarmtwin();
        c.arg("validate")
            .arg(&images)
            .arg("-o")
            .arg(&out)
            .arg("--scenario")
            .arg(&scenario)
            .args([
                "--max-image-size",
                "0",
                "--train-steps",
                "30",
                "--train-resolution",
                "64",
            ])
            .args(["--camera-size", size, "--perception-hz", "0.5", "--junit"])
            .arg(&junit)
            .arg("--negative-control");
        c
    };
    let (code, stdout, stderr) = status(&mut validate("32x18"));
    assert_eq!(code, 1, "a failed check is exit 1\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("FAIL  ground_truth ") && stdout.contains("fusion_time_s <= 1"),
        "{stdout}"
    );
    assert!(
        stdout.contains("PASS  ground_truth ") && stdout.contains("collisions == 0"),
        "{stdout}"
    );
    assert!(stdout.contains("verdict: FAIL"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    common::assert_documented("report.json", &report);
    let train: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("site").join("train.json")).unwrap(),
    )
    .unwrap();
    common::assert_documented("train.json", &train);
    let v = &report["verdict"];
    assert_eq!(v["verdict"], "FAIL");
    // Four runs (ground truth, camera clear with the change and the egomotion detectors, realistic channel) x two
    // checks.
    assert_eq!(v["checks"], 8);
    assert_eq!(v["failed"], 4, "{v}");
    let failed: Vec<&str> = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["passed"] == false)
        .map(|r| r["check"].as_str().unwrap())
        .collect();
    assert!(
        failed.iter().all(|c| *c == "fusion_time_s <= 1"),
        "{failed:?}"
    );
    // The negative control is flown, kept out of the verdict, and reported with its own.
    let nc = &report["negative_control"];
    assert_eq!(nc["run"], "camera_clear_negative_control", "{nc}");
    assert_eq!(nc["failed_as_it_should"], true, "{nc}");
    assert_eq!(nc["setting"]["miss_rate"], 0.5);
    assert!(
        out.join("runs/camera_clear_negative_control/metrics.json")
            .is_file(),
        "its run folder"
    );
    assert!(stdout.contains("negative control"), "{stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert_eq!(xml.matches("<testcase ").count(), 8, "{xml}");
    assert_eq!(xml.matches("<failure ").count(), 4, "{xml}");
    assert!(xml.contains("name=\"fusion_time_s &lt;= 1\""), "{xml}");
    // Every run in the comparison, SINR in dB for both channels.
    let c = &report["comparison"];
    assert_eq!(
        c["runs"],
        serde_json::json!([
            "ground_truth",
            "camera_clear",
            "camera_clear_egomotion",
            "ground_truth_realistic_channel"
        ])
    );
    // Each detector's figures side by side, each camera run naming its detector.
    let by = report["detection"]["by_detector"].as_array().unwrap();
    let names: Vec<&str> = by.iter().map(|r| r["detector"].as_str().unwrap()).collect();
    assert_eq!(names, ["change", "egomotion"]);
    for (r, run) in by.iter().zip(["camera_clear", "camera_clear_egomotion"]) {
        assert_eq!(r["run"], run);
        assert!(
            r["by_distance"].as_array().is_some_and(|b| b.len() == 4),
            "{r}"
        );
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("runs").join(run).join("metrics.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(m["detection"]["detector"], r["detector"]);
    }
    let row = |m: &str| {
        c["metrics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["metric"] == m)
            .unwrap()
            .clone()
    };
    for run in ["ground_truth", "ground_truth_realistic_channel"] {
        let db = row("mean_parent_sinr_db")["runs"][run]["value"]
            .as_f64()
            .unwrap();
        assert!(db.is_finite() && db > -80.0 && db < 80.0, "{run}: {db} dB");
        assert!(
            row("p5_parent_sinr_db")["runs"][run]["value"]
                .as_f64()
                .unwrap()
                <= db
        );
    }
    // The detection figures checks may name are the ones the camera run writes.
    let camera: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("runs/camera_clear/metrics.json")).unwrap(),
    )
    .unwrap();
    for k in perception::DETECTION_METRICS {
        let v = &camera["detection"][k];
        assert!(
            v.is_number() || (v.is_null() && camera["detection"].get(k).is_some()),
            "detection.{k}: {v}"
        );
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.find("Verdict: FAIL").unwrap() < html.find("Every run compared").unwrap());
    assert!(html.contains("By detector"), "the detectors side by side");

    // Another camera size: the camera run is flown again (it was keyed on the old size), the others reused.
    let (code, stdout, _) = status(&mut validate("48x28"));
    assert_eq!(code, 1);
    assert!(stdout.contains("simulating camera_clear"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        report["reused"],
        serde_json::json!(["ground_truth", "ground_truth_realistic_channel"])
    );
    assert_eq!(
        report["flown"],
        serde_json::json!([
            "camera_clear",
            "camera_clear_egomotion",
            "camera_clear_negative_control"
        ])
    );
    let cfg = std::fs::read_to_string(out.join("runs/camera_clear/config.toml")).unwrap();
    assert!(
        cfg.contains("width = 48") && cfg.contains("height = 28"),
        "{cfg}"
    );

    // Without the impossible check, the same runs pass: exit 0, nothing flown again.
    std::fs::write(
        &scenario,
        "base = \"fission_fusion\"\n[time]\nduration = 60\n[expect]\ncollisions = \"== 0\"\n\
         fusion_time_s = \"off\"\nfinal_polarization = \"off\"\nfission_time_s = \"off\"\n\
         counterpoint_accuracy = \"off\"\nmin_parent_distance_m = \"off\"\n",
    )
    .unwrap();
    let (code, stdout, stderr) = status(&mut validate("48x28"));
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(stdout.contains("verdict: PASS"), "{stdout}");

    // With a trained policy (a tiny one: this checks the plumbing, not the learning) the ground-truth run is
    // flown again with it beside the heuristic's; nothing else is flown again.
    let pol = d.path().join("policy");
    let cfg = d.path().join("ppo.toml");
    std::fs::write(
        &cfg,
        "num_steps = 32\nnum_minibatches = 4\nupdate_epochs = 1\n[env]\nstart_pool = 8\n",
    )
    .unwrap();
    common::run_ok(
        swarmtwin()
            .args([
                "train-policy",
                "fission_fusion",
                "--envs",
                "4",
                "--steps",
                "128",
            ])
            .arg("--config")
            .arg(&cfg)
            .arg("-o")
            .arg(&pol),
    );
    let (code, stdout, stderr) = status(validate("48x28").arg("--policy").arg(&pol));
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["flown"], serde_json::json!(["ground_truth_policy"]));
    assert_eq!(report["comparison"]["runs"][1], "ground_truth_policy");
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("runs/ground_truth_policy/metrics.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(m["policy"], "ppo", "{m}");
    // A folder without a policy is refused before any work, naming the flag.
    let (code, _, err) = status(validate("48x28").arg("--policy").arg(d.path().join("nope")));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--policy") && err.contains("train-policy"),
        "{err}"
    );
}

#[test]
fn seeds_give_intervals_and_pass_rates() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("mc");
    common::run_ok(
        swarmtwin()
            .args([
                "simulate",
                "fission_fusion",
                "--seeds",
                "4",
                "--no-plots",
                "-o",
            ])
            .arg(&out),
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    common::assert_documented("summary.json", &s);
    assert_eq!(s["seeds"], serde_json::json!([0, 1, 2, 3]));
    let m = &s["metrics"]["min_parent_distance_m"];
    assert_eq!(m["n"], 4);
    let (lo, mean, hi) = (
        m["ci95"][0].as_f64().unwrap(),
        m["mean"].as_f64().unwrap(),
        m["ci95"][1].as_f64().unwrap(),
    );
    assert!(lo < mean && mean < hi, "{m}");
    for k in 0..4 {
        let one: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("seed_{k}/metrics.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(m["values"][k], one["min_parent_distance_m"]);
    }

    // Two seeds at a time: the same metrics, seed for seed, as one after the other.
    let one_at_a_time = d.path().join("serial");
    let both = d.path().join("parallel");
    for (dir, jobs) in [(&one_at_a_time, "1"), (&both, "2")] {
        common::run_ok(
            swarmtwin()
                .args(["simulate", "fission_fusion", "--seeds", "4", "--no-plots"])
                .args(["--jobs", jobs, "-o"])
                .arg(dir),
        );
    }
    for k in 0..4 {
        let read = |dir: &std::path::Path| {
            std::fs::read_to_string(dir.join(format!("seed_{k}/metrics.json"))).unwrap()
        };
        assert_eq!(read(&one_at_a_time), read(&both), "seed {k}");
    }
    let summary = |dir: &std::path::Path| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        v["metrics"].clone()
    };
    assert_eq!(summary(&one_at_a_time), summary(&both));
}
