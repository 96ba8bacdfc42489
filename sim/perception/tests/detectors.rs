//! The detectors on hand-made inputs: the ONNX decoder (YOLOv8 and YOLOv5 layouts, thresholds, classes, NMS,
//! letterboxing) on models built in code, the errors for models it cannot read, and the ego-motion baseline on an
//! analytically rendered pair of frames (a textured ground seen from a moving camera, with and without a mover).

use glam::Vec3;
use perception::detector::onnx::OnnxDetector;
use perception::detector::onnx_model::{Attr, Builder, colour_model};
use perception::detector::{Detector, FrameInput, PixelBox};
use splat_render::{Camera, Intrinsics};
use swarm::perception::{EgoMotionConfig, OnnxConfig};

const FOE: [f32; 3] = [0.1, 0.1, 0.12];

fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).expect("write model");
    p
}

fn front_cam(w: u32, h: u32) -> Camera {
    Camera::look_at(
        Vec3::ZERO,
        Vec3::X,
        Vec3::Z,
        Intrinsics::from_fov(w, h, 90.0),
    )
    .expect("camera")
}

/// A grey frame with foe-coloured squares `(x0, y0, size)`.
fn frame_with(w: u32, h: u32, squares: &[(u32, u32, u32)]) -> Vec<Vec3> {
    let mut rgb = vec![Vec3::splat(0.6); (w * h) as usize];
    for &(x0, y0, s) in squares {
        for y in y0..y0 + s {
            for x in x0..x0 + s {
                rgb[(y * w + x) as usize] = Vec3::from_array(FOE);
            }
        }
    }
    rgb
}

fn run_boxes(det: &mut OnnxDetector, cam: &Camera, rgb: &[Vec3]) -> Vec<PixelBox> {
    let dist = vec![10.0f32; rgb.len()];
    let f = FrameInput {
        uav: 0,
        t: 0.0,
        camera: cam,
        rgb,
        distance: &dist,
        prior: None,
    };
    det.boxes(std::slice::from_ref(&f))
        .expect("inference")
        .remove(0)
}

#[test]
fn the_colour_model_finds_its_squares_and_nms_merges_neighbouring_cells() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = write(&dir, "colour.onnx", &colour_model(64, 48, 4, FOE, 0.1, 8.0));
    let cam = front_cam(64, 48);
    // One square inside a cell, one straddling four cells.
    let rgb = frame_with(64, 48, &[(8, 8, 4), (42, 26, 4)]);
    let merged = OnnxConfig {
        iou: 0.1,
        ..Default::default()
    };
    let mut det = OnnxDetector::load_for(&path, &merged, None).expect("loads");
    let boxes = run_boxes(&mut det, &cam, &rgb);
    assert_eq!(boxes.len(), 2, "{boxes:?}");
    for (sq, b) in [(10.0f32, 10.0f32), (44.0, 28.0)]
        .iter()
        .zip(&boxes_sorted(&boxes))
    {
        let c = (0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1));
        assert!(
            (c.0 - sq.0).abs() <= 2.0 && (c.1 - sq.1).abs() <= 2.0,
            "{c:?} vs {sq:?}"
        );
        assert!((b.score - 1.0).abs() < 1e-5);
    }
    // Without merging, the straddling square is seen by each of its four cells.
    let mut all = OnnxDetector::load_for(
        &path,
        &OnnxConfig {
            iou: 0.9,
            ..Default::default()
        },
        None,
    )
    .expect("loads");
    assert_eq!(run_boxes(&mut all, &cam, &rgb).len(), 5);
    // Nothing of the colour: nothing found.
    assert!(run_boxes(&mut det, &cam, &frame_with(64, 48, &[])).is_empty());
}

fn boxes_sorted(b: &[PixelBox]) -> Vec<PixelBox> {
    let mut v = b.to_vec();
    v.sort_by(|a, b| a.x0.total_cmp(&b.x0));
    v
}

#[test]
fn frames_of_another_size_are_letterboxed_and_boxes_come_back_in_frame_pixels() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = write(&dir, "colour.onnx", &colour_model(64, 48, 4, FOE, 0.1, 8.0));
    // A 64 x 64 frame into the 64 x 48 input: scale 0.75, 8 px grey borders left and right.
    let cam = front_cam(64, 64);
    let rgb = frame_with(64, 64, &[(20, 30, 8)]);
    for letterbox in [true, false] {
        let cfg = OnnxConfig {
            iou: 0.1,
            letterbox,
            ..Default::default()
        };
        let mut det = OnnxDetector::load_for(&path, &cfg, None).expect("loads");
        let boxes = run_boxes(&mut det, &cam, &rgb);
        assert_eq!(boxes.len(), 1, "letterbox {letterbox}: {boxes:?}");
        let c = (
            0.5 * (boxes[0].x0 + boxes[0].x1),
            0.5 * (boxes[0].y0 + boxes[0].y1),
        );
        // Within a cell (4 input px = 5.3 frame px) of the square's centre (24, 34).
        assert!(
            (c.0 - 24.0).abs() <= 5.4 && (c.1 - 34.0).abs() <= 5.4,
            "letterbox {letterbox}: {c:?}"
        );
    }
}

