//! Scene queries against analytic answers: a ground quad with a box (the "building") on it.

use glam::Vec3;
use site::{Heightfield, Obstacles, SiteMesh, floaters};

/// Ground z = 0 over [-20, 20]², a box [4, 6] x [-1, 1] x [0, 2].
fn scene() -> SiteMesh {
    let mut v = vec![
        Vec3::new(-20.0, -20.0, 0.0),
        Vec3::new(20.0, -20.0, 0.0),
        Vec3::new(20.0, 20.0, 0.0),
        Vec3::new(-20.0, 20.0, 0.0),
    ];
    let mut t = vec![[0, 1, 2], [0, 2, 3]];
    let cube = splat_render::TriangleMesh::cuboid(
        Vec3::new(4.0, -1.0, 0.0),
        Vec3::new(6.0, 1.0, 2.0),
        Vec3::ONE,
    );
    let base = v.len() as u32;
    v.extend(&cube.positions);
    t.extend(cube.triangles.iter().map(|f| f.map(|i| i + base)));
    SiteMesh::from_triangles(v, t, "scene").unwrap()
}

#[test]
fn first_hit_distance_and_normal() {
    let m = scene();
    let h = m
        .first_hit(Vec3::new(0.0, 0.0, 1.0), Vec3::new(2.0, 0.0, 0.0), 100.0)
        .unwrap();
    assert!((h.distance - 4.0).abs() < 1e-5, "{h:?}");
    assert!((h.normal - -Vec3::X).length() < 1e-5, "{h:?}");
    // Roof from above, ground beside the box; the normal faces the ray.
    let h = m
        .first_hit(Vec3::new(5.0, 0.0, 10.0), -Vec3::Z, 100.0)
        .unwrap();
    assert!((h.distance - 8.0).abs() < 1e-5 && (h.normal - Vec3::Z).length() < 1e-5);
    let h = m
        .first_hit(Vec3::new(-3.0, 2.0, 10.0), Vec3::new(0.3, 0.0, -1.0), 100.0)
        .unwrap();
    let expect = 10.0 * (1.0f32 + 0.09).sqrt();
    assert!(
        (h.distance - expect).abs() < 1e-4,
        "{} vs {expect}",
        h.distance
    );
    // Up into the sky and out of range: nothing.
    assert!(
        m.first_hit(Vec3::new(0.0, 0.0, 1.0), Vec3::Z, 100.0)
            .is_none()
    );
    assert!(
        m.first_hit(Vec3::new(0.0, 0.0, 1.0), Vec3::X, 3.9)
            .is_none()
    );
    assert!(m.first_hit(Vec3::ZERO, Vec3::ZERO, 10.0).is_none());
}

#[test]
fn batched_rays_equal_single_rays() {
    let m = scene();
    let rays: Vec<(Vec3, Vec3)> = (0..5000)
        .map(|k| {
            let a = k as f32 * 0.013;
            let b = k as f32 * 0.007;
            (
                Vec3::new(
                    -5.0 + (k % 97) as f32 * 0.1,
                    -3.0 + (k % 31) as f32 * 0.2,
                    3.0,
                ),
                Vec3::new(a.cos() * b.sin(), a.sin() * b.sin(), -b.cos().abs() - 0.1),
            )
        })
        .collect();
    let batch = m.first_hits(&rays, 200.0);
    for (r, b) in rays.iter().zip(&batch) {
        assert_eq!(*b, m.first_hit(r.0, r.1, 200.0));
    }
    assert!(batch.iter().filter(|h| h.is_some()).count() > 4000);
}

#[test]
fn spheres_capsules_and_line_of_sight() {
    let m = scene();
    // A UAV body of radius 0.3 next to the wall at x = 4.
    assert!(m.collides(Vec3::new(3.8, 0.0, 1.0), 0.3));
    assert!(!m.collides(Vec3::new(3.6, 0.0, 1.0), 0.3));
    assert!((m.distance(Vec3::new(3.0, 0.0, 1.0)) - 1.0).abs() < 1e-5);
    // A capsule swept past the wall's corner misses; one swept through the box hits; one grazing the roof touches.
    assert!(!m.capsule_intersects(Vec3::new(0.0, 1.5, 1.0), Vec3::new(10.0, 1.5, 1.0), 0.4));
    assert!(m.capsule_intersects(Vec3::new(0.0, 1.5, 1.0), Vec3::new(10.0, 1.5, 1.0), 0.6));
    assert!(m.capsule_intersects(Vec3::new(0.0, 0.0, 1.0), Vec3::new(10.0, 0.0, 1.0), 0.1));
    assert!(m.capsule_intersects(Vec3::new(0.0, 0.0, 2.2), Vec3::new(10.0, 0.0, 2.2), 0.25));
    assert!(!m.capsule_intersects(Vec3::new(0.0, 0.0, 2.4), Vec3::new(10.0, 0.0, 2.4), 0.25));
    // Line of sight across the box is blocked below its roof, free above, and free beside it.
    assert!(!m.line_of_sight(Vec3::new(0.0, 0.0, 1.0), Vec3::new(10.0, 0.0, 1.0)));
    assert!(m.line_of_sight(Vec3::new(0.0, 0.0, 2.5), Vec3::new(10.0, 0.0, 2.5)));
    assert!(m.line_of_sight(Vec3::new(0.0, 3.0, 1.0), Vec3::new(10.0, 3.0, 1.0)));
    // Ground height by ray cast.
    assert!((m.ground_z(5.0, 0.0) - 2.0).abs() < 1e-5);
    assert!(m.ground_z(-7.0, 3.0).abs() < 1e-5);
}

