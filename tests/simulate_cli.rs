//! `swarmtwin simulate` and `swarmtwin bench sim` end to end.

mod common;

use common::{run_err, run_ok, swarmtwin};

#[test]
fn simulate_writes_the_run_folder_contract() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    run_ok(
        swarmtwin()
            .args(["simulate", "fission_fusion", "--seed", "1", "-o"])
            .arg(&out),
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    common::assert_documented("metrics.json", &m);
    for key in [
        "fission_time_s",
        "fusion_time_s",
        "parent_size",
        "subswarm_sizes",
        "counterpoint_accuracy",
        "min_parent_distance_m",
        "protected_radius_m",
        "mean_parent_sinr",
        "final_polarization",
        "collisions",
        "energy",
        "path_length_m",
    ] {
        assert!(m.get(key).is_some(), "metrics.json lacks {key}: {m}");
    }
    assert_eq!(m["parent_size"], 15);
    let keys: Vec<&String> = m.as_object().unwrap().keys().collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(keys, sorted, "keys are sorted");
    let timeline = std::fs::read_to_string(out.join("timeline.csv")).unwrap();
    assert!(timeline.starts_with("t,parent_size,"));
    assert_eq!(timeline.lines().count(), 152, "header + t = 0..=150");
    let traj = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    assert!(traj.lines().nth(1).unwrap().contains(",uav,"));
    let cfg: swarm::SimConfig =
        toml::from_str(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
    assert_eq!(cfg.seed, 1);
    for png in [
        "trajectories_top.png",
        "trajectories_3d.png",
        "timeseries.png",
    ] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&bytes[..4], b"\x89PNG", "{png}");
        assert!(bytes.len() > 10_000, "{png} is suspiciously small");
    }
    // Same seed, same bytes.
    let again = d.path().join("again");
    run_ok(
        swarmtwin()
            .args([
                "simulate",
                "fission_fusion",
                "--seed",
                "1",
                "--no-plots",
                "-o",
            ])
            .arg(&again),
    );
    for f in ["metrics.json", "timeline.csv", "trajectories.csv"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn bad_scenario_file_fails_naming_the_field() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("bad.toml");
    std::fs::write(&f, "base = \"fission_fusion\"\n[swarm]\ninertia = 2.0\n").unwrap();
    let out = swarmtwin()
        .arg("simulate")
        .arg(&f)
        .arg("-o")
        .arg(d.path().join("r"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("swarm.inertia") && err.contains("bad.toml"),
        "{err}"
    );
    assert!(!d.path().join("r/metrics.json").exists());
}

#[test]
fn bad_vehicle_configs_exit_2_naming_the_field_and_the_fix() {
    let d = tempfile::tempdir().unwrap();
    // `[vehicle.params]` replaces the preset's table whole: the preset's own, with one field changed.
    let params = |key: &str, value: toml::Value| {
        let mut t = toml::Table::try_from(quadrotor::QuadParams::airsim_generic()).unwrap();
        t.insert(key.into(), value);
        format!("[vehicle.params]\n{}", toml::to_string(&t).unwrap())
    };
    let inertia =
        toml::Value::try_from([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).unwrap();
    let cases = [
        (params("mass", 0.0.into()), "vehicle.params.mass", "> 0"),
        // Hover needs more than the rotors' maximum thrust.
        (
            params("mass", 2.0.into()),
            "vehicle.params.mass",
            "maximum thrust",
        ),
        (
            params("inertia", inertia),
            "vehicle.params.inertia",
            "positive-definite",
        ),
        // A physics step that does not divide the step it runs in (time.dt_autopilot, 0.01 s).
        (String::new(), "vehicle.dt_physics", "divide"),
    ];
    for (k, (table, field, fix)) in cases.iter().enumerate() {
        let step = if table.is_empty() {
            "dt_physics = 0.003\n"
        } else {
            ""
        };
        let text =
            format!("base = \"fission_fusion\"\n[vehicle]\nmodel = \"quadrotor\"\n{step}{table}");
        let f = d.path().join(format!("bad{k}.toml"));
        std::fs::write(&f, &text).unwrap();
        let out = swarmtwin()
            .arg("simulate")
            .arg(&f)
            .arg("-o")
            .arg(d.path().join("r"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(field) && err.contains(fix), "{text}\n{err}");
        assert!(!d.path().join("r/metrics.json").exists());
    }
}

#[test]
fn missing_site_is_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    let err = run_err(
        swarmtwin()
            .args(["simulate", "fission_fusion", "--site"])
            .arg(d.path().join("nowhere"))
            .arg("-o")
            .arg(d.path().join("r")),
    );
    assert!(
        err.contains("nowhere") && err.contains("swarmtwin reconstruct"),
        "{err}"
    );
}

#[test]
fn bench_sim_prints_one_json_object_per_size() {
    let out = run_ok(swarmtwin().args(["bench", "sim", "--json", "--sizes", "20,300,1000"]));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let sizes = |vehicle: &str| -> Vec<u64> {
        lines
            .iter()
            .filter(|l| l.get("vehicle").and_then(|v| v.as_str()) == Some(vehicle))
            .filter_map(|l| l.get("uavs").and_then(|v| v.as_u64()))
            .collect()
    };
    assert_eq!(sizes("autopilot"), vec![20, 300, 1000]);
    // The rigid-body quadrotor's rows: 1 ms physics steps.
    assert_eq!(sizes("quadrotor"), vec![20, 300, 1000]);
    for l in lines
        .iter()
        .filter(|l| l.get("vehicle").and_then(|v| v.as_str()) == Some("quadrotor"))
    {
        assert_eq!(l["dt_physics"].as_f64().unwrap(), 0.001);
    }
    for l in lines.iter().filter(|l| l.get("uavs").is_some()) {
        assert!(l["uav_steps_per_second"].as_f64().unwrap() > 0.0);
        assert!(l["threads"].as_u64().unwrap() >= 1);
    }
}

#[test]
fn fit_channel_writes_a_preset_that_a_scenario_file_accepts() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("links.csv");
    let mut text = String::from("t,tx_x,tx_y,tx_z,rx_x,rx_y,rx_z,rx_power_dbm\n");
    for k in 0..200 {
        let dist = 1.0 + k as f64;
        // Exact law: PL = 40 + 25 log10(d), tx 20 dBm.
        text.push_str(&format!(
            "{k},0,0,20,{dist},0,20,{}\n",
            20.0 - 40.0 - 25.0 * dist.log10()
        ));
    }
    std::fs::write(&csv, text).unwrap();
    let preset = d.path().join("preset.toml");
    run_ok(
        swarmtwin()
            .arg("fit-channel")
            .arg(&csv)
            .arg("-o")
            .arg(&preset),
    );
    let t: toml::Table = toml::from_str(&std::fs::read_to_string(&preset).unwrap()).unwrap();
    let model = &t["channel"]["realistic"]["model"];
    assert!((model["n"].as_float().unwrap() - 2.5).abs() < 1e-9);
    assert!((model["pl0_db"].as_float().unwrap() - 40.0).abs() < 1e-9);
    let scenario = d.path().join("s.toml");
    std::fs::write(
        &scenario,
        format!(
            "base = \"fission_fusion\"\n{}\n[time]\nduration = 5.0\n",
            std::fs::read_to_string(&preset).unwrap()
        ),
    )
    .unwrap();
    run_ok(
        swarmtwin()
            .arg("simulate")
            .arg(&scenario)
            .arg("--no-plots")
            .arg("-o")
            .arg(d.path().join("run")),
    );
    let bad = d.path().join("bad.csv");
    std::fs::write(&bad, "0,0,0,0,1,0,0,-50\n1,0,0,nope,1,0,0,-50\n").unwrap();
    let out = swarmtwin()
        .arg("fit-channel")
        .arg(&bad)
        .arg("-o")
        .arg(&preset)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("line 2") && err.contains("bad.csv"),
        "{err}"
    );
}