/// A model whose output is `values` (shape `dims`) whatever the input `[1, 3, 16, 16]`.
fn fixed_output_model(dims: &[i64], values: Vec<f32>) -> Vec<u8> {
    let mut b = Builder::default();
    b.input("images", &[1, 3, 16, 16])
        .output("out", dims)
        .constant("fixed", dims, values)
        .constant("zero", &[1], vec![0.0])
        .node(
            "ReduceMax",
            &["images"],
            "m",
            vec![
                ("axes", Attr::Ints(vec![0, 1, 2, 3])),
                ("keepdims", Attr::Int(0)),
            ],
        )
        .node("Mul", &["m", "zero"], "z", vec![])
        .node("Add", &["fixed", "z"], "out", vec![]);
    b.encode()
}

#[test]
fn yolov5_outputs_are_decoded_with_objectness_classes_and_nms() {
    // Rows: cx, cy, w, h, objectness, class 0, class 1 (input pixels of a 16 x 16 input).
    #[rustfmt::skip]
    let rows: Vec<[f32; 7]> = vec![
        [4.0, 4.0, 4.0, 4.0, 0.9, 0.1, 0.8],  // class 1, 0.72
        [4.5, 4.0, 4.0, 4.0, 0.9, 0.1, 0.7],  // overlaps the first: suppressed
        [12.0, 12.0, 2.0, 2.0, 0.5, 0.9, 0.0], // class 0, 0.45
        [8.0, 8.0, 2.0, 2.0, 0.2, 0.9, 0.9],  // 0.18: below the threshold
        [1.0, 1.0, 2.0, 2.0, 0.9, 0.0, 0.0],
        [1.0, 1.0, 2.0, 2.0, 0.9, 0.0, 0.0],
        [1.0, 1.0, 2.0, 2.0, 0.9, 0.0, 0.0],
        [1.0, 1.0, 2.0, 2.0, 0.9, 0.0, 0.0],
    ];
    let dir = tempfile::tempdir().expect("tmp");
    let values: Vec<f32> = rows.iter().flatten().copied().collect();
    let path = write(&dir, "v5.onnx", &fixed_output_model(&[1, 8, 7], values));
    let cam = front_cam(16, 16);
    let rgb = vec![Vec3::ZERO; 256];
    let mut det = OnnxDetector::load_for(&path, &OnnxConfig::default(), None).expect("loads");
    let boxes = run_boxes(&mut det, &cam, &rgb);
    assert_eq!(boxes.len(), 2, "{boxes:?}");
    assert_eq!((boxes[0].class, boxes[1].class), (1, 0));
    assert!((boxes[0].score - 0.72).abs() < 1e-5 && (boxes[1].score - 0.45).abs() < 1e-5);
    assert_eq!(
        (boxes[0].x0, boxes[0].y0, boxes[0].x1, boxes[0].y1),
        (2.0, 2.0, 6.0, 6.0)
    );
    // Only class 0 counts as an aircraft.
    let mut only0 = OnnxDetector::load_for(
        &path,
        &OnnxConfig {
            classes: vec![0],
            ..Default::default()
        },
        None,
    )
    .expect("loads");
    let b0 = run_boxes(&mut only0, &cam, &rgb);
    assert_eq!(b0.len(), 1);
    assert_eq!(b0[0].class, 0);
}

#[test]
fn models_the_decoder_cannot_read_are_refused_with_the_file_and_shapes() {
    let dir = tempfile::tempdir().expect("tmp");
    let cfg = OnnxConfig::default();
    let msg = |p: &std::path::Path| match OnnxDetector::load_for(p, &cfg, None) {
        Ok(_) => panic!("{} loaded", p.display()),
        Err(e) => e.to_string(),
    };
    let junk = write(&dir, "junk.onnx", b"not a model at all");
    let m = msg(&junk);
    assert!(
        m.contains("junk.onnx") && m.contains("does not load"),
        "{m}"
    );
    let missing = dir.path().join("missing.onnx");
    assert!(msg(&missing).contains("no such file"));
    // Rank-3 input.
    let mut b = Builder::default();
    b.input("x", &[3, 16, 16])
        .output("y", &[3, 16, 16])
        .node("Relu", &["x"], "y", vec![]);
    let rank3 = write(&dir, "rank3.onnx", &b.encode());
    let m = msg(&rank3);
    assert!(
        m.contains("rank3.onnx") && m.contains("[3, 16, 16]") && m.contains("[N, 3, H, W]"),
        "{m}"
    );
    // An image-shaped output is no box list.
    let mut b = Builder::default();
    b.input("x", &[1, 3, 16, 16])
        .output("y", &[1, 3, 16, 16])
        .node("Relu", &["x"], "y", vec![]);
    let image_out = write(&dir, "image_out.onnx", &b.encode());
    let m = msg(&image_out);
    assert!(
        m.contains("image_out.onnx") && m.contains("[1, 3, 16, 16]") && m.contains("YOLOv8"),
        "{m}"
    );
    // An open input size without input_size.
    let mut b = Builder::default();
    b.input("x", &[1, 3, -1, -1])
        .output("y", &[1, 3, -1, -1])
        .node("Relu", &["x"], "y", vec![]);
    let open = write(&dir, "open.onnx", &b.encode());
    assert!(msg(&open).contains("input_size"), "{}", msg(&open));
}

