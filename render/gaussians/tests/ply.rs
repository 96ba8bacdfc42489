//! PLY round trip, loading other tools' files, and malformed files as typed errors.

use std::path::Path;

use gaussians::{Gaussians, PlyError, read_ply, read_ply_bytes, write_ply, write_ply_bytes};
use glam::{Quat, Vec3};

fn sample(degree: u32) -> Gaussians {
    let mut g = Gaussians::with_degree(degree);
    let k = g.coeffs_per_splat();
    for i in 0..50 {
        let f = i as f32;
        let sh: Vec<[f32; 3]> = (0..k)
            .map(|j| [f * 0.01 + j as f32, -(j as f32) * 0.5, 0.25 * f])
            .collect();
        g.push(
            Vec3::new(f, -f * 0.5, 2.0 + f.sin()),
            Vec3::new(-3.0, -2.5, -f * 0.01),
            Quat::from_xyzw(0.1 * f, 0.2, -0.3, 1.0 + f),
            f * 0.1 - 2.0,
            &sh,
        );
    }
    g
}

#[test]
fn round_trip_every_degree() {
    let d = tempfile::tempdir().unwrap();
    for degree in 0..=3 {
        let g = sample(degree);
        let p = d.path().join(format!("d{degree}.ply"));
        write_ply(&p, &g, &["frame ENU z-up metres"]).unwrap();
        let back = read_ply(&p).unwrap();
        assert_eq!(back, g, "degree {degree}");
    }
}

#[test]
fn f_rest_is_channel_major() {
    let mut g = Gaussians::with_degree(1);
    g.push(
        Vec3::ZERO,
        Vec3::ZERO,
        Quat::IDENTITY,
        0.0,
        &[[0.0; 3], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]],
    );
    let bytes = write_ply_bytes(&g, &[]);
    let data = &bytes[bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11..];
    let f: Vec<f32> = data
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    // x y z nx ny nz dc0 dc1 dc2 | f_rest_0..8 = R of k=1..3, then G, then B.
    assert_eq!(&f[9..18], &[1.0, 4.0, 7.0, 2.0, 5.0, 8.0, 3.0, 6.0, 9.0]);
}

#[test]
fn loads_brush_export_without_normals() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/datasets/banana_brush/splats.ply");
    let g = read_ply(&p)
        .unwrap_or_else(|e| panic!("{e} (shared datasets expected beside the repository)"));
    assert_eq!(g.len(), 14_363);
    assert_eq!(g.sh_degree, 3);
    assert!(g.rotations.iter().all(|q| q.length() > 0.0));
    let o = g.opacity(0);
    assert!(o > 0.0 && o < 1.0);
}

#[test]
fn ascii_and_shuffled_properties_load() {
    let text = "ply\nformat ascii 1.0\ncomment SuperSplat-like\nelement vertex 2\nproperty float opacity\n\
                property float rot_1\nproperty float rot_2\nproperty float rot_3\nproperty float rot_0\n\
                property float f_dc_2\nproperty float f_dc_1\nproperty float f_dc_0\nproperty float scale_0\n\
                property float scale_1\nproperty float scale_2\nproperty float z\nproperty float y\nproperty float x\n\
                end_header\n0.5 0 0 0 1 0.3 0.2 0.1 -1 -2 -3 3 2 1\n-0.5 0 0 0 2 0 0 0 0 0 0 6 5 4\n";
    let g = read_ply_bytes(Path::new("mem.ply"), text.as_bytes()).unwrap();
    assert_eq!(g.len(), 2);
    assert_eq!(g.means[0], Vec3::new(1.0, 2.0, 3.0));
    assert_eq!(g.sh_of(0)[0], [0.1, 0.2, 0.3]);
    assert_eq!(g.log_scales[0], Vec3::new(-1.0, -2.0, -3.0));
    assert_eq!(g.rotations[1], Quat::from_xyzw(0.0, 0.0, 0.0, 2.0));
    assert_eq!(g.sh_degree, 0);
}

fn err(bytes: &[u8]) -> PlyError {
    read_ply_bytes(Path::new("bad.ply"), bytes).unwrap_err()
}

#[test]
fn malformed_files_are_typed_errors() {
    let good = write_ply_bytes(&sample(1), &[]);
    assert!(matches!(err(b"not a ply"), PlyError::NotPly { .. }));
    // Truncated data.
    let e = err(&good[..good.len() - 7]);
    assert!(matches!(e, PlyError::Truncated { vertices: 50, .. }), "{e}");
    assert!(e.to_string().contains("bad.ply"));
    // A property count that matches no SH degree.
    let text = String::from_utf8_lossy(&good).replace("property float f_rest_8\n", "");
    let e = err(text.as_bytes());
    assert!(matches!(e, PlyError::ShCount { count: 8, .. }), "{e}");
    // A missing required property.
    let text = String::from_utf8_lossy(&good).replacen(
        "property float opacity\n",
        "property float opacityx\n",
        1,
    );
    assert!(
        matches!(err(text.as_bytes()), PlyError::MissingProperty { name, .. } if name == "opacity")
    );
    // Big endian is refused with the fix.
    let text =
        String::from_utf8_lossy(&good).replacen("binary_little_endian", "binary_big_endian", 1);
    assert!(
        err(text.as_bytes())
            .to_string()
            .contains("binary_little_endian 1.0")
    );
}

#[test]
fn nan_and_inf_are_rejected_naming_the_splat() {
    for bad in [f32::NAN, f32::INFINITY] {
        let mut g = sample(0);
        g.means[7].y = bad;
        let e = err(&write_ply_bytes(&g, &[]));
        assert!(
            matches!(e, PlyError::NonFinite { index: 7, ref property, .. } if property == "y"),
            "{e}"
        );
    }
}

#[test]
fn random_corruption_never_panics() {
    let good = write_ply_bytes(&sample(2), &[]);
    let mut state = 0x2545f4914f6cdd1du64;
    for _ in 0..3000 {
        let mut b = good.clone();
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let cut = (state % b.len() as u64) as usize;
        if state & 1 == 0 {
            b.truncate(cut);
        } else {
            b[cut] = (state >> 24) as u8;
        }
        let _ = read_ply_bytes(Path::new("fuzz.ply"), &b);
    }
}
