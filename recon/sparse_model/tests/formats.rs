//! Round trips through both formats, and malformed files giving typed errors (never a panic).

use glam::{DQuat, DVec2, DVec3};
use sparse_model::*;

fn sample() -> SparseModel {
    let mut m = SparseModel::default();
    let models = [
        (CameraModel::SimplePinhole, vec![500.0, 320.0, 240.0]),
        (CameraModel::Pinhole, vec![500.0, 510.0, 320.0, 240.0]),
        (CameraModel::SimpleRadial, vec![500.0, 320.0, 240.0, 0.01]),
        (CameraModel::Radial, vec![500.0, 320.0, 240.0, 0.01, -0.002]),
        (
            CameraModel::Opencv,
            vec![500.0, 505.0, 320.0, 240.0, 0.01, -0.02, 0.001, 0.0005],
        ),
    ];
    for (k, (model, params)) in models.into_iter().enumerate() {
        let id = k as u32 + 1;
        m.cameras.insert(
            id,
            Camera {
                id,
                model,
                width: 640,
                height: 480,
                params,
            },
        );
    }
    for id in 1..=5u32 {
        let rotation =
            DQuat::from_euler(glam::EulerRot::XYZ, 0.1 * id as f64, -0.2, 0.3).normalize();
        let points2d = (0..4)
            .map(|j| Point2D {
                xy: DVec2::new(10.5 + j as f64, 20.25 * id as f64),
                point3d_id: (j % 2 == 0).then_some(j as u64 + 1),
            })
            .collect();
        m.images.insert(
            id,
            Image {
                id,
                camera_id: id,
                name: format!("IMG_{id:04}.JPG"),
                cam_from_world: CamFromWorld::new(rotation, DVec3::new(0.1, -2.0, 3.5) * id as f64),
                points2d,
            },
        );
    }
    for id in 1..=3u64 {
        m.points3d.insert(
            id,
            Point3D {
                id,
                xyz: DVec3::new(1.0 / 3.0, id as f64 * 1e-7, -12345.678),
                rgb: [id as u8, 128, 255],
                error: 0.123456789,
                track: vec![
                    TrackElement {
                        image_id: 1,
                        point2d_idx: 0,
                    },
                    TrackElement {
                        image_id: 2,
                        point2d_idx: 2,
                    },
                ],
            },
        );
    }
    m
}

#[test]
fn binary_round_trip_is_exact() {
    let d = tempfile::tempdir().unwrap();
    let m = sample();
    m.write(d.path(), ModelFormat::Binary).unwrap();
    assert_eq!(SparseModel::detect(d.path()).unwrap(), ModelFormat::Binary);
    assert_eq!(SparseModel::read(d.path()).unwrap(), m);
}

#[test]
fn text_round_trip_is_exact() {
    let d = tempfile::tempdir().unwrap();
    let m = sample();
    m.write(d.path(), ModelFormat::Text).unwrap();
    assert_eq!(SparseModel::detect(d.path()).unwrap(), ModelFormat::Text);
    assert_eq!(SparseModel::read(d.path()).unwrap(), m);
}

#[test]
fn rigs_and_frames_files_are_tolerated() {
    let d = tempfile::tempdir().unwrap();
    sample().write(d.path(), ModelFormat::Binary).unwrap();
    std::fs::write(d.path().join("rigs.bin"), [1u8, 2, 3]).unwrap();
    std::fs::write(d.path().join("frames.bin"), [9u8; 17]).unwrap();
    assert_eq!(SparseModel::read(d.path()).unwrap(), sample());
}

#[test]
fn camera_centre_and_axes_follow_colmap() {
    // A camera 10 m above the origin looking straight down (OpenCV axes: x east, y south, z down).
    let r = glam::DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z).transpose(); // rows = camera axes in world
    let centre = DVec3::new(0.0, 0.0, 10.0);
    let pose = CamFromWorld::new(DQuat::from_mat3(&r), -(r * centre));
    assert!((pose.centre() - centre).length() < 1e-12);
    assert!((pose.forward() - -DVec3::Z).length() < 1e-12);
    assert!((pose.up() - DVec3::Y).length() < 1e-12); // image top points north
    let p = pose.transform_point(DVec3::ZERO);
    assert!((p - DVec3::new(0.0, 0.0, 10.0)).length() < 1e-12); // ground is 10 m in front
}