/// The ground z = 0 with a texture, and optionally a dark sphere, seen by `cam`: (rgb, ray distance).
fn render_analytic(cam: &Camera, sphere: Option<(Vec3, f32)>) -> (Vec<Vec3>, Vec<f32>) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let c = cam.centre();
    let mut rgb = vec![Vec3::new(0.6, 0.7, 0.85); w * h];
    let mut dist = vec![0.0f32; w * h];
    for j in 0..h {
        for i in 0..w {
            let d = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
            let k = j * w + i;
            if d.z < -1e-4 {
                let t = -c.z / d.z;
                let p = c + d * t;
                let tex = 0.45
                    + 0.2 * (0.7 * p.x).sin() * (0.9 * p.y).cos()
                    + 0.1 * (0.23 * p.x + 0.31 * p.y).sin();
                rgb[k] = Vec3::new(tex, 0.8 * tex + 0.1, 0.5 * tex + 0.15);
                dist[k] = t;
            }
            if let Some((s, r)) = sphere {
                let oc = c - s;
                let b = oc.dot(d);
                let disc = b * b - (oc.length_squared() - r * r);
                if disc > 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 && (dist[k] == 0.0 || t < dist[k]) {
                        rgb[k] = Vec3::from_array(FOE);
                        dist[k] = t;
                    }
                }
            }
        }
    }
    (rgb, dist)
}

fn flying_cam(centre: Vec3, yaw: f32) -> Camera {
    let fwd = Vec3::new(yaw.cos(), yaw.sin(), -0.35).normalize();
    Camera::look_at(
        centre,
        centre + fwd,
        Vec3::Z,
        Intrinsics::from_fov(160, 90, 90.0),
    )
    .expect("camera")
}

fn egomotion_blobs(
    cams: [Camera; 2],
    spheres: [Option<(Vec3, f32)>; 2],
) -> Vec<perception::detect::Blob> {
    let mut det =
        perception::detector::egomotion::EgoMotionDetector::new(EgoMotionConfig::default(), 0.2);
    let mut last = Vec::new();
    for (k, (cam, s)) in cams.iter().zip(spheres).enumerate() {
        let (rgb, dist) = render_analytic(cam, s);
        let f = FrameInput {
            uav: 3,
            t: k as f64,
            camera: cam,
            rgb: &rgb,
            distance: &dist,
            prior: None,
        };
        last = det
            .detect(std::slice::from_ref(&f))
            .expect("detect")
            .remove(0);
        if k == 0 {
            assert!(last.is_empty(), "a first frame has nothing to compare with");
        }
    }
    last
}

#[test]
fn egomotion_finds_a_mover_from_a_moving_camera_and_nothing_in_a_static_scene() {
    // The UAV flies 6 m east and turns 4 degrees between the frames.
    let cams = [
        flying_cam(Vec3::new(0.0, 0.0, 15.0), 0.0),
        flying_cam(Vec3::new(6.0, 0.5, 15.0), 4f32.to_radians()),
    ];
    let now = Vec3::new(30.0, 2.0, 10.0);
    // What the sightings keep (DetectionConfig's defaults: 2 px to a fifth of the frame, within 60 m); beyond
    // 60 m the ground's texture is finer than a pixel and aliases differently from each pose, and a false change
    // on the ground grows over the ground into a region no target is.
    let kept = |b: &perception::detect::Blob| {
        b.pixels >= 2 && b.pixels as f32 <= 0.2 * 160.0 * 90.0 && b.range > 0.0 && b.range <= 60.0
    };
    let static_scene = egomotion_blobs(cams, [None, None]);
    let noise: usize = static_scene.iter().map(|b| b.pixels).sum();
    assert!(
        !static_scene.iter().any(kept),
        "the static ground moved: {static_scene:?}"
    );
    let parked = egomotion_blobs(cams, [Some((now, 0.6)), Some((now, 0.6))]);
    assert!(
        !parked.iter().any(kept),
        "a body that stays put: {parked:?}"
    );
    // The mover came 8 m closer along the ground between the frames.
    let moving = egomotion_blobs(
        cams,
        [
            Some((now + Vec3::new(8.0, -3.0, 0.0), 0.6)),
            Some((now, 0.6)),
        ],
    );
    let big: Vec<_> = moving.iter().filter(|b| kept(b)).collect();
    assert_eq!(
        big.len(),
        1,
        "one mover, its old place not a second one: {moving:?} (static noise {noise} px)"
    );
    let (u, v) = cams[1].project(cams[1].to_camera(now));
    let b = big[0];
    assert!(
        (b.centroid.0 - u).abs() < 2.0 && (b.centroid.1 - v).abs() < 2.0,
        "{:?} vs ({u}, {v})",
        b.centroid
    );
    let range = now.distance(cams[1].centre());
    assert!((b.range - range).abs() < 0.7, "{} vs {range}", b.range);
}
