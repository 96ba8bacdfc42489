//! The renderer behind `simGetImages`: the site's splats (or, in the open world, a ground plane) with every other
//! vehicle and disturbance as a small mesh, through `splat_render` on the path `renderer` resolves to (the wgpu
//! passes on a GPU, the native CPU renderer on a CPU adapter or without one).

use std::sync::Mutex;

use glam::{DVec3, Vec3};
use splat_render::{Camera, Intrinsics, RenderSettings, RendererKind, SceneRenderer, TriangleMesh};

use crate::images::{CameraShot, ImageSource, Shot};

pub struct SplatImages {
    /// The scene, with the static meshes drawn every time (the open world's ground).
    state: Mutex<SceneRenderer>,
    description: String,
    sky: Vec3,
}

impl SplatImages {
    /// `splats`: the site's; None for the open world (a ground plane at `ground_z`).
    pub fn new(
        splats: Option<&gaussians::Gaussians>,
        ground_z: f32,
        renderer: RendererKind,
    ) -> Result<Self, String> {
        let placeholder;
        let (g, fixed) = match splats {
            Some(g) => (g, Vec::new()),
            None => {
                placeholder = gaussians::Gaussians::placeholder(Vec3::new(0.0, 0.0, -1e4));
                let ground = TriangleMesh::cuboid(
                    Vec3::new(-500.0, -500.0, ground_z - 1.0),
                    Vec3::new(500.0, 500.0, ground_z),
                    Vec3::new(0.45, 0.55, 0.4),
                );
                (&placeholder, vec![ground])
            }
        };
        let scene = SceneRenderer::new(renderer, g, fixed).map_err(|e| e.to_string())?;
        Ok(Self {
            description: scene.description().to_string(),
            state: Mutex::new(scene),
            sky: Vec3::new(0.55, 0.7, 0.9),
        })
    }

    /// Which path renders and why (the adapter on the GPU path).
    pub fn adapter(&self) -> String {
        self.description.clone()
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
        let mut meshes = Vec::new();
        for &(c, r, id) in &shot.bodies {
            let colour = if id > 200 {
                Vec3::new(0.9, 0.15, 0.1)
            } else {
                Vec3::new(0.15, 0.2, 0.25)
            };
            meshes.push(TriangleMesh::octahedron(f(c), r as f32 * 1.5, colour));
        }
        let settings = RenderSettings {
            background: self.sky,
            ..Default::default()
        };
        let frame = {
            let mut scene = self.state.lock().unwrap_or_else(|e| e.into_inner());
            scene
                .render(&[cam], &settings, &meshes)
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
