//! Meshes share the frame buffer with the splats and are depth-tested against them.

mod common;

use common::*;
use gaussians::{Gaussians, sh};
use glam::{Quat, Vec3};
use splat_render::reference::{MeshSample, render_reference_with_mesh};
use splat_render::{MeshScene, RenderSettings, SplatRenderer, TriangleMesh};

/// One big opaque red splat at the origin.
fn red_splat() -> Gaussians {
    let mut g = Gaussians::with_degree(0);
    g.push(
        Vec3::ZERO,
        Vec3::splat(-1.0),
        Quat::IDENTITY,
        6.0,
        &[sh::rgb_to_dc(Vec3::new(1.0, 0.0, 0.0)).to_array()],
    );
    g
}

#[test]
fn a_wall_in_front_hides_the_splat_and_a_wall_behind_shows_around_it() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let scene = r.upload(&red_splat()).unwrap();
    // Camera on −y looking at the origin; walls are boxes facing it.
    let cam = look_at(Vec3::new(0.0, -5.0, 0.0), Vec3::ZERO, 64, 64, 64.0);
    let s = RenderSettings::default();
    let centre = 32 * 64 + 32;
    let corner = 2 * 64 + 2;

    let wall = |y: f32| {
        TriangleMesh::cuboid(
            Vec3::new(-5.0, y, -5.0),
            Vec3::new(5.0, y + 0.1, 5.0),
            Vec3::new(0.0, 0.0, 1.0),
        )
    };
    let front = MeshScene::new(&ctx, &[wall(-2.0)]);
    let f = &r.render(&scene, &[cam], &s, Some(&front)).unwrap()[0];
    assert!(
        f.rgb[centre].x < 0.01 && f.rgb[centre].z > 0.5,
        "wall in front: {:?}",
        f.rgb[centre]
    );
    assert!(
        (f.depth[centre] - 3.0).abs() < 1e-3,
        "depth {}",
        f.depth[centre]
    );
    assert_eq!(f.alpha[centre], 1.0);

    let back = MeshScene::new(&ctx, &[wall(2.0)]);
    let f = &r.render(&scene, &[cam], &s, Some(&back)).unwrap()[0];
    assert!(
        f.rgb[centre].x > 0.9 && f.rgb[centre].z < 0.05,
        "splat in front: {:?}",
        f.rgb[centre]
    );
    assert!(
        (f.depth[centre] - 5.0).abs() < 0.05,
        "depth {}",
        f.depth[centre]
    );
    assert!(
        f.rgb[corner].z > 0.5 && f.rgb[corner].x < 0.01,
        "wall around: {:?}",
        f.rgb[corner]
    );
    assert!(
        (f.depth[corner] - 7.0).abs() < 0.1,
        "corner depth {}",
        f.depth[corner]
    );
    // Head-light shading: 0.35 + 0.65 cos(angle between the face normal and the viewing ray).
    let shade = |i: u32, j: u32| {
        let (x, y) = (
            (i as f32 + 0.5 - 32.0) / 64.0,
            (j as f32 + 0.5 - 32.0) / 64.0,
        );
        0.35 + 0.65 / (1.0 + x * x + y * y).sqrt()
    };
    assert!(
        (f.rgb[corner].z - shade(2, 2)).abs() < 1e-3,
        "{:?} vs {}",
        f.rgb[corner],
        shade(2, 2)
    );
}

#[test]
fn composite_matches_the_reference_given_the_same_mesh_layer() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let g = random_scene(2000, 1, 3);
    let scene = r.upload(&g).unwrap();
    let cam = look_at(Vec3::new(0.0, -4.0, 0.0), Vec3::ZERO, 80, 60, 70.0);
    let s = RenderSettings::default();
    // A head-on wall through the middle of the cloud at y = 0.2 (camera z = 4.2): analytic layer.
    let colour = Vec3::new(0.2, 0.8, 0.4);
    let walls = MeshScene::new(
        &ctx,
        &[TriangleMesh::cuboid(
            Vec3::new(-9.0, 0.2, -9.0),
            Vec3::new(9.0, 0.3, 9.0),
            colour,
        )],
    );
    let gpu = &r.render(&scene, &[cam], &s, Some(&walls)).unwrap()[0];
    let layer: Vec<Option<MeshSample>> = (0..80 * 60)
        .map(|k| {
            let (x, y) = ((k % 80) as f32 + 0.5 - 40.0, (k / 80) as f32 + 0.5 - 30.0);
            let shade = 0.35 + 0.65 / (1.0 + (x * x + y * y) / (70.0 * 70.0)).sqrt();
            Some(MeshSample {
                colour: colour * shade,
                z: 4.2,
            })
        })
        .collect();
    let cpu = render_reference_with_mesh(&g, &cam, &s, Some(&layer));
    let a: Vec<f32> = gpu.rgb.iter().flat_map(|c| c.to_array()).collect();
    let b: Vec<f32> = cpu.rgb.iter().flat_map(|c| c.to_array()).collect();
    let off = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| (*x - *y).abs() > 1e-3)
        .count();
    assert!(off * 200 <= a.len(), "{off} of {} channels differ", a.len());
    assert!(mean_abs(&gpu.depth, &cpu.depth) < 1e-3);
}

