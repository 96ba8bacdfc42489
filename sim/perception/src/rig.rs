//! The camera on each UAV: fixed to the body, looking along the heading and pitched down by the mount's tilt.

use glam::Vec3;
use splat_render::{Camera, Intrinsics};
use swarm::perception::CameraMount;

/// How far ahead of the body centre the camera sits, in body spans: outside its own airframe, so a camera never
/// sees the UAV that carries it.
pub const LENS_AHEAD_SPANS: f32 = 0.6;

/// The camera of a UAV at `position` (scene ENU) with `heading` (rad from +x, counter-clockwise) and body `span`.
pub fn uav_camera(mount: &CameraMount, position: [f64; 3], heading: f64, span: f64) -> Camera {
    let (tilt, psi) = (mount.tilt_down_deg.to_radians(), heading);
    let forward = Vec3::new(
        (psi.cos() * tilt.cos()) as f32,
        (psi.sin() * tilt.cos()) as f32,
        -tilt.sin() as f32,
    );
    let flat_forward = Vec3::new(psi.cos() as f32, psi.sin() as f32, 0.0);
    let left = Vec3::new(-psi.sin() as f32, psi.cos() as f32, 0.0);
    let body = Vec3::new(position[0] as f32, position[1] as f32, position[2] as f32);
    let centre = body
        + flat_forward * (mount.offset[0] as f32 + LENS_AHEAD_SPANS * span as f32)
        + left * mount.offset[1] as f32
        + Vec3::Z * mount.offset[2] as f32;
    let intrinsics = Intrinsics::from_fov(mount.width, mount.height, mount.hfov_deg as f32);
    Camera::look_at(centre, centre + forward, Vec3::Z, intrinsics)
        .expect("the tilt is within ±89°, so forward is never parallel to up")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn looks_along_the_heading_and_down_by_the_tilt() {
        let mount = CameraMount::default();
        let cam = uav_camera(&mount, [1.0, 2.0, 30.0], std::f64::consts::FRAC_PI_2, 0.0);
        // Heading north: a point 10 m north and 10 tan(15°) below projects to the image centre.
        let drop = 10.0 * mount.tilt_down_deg.to_radians().tan() as f32;
        let p = cam.to_camera(Vec3::new(1.0, 12.0, 30.0 - drop));
        let (u, v) = cam.project(p);
        assert!(
            (u - 128.0).abs() < 1e-3 && (v - 72.0).abs() < 1e-3,
            "{u} {v}"
        );
        // East is on the right when facing north.
        let (ue, _) = cam.project(cam.to_camera(Vec3::new(5.0, 12.0, 30.0 - drop)));
        assert!(ue > 128.0);
        assert!((cam.fx - 128.0).abs() < 1e-3, "90° over 256 px");
    }

    #[test]
    fn the_lens_is_ahead_of_the_body() {
        let cam = uav_camera(&CameraMount::default(), [0.0; 3], 0.0, 0.5);
        assert!((cam.centre() - Vec3::new(0.3, 0.0, 0.0)).length() < 1e-5);
    }
}
