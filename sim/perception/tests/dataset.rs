//! `perception::dataset` on a synthetic site of known geometry (a ground plane of splats): every box's aircraft
//! is in front of the camera and projects inside its box, which lies within the image; visible aircraft are in
//! the pixels of their boxes; the same seed gives the same frames whatever the count; a rerun reuses the frames.

use std::path::Path;

use perception::dataset::{DatasetOptions, write};
use splat_render::RendererKind;

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn read(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read")).expect("json")
}

#[test]
fn boxes_hold_their_aircraft_and_reruns_reuse_frames() {
    let splats = perception::synthetic::ground(80.0, 1.0, 1);
    let ground = site::GroundPlane::default();
    let dir = tempfile::tempdir().expect("tmp");
    let opts = DatasetOptions {
        frames: 12,
        seed: 5,
        conditions: vec!["clear".into(), "fog".into()],
        ..Default::default()
    };
    let w = write(
        &splats,
        &ground,
        &opts,
        RendererKind::Cpu,
        dir.path(),
        |_| {},
    )
    .expect("dataset");
    assert_eq!((w.rendered, w.reused), (12, 0));
    assert!(w.labels >= 12, "at least one aircraft per frame: {w:?}");
    let coco = read(&dir.path().join("annotations.json"));
    let images = coco["images"].as_array().expect("images");
    assert_eq!(images.len(), 12);
    let mut checked_pixels = 0;
    for a in coco["annotations"].as_array().expect("annotations") {
        let img = &images[a["image_id"].as_u64().unwrap() as usize - 1];
        let (iw, ih) = (
            img["width"].as_f64().unwrap(),
            img["height"].as_f64().unwrap(),
        );
        let b = floats(&a["bbox"]);
        assert!(
            b[0] >= 0.0 && b[1] >= 0.0 && b[2] > 0.0 && b[3] > 0.0,
            "{a}"
        );
        assert!(b[0] + b[2] <= iw + 1e-3 && b[1] + b[3] <= ih + 1e-3, "{a}");
        // The aircraft's centre, in this camera, is in front of it and inside its box.
        let cam = &img["camera"];
        let r: Vec<Vec<f64>> = cam["rotation"]
            .as_array()
            .unwrap()
            .iter()
            .map(floats)
            .collect();
        let t = floats(&cam["translation"]);
        let p = floats(&a["position"]);
        let q: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| r[i][j] * p[j]).sum::<f64>() + t[i])
            .collect();
        assert!(q[2] > 0.0, "behind the camera: {a}");
        let u = cam["fx"].as_f64().unwrap() * q[0] / q[2] + cam["cx"].as_f64().unwrap();
        let v = cam["fy"].as_f64().unwrap() * q[1] / q[2] + cam["cy"].as_f64().unwrap();
        if u >= 0.0 && v >= 0.0 && u < iw && v < ih {
            assert!(
                u >= b[0] - 0.5
                    && u <= b[0] + b[2] + 0.5
                    && v >= b[1] - 0.5
                    && v <= b[1] + b[3] + 0.5,
                "centre ({u}, {v}) outside {b:?}"
            );
        }
        let dist = (0..3).map(|i| q[i] * q[i]).sum::<f64>().sqrt();
        assert!((dist - a["distance_m"].as_f64().unwrap()).abs() < 1e-3);
        assert_eq!(
            a["visibility"].as_f64().unwrap(),
            1.0,
            "nothing but the ground to hide behind"
        );
        // In a clear frame a foe of a few pixels or more is drawn in its box: a pixel near the body colour.
        if img["conditions"] == "clear" && a["category_id"] == 1 && b[2] * b[3] >= 6.0 {
            let rgb = image::open(dir.path().join(img["file_name"].as_str().unwrap()))
                .unwrap()
                .to_rgb8();
            let mut best = 1.0f32;
            for y in b[1] as u32..((b[1] + b[3]).ceil() as u32).min(ih as u32) {
                for x in b[0] as u32..((b[0] + b[2]).ceil() as u32).min(iw as u32) {
                    let px = rgb.get_pixel(x, y);
                    let d = (0..3)
                        .map(|c| (px[c] as f32 / 255.0 - [0.12, 0.12, 0.14][c]).abs())
                        .fold(0.0f32, f32::max);
                    best = best.min(d);
                }
            }
            assert!(best < 0.08, "no body-coloured pixel in {b:?} ({best})");
            checked_pixels += 1;
        }
    }
    assert!(checked_pixels > 0, "some foes were large enough to check");
    // YOLO labels: one line per annotation, normalised.
    let lines: usize = (0..12)
        .map(|k| {
            std::fs::read_to_string(dir.path().join(format!("labels/{k:06}.txt")))
                .unwrap()
                .lines()
                .count()
        })
        .sum();
    assert_eq!(lines, w.labels);
    // A rerun renders nothing again; a longer one from the same seed starts with the same frames.
    let again = write(
        &splats,
        &ground,
        &opts,
        RendererKind::Cpu,
        dir.path(),
        |_| {},
    )
    .expect("dataset");
    assert_eq!((again.rendered, again.reused), (0, 12));
    let other = tempfile::tempdir().expect("tmp");
    let longer = DatasetOptions {
        frames: 15,
        ..opts.clone()
    };
    write(
        &splats,
        &ground,
        &longer,
        RendererKind::Cpu,
        other.path(),
        |_| {},
    )
    .expect("dataset");
    for k in 0..12 {
        let name = format!("images/{k:06}.png");
        assert_eq!(
            std::fs::read(dir.path().join(&name)).unwrap(),
            std::fs::read(other.path().join(&name)).unwrap(),
            "{name}"
        );
    }
    let c2 = read(&other.path().join("annotations.json"));
    assert_eq!(
        c2["annotations"].as_array().unwrap()[..w.labels],
        coco["annotations"].as_array().unwrap()[..]
    );
    // Impossible options are refused, naming the field.
    let bad = DatasetOptions {
        distance_m: [10.0, 2.0],
        ..opts
    };
    let e = write(
        &splats,
        &ground,
        &bad,
        RendererKind::Cpu,
        dir.path(),
        |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("distance_m"), "{e}");
}