#[test]
fn uav_markers_show_up_where_they_project() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let mut g = red_splat();
    g.means[0] = Vec3::new(0.0, -30.0, 0.0); // behind the camera, out of the way
    let scene = r.upload(&g).unwrap();
    let cam = look_at(Vec3::new(0.0, -5.0, 0.0), Vec3::ZERO, 64, 64, 64.0);
    let uav = Vec3::new(1.0, 0.0, 0.0); // 1 m east at 5 m: 12.8 px right of centre
    let marker = MeshScene::new(&ctx, &[TriangleMesh::octahedron(uav, 0.2, Vec3::ONE)]);
    let f = &r
        .render(&scene, &[cam], &RenderSettings::default(), Some(&marker))
        .unwrap()[0];
    let (u, v) = cam.project(cam.to_camera(uav));
    let k = v as usize * 64 + u as usize;
    assert!(f.rgb[k].min_element() > 0.3, "marker pixel {:?}", f.rgb[k]);
    assert!((f.depth[k] - 5.0).abs() < 0.25);
    assert_eq!(f.rgb[32 * 64 + 32], Vec3::ZERO);
}

#[test]
fn the_background_shows_wherever_no_mesh_covers_a_pixel() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let scene = r.upload(&red_splat()).unwrap();
    let cam = look_at(Vec3::new(0.0, -4.0, 0.0), Vec3::ZERO, 64, 48, 60.0);
    let s = RenderSettings {
        background: Vec3::new(0.6, 0.7, 0.85),
        ..Default::default()
    };
    // A small box far to the left: most pixels see no mesh.
    let marker = MeshScene::new(
        &ctx,
        &[TriangleMesh::cuboid(
            Vec3::new(-2.2, 0.0, -0.1),
            Vec3::new(-2.0, 0.2, 0.1),
            Vec3::ONE,
        )],
    );
    let with = &r.render(&scene, &[cam], &s, Some(&marker)).unwrap()[0];
    let without = &r.render(&scene, &[cam], &s, None).unwrap()[0];
    let same = with
        .rgb
        .iter()
        .zip(&without.rgb)
        .filter(|(a, b)| (**a - **b).abs().max_element() < 1e-4)
        .count();
    assert!(
        same * 10 >= with.rgb.len() * 9,
        "{same} of {} pixels unchanged",
        with.rgb.len()
    );
    assert!(
        with.rgb
            .iter()
            .zip(&without.rgb)
            .any(|(a, b)| (*a - *b).abs().max_element() > 0.1)
    );
}

#[test]
fn render_with_prior_equals_two_renders() {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let g = random_scene(1500, 1, 5);
    let scene = r.upload(&g).unwrap();
    let cams = [
        look_at(Vec3::new(0.0, -4.0, 0.0), Vec3::ZERO, 64, 48, 70.0),
        look_at(Vec3::new(3.0, -3.0, 1.0), Vec3::ZERO, 80, 40, 60.0),
    ];
    let s = RenderSettings {
        background: Vec3::new(0.6, 0.7, 0.85),
        ..Default::default()
    };
    let marker = MeshScene::new(
        &ctx,
        &[TriangleMesh::cuboid(
            Vec3::new(-0.3, -1.0, -0.3),
            Vec3::new(0.3, -0.8, 0.3),
            Vec3::new(0.1, 0.1, 0.1),
        )],
    );
    let both = r.render_with_prior(&scene, &cams, &s, &marker).unwrap();
    let with = r.render(&scene, &cams, &s, Some(&marker)).unwrap();
    let without = r.render(&scene, &cams, &s, None).unwrap();
    for (k, (a, b)) in both.iter().enumerate() {
        assert_eq!(a, &with[k], "camera {k}: with meshes");
        assert_eq!(b, &without[k], "camera {k}: the prior");
        assert_ne!(a.rgb, b.rgb, "the marker is in view of camera {k}");
        // Each camera's mesh layer is its own: the batch equals the camera rendered alone.
        let alone = r
            .render(&scene, std::slice::from_ref(&cams[k]), &s, Some(&marker))
            .unwrap();
        assert_eq!(a, &alone[0], "camera {k}: batch vs alone, with meshes");
    }
}
