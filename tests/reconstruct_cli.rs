//! `swarmtwin reconstruct` end to end on a rendered survey, and the Rust model reader against pycolmap's output.

mod common;

use common::{py, run_ok, swarmtwin, synthetic_survey};
use sparse_model::{ModelFormat, Reconstruction, SiteFrame, SparseModel};

#[test]
fn reconstruct_survey_then_read_the_model_in_rust() {
    let d = tempfile::tempdir().unwrap();
    let images = synthetic_survey(&d.path().join("survey"), 3, 3);
    let site = d.path().join("site");
    let out = run_ok(
        swarmtwin()
            .arg("reconstruct")
            .arg(&images)
            .arg("-o")
            .arg(&site)
            .args(["--max-image-size", "0"]),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("reconstructed 9/9"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(site.join("reconstruct.json")).unwrap())
            .unwrap();
    common::assert_documented("reconstruct.json", &report);
    for key in [
        "images_total",
        "images_registered",
        "points3d",
        "mean_reprojection_error_px",
        "mean_track_length",
        "gps_rmse_m",
        "frame",
        "matcher",
        "mapper",
        "seconds",
        "options",
    ] {
        assert!(report.get(key).is_some(), "reconstruct.json lacks {key}");
    }
    assert!(report["gps_rmse_m"].as_f64().unwrap() < 0.1);

    // The site as the simulator and trainer load it.
    let s = Reconstruction::open(&site).unwrap();
    assert!(matches!(s.frame, SiteFrame::Enu { .. }));
    assert_eq!(s.model.images.len(), 9);
    assert_eq!(
        s.model.points3d.len() as u64,
        report["points3d"].as_u64().unwrap()
    );

    // Binary and text copies written by pycolmap agree.
    let txt = SparseModel::read(&site.join("sparse_txt")).unwrap();
    assert_eq!(txt.images.len(), s.model.images.len());
    for (id, im) in &s.model.images {
        let t = &txt.images[id];
        assert_eq!(t.name, im.name);
        assert!((t.cam_from_world.centre() - im.cam_from_world.centre()).length() < 1e-6);
        assert_eq!(t.points2d.len(), im.points2d.len());
    }

    // Values match what pycolmap itself reads from the same folder.
    let dump = py(&format!(
        "import pycolmap, json\nr = pycolmap.Reconstruction({:?})\n\
         print(json.dumps({{im.name: list(im.projection_center()) for im in r.images.values()}}))\n\
         print(json.dumps({{str(c.camera_id): list(c.params) for c in r.cameras.values()}}))",
        site.join("sparse/0").to_str().unwrap()
    ));
    let mut lines = dump.lines();
    let centres: std::collections::BTreeMap<String, Vec<f64>> =
        serde_json::from_str(lines.next().unwrap()).unwrap();
    let params: std::collections::BTreeMap<String, Vec<f64>> =
        serde_json::from_str(lines.next().unwrap()).unwrap();
    for im in s.model.images.values() {
        let c = im.cam_from_world.centre();
        let want = &centres[&im.name];
        assert!(
            (c.x - want[0]).abs() + (c.y - want[1]).abs() + (c.z - want[2]).abs() < 1e-9,
            "{}",
            im.name
        );
    }
    for cam in s.model.cameras.values() {
        // (serde_json's float parsing is not correctly rounded in the last bit; the files are compared exactly below)
        let want = &params[&cam.id.to_string()];
        assert_eq!(cam.params.len(), want.len());
        for (a, b) in cam.params.iter().zip(want) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    // What Rust writes, pycolmap reads back identically.
    let rust_out = d.path().join("rust_bin");
    s.model.write(&rust_out, ModelFormat::Binary).unwrap();
    let check = py(&format!(
        "import pycolmap\na = pycolmap.Reconstruction({:?})\nb = pycolmap.Reconstruction({:?})\n\
         assert a.num_reg_images() == b.num_reg_images() and a.num_points3D() == b.num_points3D()\n\
         for i in a.images.values():\n    j = b.find_image_with_name(i.name)\n\
         \x20   assert abs(i.projection_center() - j.projection_center()).max() == 0.0\n\
         \x20   assert i.num_points2D() == j.num_points2D()\n\
         for k, p in a.points3D.items():\n    assert (p.xyz == b.points3D[k].xyz).all() and p.track.length() == b.points3D[k].track.length()\n\
         print('same')",
        site.join("sparse/0").to_str().unwrap(),
        rust_out.to_str().unwrap()
    ));
    assert_eq!(check.trim(), "same");

    // The simulator runs in the site (ground plane at z = 0 of its ENU frame).
    let run = d.path().join("run");
    run_ok(
        swarmtwin()
            .args(["simulate", "fission_fusion", "--no-plots", "--site"])
            .arg(&site)
            .arg("-o")
            .arg(&run),
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["site"], "ground_plane(z=0)");
}

#[test]
fn reconstruct_bad_folder_fails_with_a_hint_and_exit_code() {
    let d = tempfile::tempdir().unwrap();
    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = swarmtwin()
        .arg("reconstruct")
        .arg(&empty)
        .arg("-o")
        .arg(d.path().join("site"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is empty") && err.contains("hint:"), "{err}");
}
