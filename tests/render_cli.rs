//! `swarmtwin render` and `swarmtwin bench render` end to end (on lavapipe in CI).

mod common;

use std::path::Path;

use common::{run_ok, swarmtwin};

fn shared(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/datasets")
        .join(rel)
}

fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(x, y)| ((*x as f64 - *y as f64) / 255.0).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (1.0 / mse).log10()
}

/// `swarmtwin render SPLATS --cameras CAMERAS -o OUT` (more arguments can be added before running it).
fn render(splats: &Path, cameras: &Path, out: &Path) -> std::process::Command {
    let mut c = swarmtwin();
    c.arg("render")
        .arg(splats)
        .arg("--cameras")
        .arg(cameras)
        .arg("-o")
        .arg(out);
    c
}

fn report(dir: &Path) -> serde_json::Value {
    let r =
        serde_json::from_str(&std::fs::read_to_string(dir.join("render.json")).unwrap()).unwrap();
    common::assert_documented("render.json", &r);
    r
}

#[test]
fn rendering_brush_splats_reproduces_brushs_own_renders() {
    let root = shared("banana_brush");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("render");
    run_ok(&mut render(
        &root.join("splats.ply"),
        &root.join("sparse/0"),
        &out,
    ));
    let r = report(&out);
    for key in ["frames", "width", "height", "frames_per_second", "adapter"] {
        assert!(r.get(key).is_some(), "render.json lacks {key}: {r}");
    }
    assert_eq!(r["frames"], 15);
    assert_eq!(
        (r["width"].as_u64(), r["height"].as_u64()),
        (Some(800), Some(532))
    );
    assert!(r["frames_per_second"].as_f64().unwrap() > 0.0);
    assert!(out.join("render.toml").is_file());
    for name in ["DSC_0423", "DSC_0431"] {
        let want = image::open(root.join(format!("reference_renders/{name}.png")))
            .unwrap()
            .to_rgb8();
        let ours = image::open(out.join(format!("rgb/{name}.png"))).unwrap();
        let ours = ours
            .resize_exact(
                want.width(),
                want.height(),
                image::imageops::FilterType::Triangle,
            )
            .to_rgb8();
        let p = psnr(ours.as_raw(), want.as_raw());
        println!("{name}: {p:.2} dB");
        assert!(p >= 25.0, "{name}: {p:.2} dB against Brush's own render");
        let depth = image::open(out.join(format!("depth/{name}.png")))
            .unwrap()
            .to_luma16();
        assert_eq!(depth.dimensions(), (800, 532));
        assert!(
            depth.pixels().filter(|p| p.0[0] > 0).count() > 100_000,
            "depth is mostly empty"
        );
    }
    // At Brush's own training resolution (the model's cameras scaled to 200 px) the match is much closer: the
    // full-size render differs mainly by resampling splats that were fitted at 200 px.
    let small = d.path().join("small");
    run_ok(
        render(&root.join("splats.ply"), &root.join("sparse/0"), &small).args([
            "--width",
            "200",
            "--no-depth",
        ]),
    );
    for name in ["DSC_0423", "DSC_0431"] {
        let want = image::open(root.join(format!("reference_renders/{name}.png")))
            .unwrap()
            .to_rgb8();
        let ours = image::open(small.join(format!("rgb/{name}.png")))
            .unwrap()
            .to_rgb8();
        assert_eq!(ours.dimensions(), want.dimensions());
        let p = psnr(ours.as_raw(), want.as_raw());
        println!("{name} at 200 px: {p:.2} dB");
        assert!(
            p >= 35.0,
            "{name} at 200 px: {p:.2} dB against Brush's own render"
        );
    }
}