#[test]
fn pinhole_of_each_model() {
    let m = sample();
    assert_eq!(m.cameras[&1].pinhole().fy, 500.0);
    assert_eq!(m.cameras[&2].pinhole().fy, 510.0);
    assert_eq!(m.cameras[&3].distortion(), &[0.01]);
    assert_eq!(m.cameras[&5].pinhole().cx, 320.0);
    let s = m.cameras[&2].pinhole().scaled_to(320, 240);
    assert_eq!((s.fx, s.fy, s.cx, s.cy), (250.0, 255.0, 160.0, 120.0));
}

#[test]
fn every_truncation_of_a_binary_file_is_a_typed_error() {
    let d = tempfile::tempdir().unwrap();
    sample().write(d.path(), ModelFormat::Binary).unwrap();
    for name in ["cameras.bin", "images.bin", "points3D.bin"] {
        let path = d.path().join(name);
        let full = std::fs::read(&path).unwrap();
        for cut in 0..full.len() {
            let data = &full[..cut];
            let err = match name {
                "cameras.bin" => read_cameras_bin(&path, data).err(),
                "images.bin" => read_images_bin(&path, data).err(),
                _ => read_points3d_bin(&path, data).err(),
            };
            let err = err.unwrap_or_else(|| panic!("{name} cut at {cut} was accepted"));
            assert!(err.to_string().contains(name), "{err}");
        }
    }
}

#[test]
fn huge_counts_do_not_allocate_and_fail_cleanly() {
    let p = std::path::Path::new("images.bin");
    let mut data = u64::MAX.to_le_bytes().to_vec();
    data.extend([0u8; 100]);
    let e = read_images_bin(p, &data).unwrap_err();
    assert!(matches!(e, SparseModelError::Truncated { .. }), "{e}");
}

#[test]
fn nan_and_unknown_model_are_rejected() {
    let d = tempfile::tempdir().unwrap();
    let mut m = sample();
    m.points3d.get_mut(&1).unwrap().xyz.x = f64::NAN;
    m.write(d.path(), ModelFormat::Binary).unwrap();
    let e = SparseModel::read(d.path()).unwrap_err().to_string();
    assert!(e.contains("points3D.bin") && e.contains("NaN"), "{e}");

    let path = d.path().join("cameras.bin");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[12..16].copy_from_slice(&99i32.to_le_bytes()); // first camera's model id
    let e = read_cameras_bin(&path, &bytes).unwrap_err();
    assert!(
        matches!(e, SparseModelError::UnknownCameraModel { model_id: 99, .. }),
        "{e}"
    );
}

#[test]
fn malformed_text_names_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    sample().write(d.path(), ModelFormat::Text).unwrap();
    let path = d.path().join("cameras.txt");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("PINHOLE 640", "PINHOLE abc");
    std::fs::write(&path, text).unwrap();
    let e = SparseModel::read(d.path()).unwrap_err().to_string();
    assert!(e.contains("cameras.txt:") && e.contains("width"), "{e}");
}

#[test]
fn image_with_unknown_camera_is_reported() {
    let d = tempfile::tempdir().unwrap();
    let mut m = sample();
    m.cameras.remove(&3);
    m.write(d.path(), ModelFormat::Binary).unwrap();
    let e = SparseModel::read(d.path()).unwrap_err().to_string();
    assert!(e.contains("IMG_0003.JPG") && e.contains("camera 3"), "{e}");
}

#[test]
fn missing_model_says_how_to_make_one() {
    let d = tempfile::tempdir().unwrap();
    let e = SparseModel::read(d.path()).unwrap_err().to_string();
    assert!(e.contains("swarmtwin reconstruct"), "{e}");
}

#[test]
fn random_byte_flips_never_panic() {
    let d = tempfile::tempdir().unwrap();
    sample().write(d.path(), ModelFormat::Binary).unwrap();
    let path = d.path().join("images.bin");
    let full = std::fs::read(&path).unwrap();
    let mut state = 0x9e3779b97f4a7c15u64; // xorshift: deterministic, no extra dependency
    for _ in 0..2000 {
        let mut data = full.clone();
        for _ in 0..4 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let i = (state % data.len() as u64) as usize;
            data[i] = (state >> 32) as u8;
        }
        let _ = read_images_bin(&path, &data);
        let _ = read_cameras_bin(&path, &data);
        let _ = read_points3d_bin(&path, &data);
    }
}
