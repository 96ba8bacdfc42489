//! `swarmtwin train-detector` and `eval-detector` end to end on a synthetic site: datasets written by
//! `swarmtwin dataset`, a short training that checkpoints and resumes, the export held to onnxruntime (PyPI) as
//! well as tract, COCO's AP held to pycocotools (the reference) on the same detections, and bad input refused with
//! exit 2 naming the file and the fix.

mod common;

use std::path::Path;

use common::{py, run_ok, swarmtwin, write_site};

fn dataset(site: &Path, out: &Path, frames: usize, seed: u64) {
    run_ok(
        swarmtwin()
            .arg("dataset")
            .arg(site)
            .arg("-o")
            .arg(out)
            .args(["--frames", &frames.to_string(), "--seed", &seed.to_string()])
            .args(["--conditions", "clear,fog", "--size", "128x72"]),
    );
}

fn status(cmd: &mut std::process::Command) -> (i32, String) {
    let out = cmd.output().expect("run swarmtwin");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_detector_trains_resumes_exports_and_scores_as_the_references_do() {
    let d = tempfile::tempdir().unwrap();
    let site = d.path().join("site");
    write_site(&site);
    let (train_ds, held_ds) = (d.path().join("train"), d.path().join("held"));
    dataset(&site, &train_ds, 24, 0);
    dataset(&site, &held_ds, 12, 9);
    let cfg = d.path().join("det.toml");
    std::fs::write(
        &cfg,
        "batch = 4\ncrop = [64, 48]\nwarmup_steps = 5\ncheckpoint_every = 10\nlog_every = 5\n",
    )
    .unwrap();
    let det = d.path().join("det");
    let train = |steps: &str, resume: bool| {
        let mut c = swarmtwin();
        c.arg("train-detector")
            .arg(&train_ds)
            .arg("-o")
            .arg(&det)
            .arg("--config")
            .arg(&cfg)
            .args(["--steps", steps]);
        if resume {
            c.arg("--resume");
        }
        c
    };
    run_ok(&mut train("20", false));
    let first = json(&det.join("det.json"));
    common::assert_documented("det.json", &first);
    assert_eq!(first["steps"], 20);
    assert!(first["images_per_second"].as_f64().unwrap() > 0.0);
    assert!(first["export_check"]["max_rel_diff"].as_f64().unwrap() <= 1e-4);
    assert_eq!(first["frame_size"], serde_json::json!([128, 72]));
    for f in [
        "model.onnx",
        "model.safetensors",
        "optimizer.safetensors",
        "state.json",
        "det.toml",
    ] {
        assert!(det.join(f).is_file(), "{f}");
    }
    // Resumed from its checkpoint to a larger total: the losses continue where they were.
    run_ok(&mut train("30", true));
    let resumed = json(&det.join("det.json"));
    assert_eq!(resumed["steps"], 30);
    let steps: Vec<u64> = resumed["losses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["step"].as_u64().unwrap())
        .collect();
    assert_eq!(steps, vec![5, 10, 15, 20, 25, 30]);

    let out = d.path().join("eval");
    run_ok(
        swarmtwin()
            .arg("eval-detector")
            .arg(&det)
            .arg(&held_ds)
            .arg("-o")
            .arg(&out),
    );
    let ev = json(&out.join("det_eval.json"));
    common::assert_documented("det_eval.json", &ev);
    assert_eq!(ev["held_out"], true);
    assert!(out.join("pr.png").is_file());
    let bands = ev["bands"].as_array().unwrap();
    let ap = |name: &str, key: &str| -> f64 {
        bands
            .iter()
            .find(|b| b["band"]["name"] == name)
            .and_then(|b| b[key].as_f64())
            .unwrap_or(-1.0)
    };

    // pycocotools on the same detections, class-agnostic, over all boxes and those of at least 16 px²: the model's
    // (few right at this training), then labelled boxes shifted, resized and rescored with false alarms among them
    // (every branch of the matching: hits at some thresholds only, misses, ignored boxes either side of 16 px²).
    check_against_pycocotools(&held_ds, &out.join("detections.json"), &ap);
    let data = detnet::data::load(&held_ds).unwrap();
    let jittered = jittered_detections(&data);
    let jittered_path = d.path().join("jittered.json");
    std::fs::write(&jittered_path, serde_json::to_string(&jittered).unwrap()).unwrap();
    let ours = |name: &str, key: &str| -> f64 {
        let band = detnet::eval::BANDS.iter().find(|b| b.name == name).unwrap();
        let r = detnet::eval::score_band(band, &data, &jittered, 0.25);
        if key == "ap50" { r.ap50 } else { r.ap }.unwrap_or(-1.0)
    };
    let all50 = ours("all", "ap50");
    assert!(all50 > 0.05 && all50 < 0.95, "{all50}");
    check_against_pycocotools(&held_ds, &jittered_path, &ours);

    // onnxruntime on the export-check frames gives candle's outputs.
    let diff = py(&format!(
        r#"
import json, struct
import numpy as np
import onnxruntime as ort
raw = open({check:?}, "rb").read()
n = struct.unpack("<Q", raw[:8])[0]
head = json.loads(raw[8:8 + n])
t = {{}}
for k, v in head.items():
    if k != "__metadata__":
        s, e = v["data_offsets"]
        t[k] = np.frombuffer(raw[8 + n + s:8 + n + e], dtype=np.float32).reshape(v["shape"])
assert t["input"].shape[0] == 20, t["input"].shape
o = ort.InferenceSession({model:?}, providers=["CPUExecutionProvider"]).run(None, {{"images": t["input"]}})[0]
print(float((np.abs(o - t["output"]) / np.maximum(1.0, np.abs(t["output"]))).max()))
"#,
        check = det.join("export_check.safetensors").to_str().unwrap(),
        model = det.join("model.onnx").to_str().unwrap(),
    ));
    let diff: f64 = diff.trim().parse().unwrap();
    assert!(diff <= 1e-4, "onnxruntime differs from candle by {diff}");

    // The model flies only on the camera size it was trained for.
    let (code, err) = status(
        swarmtwin()
            .args([
                "simulate",
                "fission_fusion",
                "--perception",
                "camera",
                "--camera-size",
                "64x48",
            ])
            .arg("--no-plots")
            .arg("--site")
            .arg(&site)
            .arg("--detector")
            .arg(format!("onnx:{}", det.join("model.onnx").display()))
            .arg("-o")
            .arg(d.path().join("sim")),
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("model.onnx") && err.contains("trained for 128x72"),
        "{err}"
    );
}

/// pycocotools' class-agnostic AP of `detections` (COCO results JSON) on `dataset`, over all boxes and those of at
/// least 16 px², equals `ap(band, "ap50" | "ap")`.
fn check_against_pycocotools(dataset: &Path, detections: &Path, ap: &dyn Fn(&str, &str) -> f64) {
    let reference = py(&format!(
        r#"
import contextlib, io, json
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval
with contextlib.redirect_stdout(io.StringIO()):
    gt = COCO({ann:?})
    dets = json.load(open({dets:?}))
    assert dets, "no detections to score"
    dt = gt.loadRes(dets)
    e = COCOeval(gt, dt, "bbox")
    e.params.useCats = 0
    e.params.areaRng = [[0, 1e10], [16, 1e10]]
    e.params.areaRngLbl = ["all", "big"]
    e.params.maxDets = [100]
    e.evaluate()
    e.accumulate()
p = e.eval["precision"]
out = {{}}
for a, name in enumerate(["all", ">=16px2"]):
    s = p[:, :, 0, a, 0]
    out[name] = [float(s[0][s[0] > -1].mean()) if (s[0] > -1).any() else -1.0,
                 float(s[s > -1].mean()) if (s > -1).any() else -1.0]
print(json.dumps(out))
"#,
        ann = dataset.join("annotations.json").to_str().unwrap(),
        dets = detections.to_str().unwrap(),
    ));
    let reference: serde_json::Value = serde_json::from_str(reference.trim()).unwrap();
    for name in ["all", ">=16px2"] {
        let (r50, r) = (
            reference[name][0].as_f64().unwrap(),
            reference[name][1].as_f64().unwrap(),
        );
        assert!(
            (ap(name, "ap50") - r50).abs() < 1e-9 && (ap(name, "ap") - r).abs() < 1e-9,
            "{name}: ours {} / {}, pycocotools {r50} / {r}",
            ap(name, "ap50"),
            ap(name, "ap")
        );
    }
}

/// Each labelled box of `data`, shifted and resized by up to a third of its size and scored at random, plus a false
/// alarm per frame: detections whose AP is neither 0 nor 1, deterministically.
fn jittered_detections(data: &detnet::data::Dataset) -> Vec<detnet::eval::Detection> {
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) as f32
    };
    let mut out = Vec::new();
    for f in &data.frames {
        for g in &f.boxes {
            if next() < 0.15 {
                continue; // missed
            }
            let [x, y, w, h] = g.bbox;
            let (dx, dy) = ((next() - 0.5) * 0.6 * w, (next() - 0.5) * 0.6 * h);
            let (sw, sh) = (1.0 + (next() - 0.5) * 0.6, 1.0 + (next() - 0.5) * 0.6);
            out.push(detnet::eval::Detection {
                image_id: f.id,
                category_id: 1,
                bbox: [x + dx, y + dy, w * sw, h * sh],
                score: next(),
                distance_m: g.distance_m,
            });
        }
        let (w, h) = (2.0 + 10.0 * next(), 1.0 + 5.0 * next());
        out.push(detnet::eval::Detection {
            image_id: f.id,
            category_id: 1,
            bbox: [next() * 100.0, next() * 60.0, w, h],
            score: next(),
            distance_m: 20.0,
        });
    }
    out
}

#[test]
fn bad_datasets_exit_2_naming_the_file_and_the_fix() {
    let d = tempfile::tempdir().unwrap();
    let train = |ds: &Path| {
        let mut c = swarmtwin();
        c.arg("train-detector")
            .arg(ds)
            .arg("-o")
            .arg(d.path().join("det"));
        status(&mut c)
    };
    // No dataset at all.
    let (code, err) = train(&d.path().join("nothing"));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("annotations.json") && err.contains("swarmtwin dataset"),
        "{err}"
    );
    // An empty one.
    let empty = d.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(
        empty.join("annotations.json"),
        r#"{"images": [], "annotations": []}"#,
    )
    .unwrap();
    let (code, err) = train(&empty);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("empty") && err.contains("--frames"), "{err}");
    // Labels whose image is gone.
    let site = d.path().join("site");
    write_site(&site);
    let ds = d.path().join("ds");
    dataset(&site, &ds, 3, 0);
    std::fs::remove_file(ds.join("images/000001.png")).unwrap();
    let (code, err) = train(&ds);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("000001.png")
            && err.contains("labels without images")
            && err.contains("rerun"),
        "{err}"
    );
}