#[test]
fn cameras_json_trajectories_and_meshes() {
    let root = shared("banana_brush");
    let d = tempfile::tempdir().unwrap();
    // The banana model's frame is arbitrary; its cameras sit a few units from the object near the origin.
    let cams = d.path().join("cameras.json");
    std::fs::write(
        &cams,
        r#"{"cameras": [
            {"name": "front", "width": 96, "height": 64, "fov_deg": 60, "position": [0, -6, 1], "look_at": [0, 0, 0]},
            {"width": 48, "height": 32, "fx": 40, "fy": 40, "cx": 24, "cy": 16,
             "cam_from_world": {"rotation_wxyz": [1, 0, 0, 0], "translation": [0, 0, 6]}}
        ]}"#,
    )
    .unwrap();
    let out = d.path().join("json");
    // Run as a user would outside `make`, with no runtime folder: Mesa must not complain about it.
    let o = run_ok(render(&root.join("splats.ply"), &cams, &out).env_remove("XDG_RUNTIME_DIR"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
    let r = report(&out);
    assert_eq!(r["frames"], 2);
    assert_eq!(r["sizes"], serde_json::json!([[48, 32], [96, 64]]));
    assert!(out.join("rgb/front.png").is_file() && out.join("rgb/camera_0001.png").is_file());

    // A simulator-style trajectory, and a box mesh in front of every camera position.
    let traj = d.path().join("trajectories.csv");
    std::fs::write(
        &traj,
        "t,kind,id,group,x,y,z,vx,vy,vz\n0,uav,0,0,0,-6,1,0,1,0\n0,uav,1,0,5,5,5,0,1,0\n1,uav,0,0,0,-5.5,1,0,1,0\n",
    )
    .unwrap();
    let obj = d.path().join("wall.obj");
    std::fs::write(
        &obj,
        "v -5 -4 -5\nv 5 -4 -5\nv 5 -4 5\nv -5 -4 5\nf 1 2 3 4\n",
    )
    .unwrap();
    let out = d.path().join("traj");
    run_ok(
        render(&root.join("splats.ply"), &traj, &out)
            .args([
                "--width",
                "64",
                "--height",
                "48",
                "--pitch-deg",
                "0",
                "--mesh",
            ])
            .arg(&obj),
    );
    let r = report(&out);
    assert_eq!(r["frames"], 2, "UAV 0 only: {r}");
    let img = image::open(out.join("rgb/t00000.000.png"))
        .unwrap()
        .to_rgb8();
    // The wall fills the view: grey everywhere.
    assert!(
        img.pixels().all(|p| p.0[0] > 100 && p.0[0] == p.0[1]),
        "the wall should hide the scene"
    );
    let depth = image::open(out.join("depth/t00000.000.png"))
        .unwrap()
        .to_luma16();
    assert_eq!(
        depth.get_pixel(32, 24).0[0],
        200,
        "wall 2 m ahead in centimetres"
    );
}

#[test]
fn bad_inputs_are_clear_errors() {
    let root = shared("banana_brush");
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("bad.json");
    std::fs::write(
        &bad,
        r#"{"cameras": [{"width": 10, "height": 10, "position": [0,0,0], "look_at": [0,0,1]}]}"#,
    )
    .unwrap();
    let out = render(&root.join("splats.ply"), &bad, &d.path().join("o"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cameras[0]") && err.contains("fov_deg"),
        "{err}"
    );

    let ply = d.path().join("broken.ply");
    std::fs::write(
        &ply,
        b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nend_header\n",
    )
    .unwrap();
    let out = render(&ply, &root.join("sparse/0"), &d.path().join("o"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.ply"), "{err}");
}

#[test]
fn bench_render_prints_one_json_object_per_measurement() {
    // A site without splats: the demo site's row is skipped whether or not `make demo` has run here.
    let no_site = tempfile::tempdir().unwrap();
    let out = run_ok(swarmtwin().args([
        "bench",
        "render",
        "--json",
        "--splats",
        "2000",
        "--resolutions",
        "256x144,64x48",
        "--cameras",
        "3",
        "--min-seconds",
        "0",
        "--site",
        no_site.path().to_str().unwrap(),
    ]));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // A row per measurement and path: the wgpu passes, then the native CPU renderer (`--renderers gpu,cpu`).
    assert_eq!(lines.len(), 4);
    for l in &lines {
        for key in [
            "splats",
            "width",
            "height",
            "cameras",
            "frames_per_second",
            "renderer",
            "adapter",
        ] {
            assert!(l.get(key).is_some(), "{key} missing: {l}");
        }
    }
    let col = |k: &str| lines.iter().map(|l| l[k].clone()).collect::<Vec<_>>();
    assert_eq!(
        col("cameras"),
        serde_json::json!([3, 1, 3, 1]).as_array().unwrap().clone()
    );
    assert_eq!(
        col("renderer"),
        serde_json::json!(["gpu", "gpu", "cpu", "cpu"])
            .as_array()
            .unwrap()
            .clone()
    );
    // The CPU rows count their work; blends happened.
    assert!(
        lines[2]["work"]["blends"].as_u64().unwrap() > 0,
        "{}",
        lines[2]
    );
    assert!(lines[0]["work"].is_null());
}