#[test]
fn heightfield_matches_the_mesh() {
    let m = scene();
    let hf = Heightfield::from_mesh(&m, 0.5).unwrap();
    assert_eq!((hf.nx, hf.ny), (80, 80));
    assert_eq!(hf.unknown_cells(), 0);
    assert_eq!(hf.height_range(), (0.0, 2.0));
    // At cell centres it equals the mesh; away from the box edges, everywhere.
    for (x, y, z) in [
        (5.25, 0.25, 2.0),
        (-10.0, 7.3, 0.0),
        (5.0, 0.0, 2.0),
        (15.0, -15.0, 0.0),
    ] {
        assert!((hf.ground_z(x, y) - z).abs() < 1e-5, "({x}, {y})");
        assert!((hf.ground_z(x, y) - m.ground_z(x as f32, y as f32)).abs() < 1e-5);
    }
    // Between a roof cell and a ground cell it interpolates; outside the grid it holds the edge.
    let edge = hf.ground_z(4.0, 0.25);
    assert!((edge - 1.0).abs() < 1e-5, "{edge}");
    assert_eq!(hf.ground_z(-100.0, 0.0), 0.0);
    assert!((hf.height_above_ground(Vec3::new(5.0, 0.0, 12.0)) - 10.0).abs() < 1e-5);
    // Round trip through the file, and bad files.
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("heightfield.bin");
    hf.write(&p).unwrap();
    assert_eq!(Heightfield::read(&p).unwrap(), hf);
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 10]).unwrap();
    let e = Heightfield::read(&p).unwrap_err().to_string();
    assert!(
        e.contains("truncated") && e.contains("swarmtwin mesh"),
        "{e}"
    );
    std::fs::write(&p, b"nope").unwrap();
    assert!(
        Heightfield::read(&p)
            .unwrap_err()
            .to_string()
            .contains("magic")
    );
    assert!(Heightfield::from_mesh(&m, 0.0).is_err());
}

#[test]
fn floaters_are_splats_in_free_air_over_the_known_surface() {
    let m = scene();
    let hf = Heightfield::from_mesh(&m, 0.5).unwrap();
    let at = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
    // Over the roof (2 m), its edge (a roof cell beside the point's ground cell), the open ground, and off the grid.
    assert_eq!(hf.height_above_known_top(at(5.0, 0.0, 3.0)), Some(1.0));
    assert_eq!(hf.height_above_known_top(at(6.2, 0.0, 2.5)), Some(0.5));
    assert_eq!(hf.height_above_known_top(at(-10.0, 3.0, 4.0)), Some(4.0));
    assert_eq!(hf.height_above_known_top(at(50.0, 0.0, 4.0)), None);
    let means = [
        at(5.0, 0.0, 2.1),    // on the roof
        at(6.2, 0.0, 2.5),    // on the roof's edge
        at(-10.0, 3.0, 0.3),  // on the ground
        at(-10.0, 3.0, 9.0),  // 9 m up over the ground: a floater
        at(5.0, 0.0, 6.0),    // 4 m over the roof: a floater
        at(80.0, 0.0, 30.0),  // the far shore, beyond the grid: kept
        at(-10.0, 3.0, -4.0), // under the ground: not a floater (the mesh's own filter keeps those out)
    ];
    assert_eq!(
        floaters(&hf, &means, 2.0),
        [false, false, false, true, true, false, false]
    );
    // Where nothing was hit, nothing is known: kept.
    let mut holes = hf.clone();
    holes.known.iter_mut().for_each(|k| *k = false);
    assert!(floaters(&holes, &means, 2.0).iter().all(|f| !f));
}

#[test]
fn ply_round_trip_and_bad_files() {
    let m = scene();
    let (v, t) = m.triangles();
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("collision.ply");
    site::ply::write_ply_mesh(&p, &v, &t).unwrap();
    let back = SiteMesh::load(&p).unwrap();
    assert_eq!(back.triangles(), (v.clone(), t.clone()));
    // ascii with extra properties and a quad.
    let a = d.path().join("quad.ply");
    std::fs::write(
        &a,
        "ply\nformat ascii 1.0\ncomment x\nelement vertex 4\nproperty float x\nproperty float y\n\
         property float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\n\
         property uchar flags\nend_header\n0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3 9\n",
    )
    .unwrap();
    assert_eq!(SiteMesh::load(&a).unwrap().num_triangles(), 2);
    // Truncated binary, out-of-range index, no faces, unknown extension: each names the file.
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 7]).unwrap();
    let e = SiteMesh::load(&p).err().unwrap().to_string();
    assert!(
        e.contains("collision.ply") && e.contains("truncated"),
        "{e}"
    );
    std::fs::write(
        &a,
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n3 0 1 5\n",
    )
    .unwrap();
    let e = SiteMesh::load(&a).err().unwrap().to_string();
    assert!(
        e.contains("quad.ply") && e.contains("refers to vertex 5"),
        "{e}"
    );
    std::fs::write(
        &a,
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
    )
    .unwrap();
    assert!(
        SiteMesh::load(&a)
            .err()
            .unwrap()
            .to_string()
            .contains("no triangles")
    );
    let e = SiteMesh::load(&d.path().join("x.stl"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains(".ply or .obj"), "{e}");
}
