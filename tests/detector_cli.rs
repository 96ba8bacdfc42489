//! `swarmtwin dataset` and `--detector` end to end on a synthetic site (a ground plane of splats and its collision
//! mesh): the dataset's files and report, a camera run with the egomotion and onnx: detectors naming them in
//! `metrics.json`, and bad detectors refused with exit 2 naming the file and the fix.

mod common;

use std::path::Path;

use common::{run_err, run_ok, swarmtwin, write_site};

fn status(cmd: &mut std::process::Command) -> (i32, String) {
    let out = cmd.output().expect("run swarmtwin");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn dataset_writes_coco_and_yolo_and_resumes() {
    let d = tempfile::tempdir().unwrap();
    let site = d.path().join("site");
    write_site(&site);
    let out = d.path().join("ds");
    let args = |o: &Path| {
        let mut c = swarmtwin();
        c.arg("dataset").arg(&site).arg("-o").arg(o).args([
            "--frames",
            "6",
            "--conditions",
            "clear,dusk",
            "--size",
            "128x72",
        ]);
        c
    };
    run_ok(&mut args(&out));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    common::assert_documented("dataset.json", &report);
    for k in [
        "frames",
        "rendered",
        "reused",
        "labels",
        "per_class",
        "seconds",
        "files",
    ] {
        assert!(report.get(k).is_some(), "dataset.json lacks {k}");
    }
    assert_eq!(report["rendered"], 6);
    for f in [
        "annotations.json",
        "data.yaml",
        "dataset.toml",
        "images/000005.png",
        "depth/000005.png",
        "labels/000005.txt",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let img = image::open(out.join("images/000000.png")).unwrap();
    assert_eq!((img.width(), img.height()), (128, 72));
    run_ok(&mut args(&out));
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(
        (again["rendered"].as_u64(), again["reused"].as_u64()),
        (Some(0), Some(6))
    );
    let (code, err) = status(
        swarmtwin()
            .arg("dataset")
            .arg(&site)
            .arg("-o")
            .arg(d.path().join("bad"))
            .args(["--conditions", "snow"]),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("snow") && err.contains("clear, fog, dusk"),
        "{err}"
    );
}

#[test]
fn camera_runs_name_their_detector_and_bad_detectors_exit_2() {
    let d = tempfile::tempdir().unwrap();
    let site = d.path().join("site");
    write_site(&site);
    let model = d.path().join("colour.onnx");
    std::fs::write(
        &model,
        perception::detector::onnx_model::colour_model(128, 72, 4, [0.12, 0.12, 0.14], 0.1, 8.0),
    )
    .unwrap();
    let fly = |detector: &str, out: &Path| {
        let mut c = swarmtwin();
        c.args([
            "simulate",
            "fission_fusion",
            "--perception",
            "camera",
            "--camera-size",
            "128x72",
            "--no-plots",
        ])
        .arg("--site")
        .arg(&site)
        .args(["--detector", detector])
        .arg("-o")
        .arg(out);
        c
    };
    for (det, name) in [
        ("egomotion".to_string(), "egomotion".to_string()),
        (
            format!("onnx:{}", model.display()),
            format!("onnx:{}", model.display()),
        ),
    ] {
        let out = d.path().join(det.replace(['/', ':'], "_"));
        run_ok(&mut fly(&det, &out));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        common::assert_documented("metrics.json", &m);
        assert_eq!(m["detection"]["detector"], name.as_str());
        assert!(m["detection"]["ticks"].as_u64().unwrap() > 0);
    }
    let junk = d.path().join("junk.onnx");
    std::fs::write(&junk, b"junk").unwrap();
    let (code, err) = status(&mut fly(
        &format!("onnx:{}", junk.display()),
        &d.path().join("j"),
    ));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("junk.onnx") && err.contains("does not load"),
        "{err}"
    );
    let (code, err) = status(&mut fly("yolo", &d.path().join("y")));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("unknown detector") && err.contains("onnx:PATH"),
        "{err}"
    );
    let err = run_err(
        swarmtwin()
            .args(["validate", "nowhere", "-o"])
            .arg(d.path().join("v"))
            .args(["--detectors", "change,onnx:missing.onnx"]),
    );
    assert!(
        err.contains("missing.onnx") && err.contains("export"),
        "{err}"
    );
}
