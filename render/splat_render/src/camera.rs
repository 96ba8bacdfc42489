//! A pinhole camera: COLMAP camera-from-world pose + intrinsics, in f32 for rendering.

use glam::{Mat3, Mat4, Vec3};

/// Pinhole intrinsics in pixels (COLMAP pixel convention) and the image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    /// Square pixels, centred principal point, horizontal field of view `fov_deg` (AirSim's default is 90°).
    pub fn from_fov(width: u32, height: u32, fov_deg: f32) -> Self {
        let f = 0.5 * width as f32 / (0.5 * fov_deg.to_radians()).tan();
        Self {
            fx: f,
            fy: f,
            cx: width as f32 / 2.0,
            cy: height as f32 / 2.0,
            width,
            height,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Rotation world -> camera (OpenCV axes).
    pub rot_cw: Mat3,
    /// Translation of camera-from-world: `x_cam = rot_cw · x_world + t_cw`.
    pub t_cw: Vec3,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// From a COLMAP image and its camera's pinhole part, resized to `width` x `height` (distortion is ignored: the
    /// images are expected undistorted).
    pub fn from_colmap(
        image: &sparse_model::Image,
        camera: &sparse_model::Camera,
        width: u32,
        height: u32,
    ) -> Self {
        let pin = camera.pinhole().scaled_to(width, height);
        let pose = image.cam_from_world;
        Self {
            rot_cw: pose.rotation_matrix().as_mat3(),
            t_cw: pose.translation.as_vec3(),
            fx: pin.fx as f32,
            fy: pin.fy as f32,
            cx: pin.cx as f32,
            cy: pin.cy as f32,
            width,
            height,
        }
    }

    /// The 4x4 camera-from-world matrix (OpenCV axes), `x_cam = V · (x_world, 1)`. This is what the GPU passes call
    /// `view`; it is **not** an OpenGL view matrix (which looks down −z with y up).
    pub fn view_matrix(&self) -> Mat4 {
        Mat4::from_cols(
            self.rot_cw.x_axis.extend(0.0),
            self.rot_cw.y_axis.extend(0.0),
            self.rot_cw.z_axis.extend(0.0),
            self.t_cw.extend(1.0),
        )
    }

    /// wgpu clip space of a camera-frame point, reversed-Z with an infinite far plane: `x_ndc` −1..1 left to right
    /// over the image's pixel edges, `y_ndc` +1 at the top row, `z_ndc = near / z` (1 at the near plane, → 0 far
    /// away). Depth tests use `Greater`.
    pub fn clip_from_camera(&self, p: Vec3, near: f32) -> glam::Vec4 {
        let u = self.fx * p.x + self.cx * p.z; // pixel x times z
        let v = self.fy * p.y + self.cy * p.z;
        glam::Vec4::new(
            2.0 * u / self.width as f32 - p.z,
            p.z - 2.0 * v / self.height as f32,
            near,
            p.z,
        )
    }

    /// Check the image size (1 to `max_side` pixels per side, at most `max_pixels` pixels) and then
    /// [`Camera::validate`] (`index` names the camera): the checks both render paths make before any work.
    pub fn check(
        &self,
        index: usize,
        max_side: u32,
        max_pixels: u64,
    ) -> Result<(), crate::RenderError> {
        if self.width == 0
            || self.height == 0
            || self.width > max_side
            || self.height > max_side
            || self.width as u64 * self.height as u64 > max_pixels
        {
            return Err(crate::RenderError::BadCameraSize {
                index,
                width: self.width,
                height: self.height,
                max: max_side,
            });
        }
        self.validate(index)
    }

    /// Check that intrinsics and pose are finite and the focal lengths positive (`index` names the camera).
    pub fn validate(&self, index: usize) -> Result<(), crate::RenderError> {
        let bad = |field| Err(crate::RenderError::BadCamera { index, field });
        if !(self.fx.is_finite() && self.fx > 0.0) {
            return bad("fx");
        }
        if !(self.fy.is_finite() && self.fy > 0.0) {
            return bad("fy");
        }
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return bad("cx/cy");
        }
        if !self.rot_cw.is_finite() || (self.rot_cw.determinant() - 1.0).abs() > 1e-3 {
            return bad("rotation");
        }
        if !self.t_cw.is_finite() {
            return bad("translation");
        }
        Ok(())
    }

    /// A camera at `centre` looking at `target`, with `up` (scene frame, e.g. +z) pointing up in the image.
    /// Returns None when the viewing direction is zero or parallel to `up`.
    pub fn look_at(centre: Vec3, target: Vec3, up: Vec3, intrinsics: Intrinsics) -> Option<Self> {
        let z = (target - centre).try_normalize()?;
        let x = z.cross(up).try_normalize()?; // image right
        let y = z.cross(x); // image down
        let rot_cw = Mat3::from_cols(x, y, z).transpose();
        Some(Self {
            rot_cw,
            t_cw: -(rot_cw * centre),
            fx: intrinsics.fx,
            fy: intrinsics.fy,
            cx: intrinsics.cx,
            cy: intrinsics.cy,
            width: intrinsics.width,
            height: intrinsics.height,
        })
    }

    /// Camera centre in the world: `−Rᵀ t`.
    pub fn centre(&self) -> Vec3 {
        -(self.rot_cw.transpose() * self.t_cw)
    }

    pub fn to_camera(&self, world: Vec3) -> Vec3 {
        self.rot_cw * world + self.t_cw
    }

    /// Pixel coordinates (COLMAP convention) of a camera-frame point in front of the camera.
    pub fn project(&self, p: Vec3) -> (f32, f32) {
        (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// The unit direction, in the world, of the ray through pixel coordinates `(u, v)` (the inverse of
    /// [`Camera::project`]; pixel `i`'s centre is `i + 0.5`).
    pub fn ray(&self, u: f32, v: f32) -> Vec3 {
        let cam = Vec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0).normalize();
        self.rot_cw.transpose() * cam
    }
}
