//! The renderer behind `simGetImages`: the site's splats (or, in the open world, a ground plane) with every other
//! vehicle and disturbance as a small mesh, through `splat_render` on any wgpu adapter (lavapipe included).

use std::sync::Mutex;

use glam::{DVec3, Vec3};
use splat_render::{
    Camera, GpuContext, GpuScene, Intrinsics, MeshScene, RenderSettings, SplatRenderer,
    TriangleMesh,
};

use crate::images::{CameraShot, ImageSource, Shot};

pub struct SplatImages {
    ctx: GpuContext,
    state: Mutex<(SplatRenderer, GpuScene)>,
    /// Static meshes drawn every time (the open world's ground).
    fixed: Vec<TriangleMesh>,
    sky: Vec3,
}

impl SplatImages {
    /// `splats`: the site's; None for the open world (a ground plane at `ground_z`).
    pub fn new(splats: Option<&gaussians::Gaussians>, ground_z: f32) -> Result<Self, String> {
        let ctx = GpuContext::new().map_err(|e| e.to_string())?;
        let renderer = SplatRenderer::new(&ctx);
        let mut fixed = Vec::new();
        let scene = match splats {
            Some(g) => renderer.upload(g),
            None => {
                fixed.push(TriangleMesh::cuboid(
                    Vec3::new(-500.0, -500.0, ground_z - 1.0),
                    Vec3::new(500.0, 500.0, ground_z),
                    Vec3::new(0.45, 0.55, 0.4),
                ));
                renderer.upload(&gaussians::Gaussians::placeholder(Vec3::new(
                    0.0, 0.0, -1e4,
                )))
            }
        }
        .map_err(|e| e.to_string())?;
        Ok(Self {
            ctx,
            state: Mutex::new((renderer, scene)),
            fixed,
            sky: Vec3::new(0.55, 0.7, 0.9),
        })
    }

    pub fn adapter(&self) -> String {
        self.ctx.adapter_description()
    }
}

impl ImageSource for SplatImages {
    fn render(&self, shot: &CameraShot) -> Result<Shot, String> {
        let f = |v: DVec3| v.as_vec3();
        let fwd = shot.attitude * DVec3::X;
        let up = shot.attitude * DVec3::Z;
        let intr = Intrinsics::from_fov(shot.width, shot.height, shot.fov_deg as f32);
        let cam = Camera::look_at(f(shot.position), f(shot.position + fwd), f(up), intr)
            .ok_or("the camera attitude is degenerate")?;
        let mut meshes = self.fixed.clone();
        for &(c, r, id) in &shot.bodies {
            let colour = if id > 200 {
                Vec3::new(0.9, 0.15, 0.1)
            } else {
                Vec3::new(0.15, 0.2, 0.25)
            };
            meshes.push(TriangleMesh::octahedron(f(c), r as f32 * 1.5, colour));
        }
        let scene_meshes = MeshScene::new(&self.ctx, &meshes);
        let settings = RenderSettings {
            background: self.sky,
            ..Default::default()
        };
        let frame = {
            let mut st = self.state.lock().unwrap_or_else(|e| e.into_inner());
            let (renderer, scene) = &mut *st;
            renderer
                .render(scene, &[cam], &settings, Some(&scene_meshes))
                .map_err(|e| e.to_string())?
                .remove(0)
        };
        let rgb: Vec<[u8; 3]> = frame.rgb8().chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        // Segmentation: the body whose sphere a pixel's ray meets before the rendered surface.
        let (w, h) = (shot.width as usize, shot.height as usize);
        let mut seg = vec![0u8; w * h];
        let world_from_cam = cam.rot_cw.transpose();
        for (k, s) in seg.iter_mut().enumerate() {
            let (i, j) = ((k % w) as f32 + 0.5, (k / w) as f32 + 0.5);
            let ray_cam = Vec3::new((i - cam.cx) / cam.fx, (j - cam.cy) / cam.fy, 1.0);
            let z_surface = if frame.depth[k] > 0.0 {
                frame.depth[k]
            } else {
                f32::INFINITY
            };
            let d = (world_from_cam * ray_cam).normalize();
            let o = cam.centre();
            let mut best = z_surface * ray_cam.length();
            for &(c, r, id) in &shot.bodies {
                let oc = o - f(c);
                let b = oc.dot(d);
                let disc = b * b - (oc.length_squared() - (r as f32 * 1.5).powi(2));
                if disc >= 0.0 {
                    let tt = -b - disc.sqrt();
                    if tt > 0.0 && tt < best {
                        best = tt;
                        *s = id;
                    }
                }
            }
        }
        Ok(Shot {
            rgb,
            depth_planar: frame.depth,
            segmentation: seg,
        })
    }
}
