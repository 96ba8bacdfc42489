//! Camera and pixel conventions, pinned.

use gaussians::{Gaussians, sh};
use glam::{Mat3, Quat, Vec3};
use splat_render::{Camera, RenderSettings, render_reference};

/// A camera at `centre` looking down −z (nadir): OpenCV x = east, y = south, z = down.
fn nadir(centre: Vec3, w: u32, h: u32) -> Camera {
    let rot_cw = Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z).transpose();
    Camera {
        rot_cw,
        t_cw: -(rot_cw * centre),
        fx: 100.0,
        fy: 100.0,
        cx: w as f32 / 2.0,
        cy: h as f32 / 2.0,
        width: w,
        height: h,
    }
}

#[test]
fn projection_follows_colmap() {
    let cam = nadir(Vec3::new(0.0, 0.0, 10.0), 64, 48);
    assert!((cam.centre() - Vec3::new(0.0, 0.0, 10.0)).length() < 1e-6);
    // A ground point 1 m east of the nadir point: +x in the image; 1 m north: up in the image (smaller row).
    let east = cam.project(cam.to_camera(Vec3::new(1.0, 0.0, 0.0)));
    let north = cam.project(cam.to_camera(Vec3::new(0.0, 1.0, 0.0)));
    assert!(
        (east.0 - 42.0).abs() < 1e-4 && (east.1 - 24.0).abs() < 1e-4,
        "{east:?}"
    );
    assert!(
        (north.0 - 32.0).abs() < 1e-4 && (north.1 - 14.0).abs() < 1e-4,
        "{north:?}"
    );
}

#[test]
fn a_splat_lands_on_its_projected_pixel_with_its_colour_and_depth() {
    let cam = nadir(Vec3::new(0.0, 0.0, 10.0), 64, 48);
    let mut g = Gaussians::with_degree(0);
    // Centre of pixel (42, 24) is (42.5, 24.5): the ground point (1.05, −0.05).
    let red = sh::rgb_to_dc(Vec3::new(1.0, 0.0, 0.0)).to_array();
    g.push(
        Vec3::new(1.05, -0.05, 0.0),
        Vec3::splat(-3.0),
        Quat::IDENTITY,
        5.0,
        &[red],
    );
    let f = render_reference(&g, &cam, &RenderSettings::default());
    let (best, _) = f
        .alpha
        .iter()
        .enumerate()
        .fold((0, 0.0), |b, (k, &a)| if a > b.1 { (k, a) } else { b });
    assert_eq!((best % 64, best / 64), (42, 24));
    let k = 24 * 64 + 42;
    assert!(f.alpha[k] > 0.9, "{}", f.alpha[k]);
    assert!((f.rgb[k] - Vec3::new(1.0, 0.0, 0.0) * f.alpha[k]).length() < 1e-3);
    assert!((f.depth[k] - 10.0).abs() < 1e-4);
    // Behind the camera: culled.
    let mut behind = Gaussians::with_degree(0);
    behind.push(
        Vec3::new(0.0, 0.0, 20.0),
        Vec3::splat(0.0),
        Quat::IDENTITY,
        5.0,
        &[red],
    );
    assert!(
        render_reference(&behind, &cam, &RenderSettings::default())
            .alpha
            .iter()
            .all(|&a| a == 0.0)
    );
}

#[test]
fn front_to_back_order_and_background() {
    let cam = nadir(Vec3::new(0.0, 0.0, 10.0), 16, 16);
    let mut g = Gaussians::with_degree(0);
    let c = |r, gr, b| [sh::rgb_to_dc(Vec3::new(r, gr, b)).to_array()];
    // Far green pushed first, near red second: the opaque red one must win.
    g.push(
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::splat(0.0),
        Quat::IDENTITY,
        8.0,
        &c(0.0, 1.0, 0.0),
    );
    g.push(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::splat(0.0),
        Quat::IDENTITY,
        8.0,
        &c(1.0, 0.0, 0.0),
    );
    let s = RenderSettings {
        background: Vec3::new(0.0, 0.0, 1.0),
        ..Default::default()
    };
    let f = render_reference(&g, &cam, &s);
    let k = 8 * 16 + 8;
    assert!(f.rgb[k].x > 0.98 && f.rgb[k].y < 0.02, "{:?}", f.rgb[k]);
    let empty = render_reference(&Gaussians::with_degree(0), &cam, &s);
    assert!(empty.rgb.iter().all(|&p| p == Vec3::new(0.0, 0.0, 1.0)));
}

#[test]
fn view_matrix_and_clip_space_agree_with_the_pixel_projection() {
    use glam::Vec4Swizzles;
    let mut cam = nadir(Vec3::new(3.0, -2.0, 40.0), 256, 144);
    cam.cx = 120.3;
    cam.cy = 75.9;
    cam.fy = 104.0;
    for world in [
        Vec3::new(1.0, 2.0, 0.0),
        Vec3::new(-20.0, 7.0, 5.0),
        Vec3::new(3.0, -2.0, 39.0),
    ] {
        let p = cam.to_camera(world);
        // The GPU's camera-from-world matrix is the COLMAP pose, OpenCV axes.
        let v = cam.view_matrix() * world.extend(1.0);
        assert!((v.xyz() - p).length() < 1e-4, "{v} vs {p}");
        // Clip space: NDC x runs −1..1 over the pixel edges left to right, y is +1 on the top row, and
        // z = near / depth (reversed Z).
        let clip = cam.clip_from_camera(p, 0.01);
        let ndc = clip.xyz() / clip.w;
        let (u, w) = cam.project(p);
        assert!((ndc.x - (2.0 * u / 256.0 - 1.0)).abs() < 1e-5, "{ndc} {u}");
        assert!((ndc.y - (1.0 - 2.0 * w / 144.0)).abs() < 1e-5, "{ndc} {w}");
        assert!((ndc.z - 0.01 / p.z).abs() < 1e-7);
    }
}

#[test]
fn look_at_puts_the_target_at_the_principal_point_with_up_at_the_top() {
    let intr = splat_render::Intrinsics::from_fov(200, 100, 90.0);
    assert!((intr.fx - 100.0).abs() < 1e-4);
    let cam = Camera::look_at(
        Vec3::new(0.0, -10.0, 2.0),
        Vec3::new(0.0, 0.0, 2.0),
        Vec3::Z,
        intr,
    )
    .unwrap();
    let (u, v) = cam.project(cam.to_camera(Vec3::new(0.0, 0.0, 2.0)));
    assert!((u - 100.0).abs() < 1e-4 && (v - 50.0).abs() < 1e-4);
    // Higher in the world is higher in the image (smaller row); east is to the right when looking north.
    let (_, v_up) = cam.project(cam.to_camera(Vec3::new(0.0, 0.0, 3.0)));
    let (u_east, _) = cam.project(cam.to_camera(Vec3::new(1.0, 0.0, 2.0)));
    assert!(v_up < 50.0 && u_east > 100.0);
    assert!(Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Z, intr).is_none());
}