#[test]
fn perception_and_validate_flags_fail_with_a_fix() {
    let d = tempfile::tempdir().unwrap();
    let err = run_err(
        swarmtwin()
            .args(["simulate", "fission_fusion", "--perception", "camera", "-o"])
            .arg(d.path().join("run")),
    );
    assert!(err.contains("--site"), "{err}");
    let err = run_err(
        swarmtwin()
            .args(["simulate", "fission_fusion", "--conditions", "rain", "-o"])
            .arg(d.path().join("run")),
    );
    assert!(
        err.contains("rain") && err.contains("clear, fog, dusk"),
        "{err}"
    );
    let err = run_err(
        swarmtwin()
            .args(["validate", "photos", "--conditions", "clear,rain", "-o"])
            .arg(d.path().join("val")),
    );
    assert!(
        err.contains("rain") && err.contains("clear, fog, dusk"),
        "{err}"
    );
    assert!(
        !d.path().join("val").exists(),
        "nothing is built before the flags are checked"
    );
}

#[test]
fn realistic_channel_run_from_the_command_line() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    run_ok(
        swarmtwin()
            .args([
                "simulate",
                "fission_fusion",
                "--channel",
                "realistic",
                "--no-plots",
                "-o",
            ])
            .arg(&out),
    );
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(cfg.contains("mode = \"realistic\""), "{cfg}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["perception"]["mode"], "ground_truth");
}
