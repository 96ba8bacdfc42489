//! The mesh layer on the CPU: what the GPU's mesh pass (`shaders/mesh.wgsl`) draws, a shaded colour and the
//! camera z of the nearest triangle at each pixel centre. Triangles are clipped at the near plane, interpolated
//! perspective-correctly, depth-tested nearest-wins and shaded by the same head light ([`MESH_AMBIENT`]). Pixels on
//! a shared edge are claimed by either triangle (the GPU's top-left rule may pick the other one: they differ
//! there only).

use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::mesh::TriangleMesh;
use crate::types::{MESH_AMBIENT, MeshSample};

/// A vertex in camera space with its world position (for shading).
#[derive(Debug, Clone, Copy)]
struct Vertex {
    cam: Vec3,
    world: Vec3,
}

/// The mesh layer of `cam` (row-major, one sample per pixel), or None when no triangle is in view.
pub fn mesh_layer(
    cam: &Camera,
    meshes: &[TriangleMesh],
    near: f32,
) -> Option<Vec<Option<MeshSample>>> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut layer: Vec<Option<MeshSample>> = vec![None; w * h];
    let centre = cam.centre();
    let mut drawn = false;
    for mesh in meshes {
        for v in mesh.vertices().chunks_exact(3) {
            let normal = Vec3::from_array(v[0].normal);
            let colour = Vec3::from_array(v[0].colour);
            let tri = [0, 1, 2].map(|k| {
                let world = Vec3::from_array(v[k].position);
                Vertex {
                    cam: cam.to_camera(world),
                    world,
                }
            });
            for t in clip_near(tri, near) {
                drawn |= draw(&mut layer, cam, &t, normal, colour, centre);
            }
        }
    }
    drawn.then_some(layer)
}

/// The part of a triangle in front of the plane `z = near`, as 0, 1 or 2 triangles.
fn clip_near(tri: [Vertex; 3], near: f32) -> Vec<[Vertex; 3]> {
    let inside = tri.map(|v| v.cam.z >= near);
    if inside.iter().all(|&i| i) {
        return vec![tri];
    }
    let mut poly: Vec<Vertex> = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        if inside[k] {
            poly.push(a);
        }
        if inside[k] != inside[(k + 1) % 3] {
            let s = (near - a.cam.z) / (b.cam.z - a.cam.z);
            poly.push(Vertex {
                cam: a.cam.lerp(b.cam, s),
                world: a.world.lerp(b.world, s),
            });
        }
    }
    (1..poly.len().saturating_sub(1))
        .map(|k| [poly[0], poly[k], poly[k + 1]])
        .collect()
}

/// Rasterise one triangle (all vertices in front of the near plane) into `layer`; true when a pixel was covered.
fn draw(
    layer: &mut [Option<MeshSample>],
    cam: &Camera,
    tri: &[Vertex; 3],
    normal: Vec3,
    colour: Vec3,
    centre: Vec3,
) -> bool {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let s = tri.map(|v| {
        let (u, v) = cam.project(v.cam);
        Vec2::new(u, v)
    });
    let area = edge(s[0], s[1], s[2]);
    if !area.is_finite() || area.abs() < 1e-12 {
        return false;
    }
    let lo = s[0].min(s[1]).min(s[2]);
    let hi = s[0].max(s[1]).max(s[2]);
    let x0 = (lo.x - 0.5).ceil().max(0.0);
    let y0 = (lo.y - 0.5).ceil().max(0.0);
    let x1 = (hi.x - 0.5).floor().min(w as f32 - 1.0);
    let y1 = (hi.y - 0.5).floor().min(h as f32 - 1.0);
    if x1 < x0 || y1 < y0 {
        return false;
    }
    let inv_z = tri.map(|v| 1.0 / v.cam.z);
    let mut covered = false;
    for py in y0 as usize..=y1 as usize {
        for px in x0 as usize..=x1 as usize {
            let p = Vec2::new(px as f32 + 0.5, py as f32 + 0.5);
            let l = [
                edge(s[1], s[2], p) / area,
                edge(s[2], s[0], p) / area,
                edge(s[0], s[1], p) / area,
            ];
            if l.iter().any(|&x| x < 0.0) {
                continue;
            }
            // Perspective-correct: 1/z and world/z are linear in the image.
            let iz = l[0] * inv_z[0] + l[1] * inv_z[1] + l[2] * inv_z[2];
            let z = 1.0 / iz;
            let k = py * w + px;
            if layer[k].is_some_and(|m| m.z <= z) {
                continue;
            }
            let world = (tri[0].world * (l[0] * inv_z[0])
                + tri[1].world * (l[1] * inv_z[1])
                + tri[2].world * (l[2] * inv_z[2]))
                * z;
            let ray = (world - centre).normalize_or_zero();
            let shade = MESH_AMBIENT + (1.0 - MESH_AMBIENT) * normal.dot(ray).abs();
            layer[k] = Some(MeshSample {
                colour: colour * shade,
                z,
            });
            covered = true;
        }
    }
    covered
}

/// Twice the signed area of `(a, b, p)`.
fn edge(a: Vec2, b: Vec2, p: Vec2) -> f32 {
    (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;

    fn camera() -> Camera {
        Camera::look_at(
            Vec3::new(0.0, -10.0, 0.0),
            Vec3::ZERO,
            Vec3::Z,
            Intrinsics::from_fov(64, 48, 60.0),
        )
        .unwrap()
    }

    #[test]
    fn a_box_in_front_covers_its_projection_at_its_depth() {
        let cam = camera();
        let mesh = TriangleMesh::cuboid(Vec3::splat(-1.0), Vec3::splat(1.0), Vec3::ONE);
        let layer = mesh_layer(&cam, &[mesh], 0.01).expect("in view");
        let centre = layer[24 * 64 + 32].expect("the centre pixel sees the box");
        // The face at y = -1 is 9 m in front of the camera and faces it: full shade.
        assert!((centre.z - 9.0).abs() < 1e-4, "z {}", centre.z);
        assert!((centre.colour - Vec3::ONE).abs().max_element() < 1e-3);
        // The box spans ±1 m at 9 m: ±f/9 pixels around the centre.
        let half = cam.fx / 9.0;
        let row: Vec<bool> = (0..64).map(|i| layer[24 * 64 + i].is_some()).collect();
        let width = row.iter().filter(|&&c| c).count() as f32;
        assert!(
            (width - 2.0 * half).abs() <= 1.0,
            "{width} vs {}",
            2.0 * half
        );
        assert!(layer[0].is_none());
    }

    #[test]
    fn triangles_behind_the_camera_are_clipped_not_mirrored() {
        let cam = camera();
        // A box around the camera centre: only the parts in front are drawn, at z >= near.
        let mesh = TriangleMesh::cuboid(
            Vec3::new(-2.0, -12.0, -2.0),
            Vec3::new(2.0, -8.0, 2.0),
            Vec3::ONE,
        );
        let layer = mesh_layer(&cam, &[mesh], 0.5).expect("in view");
        assert!(layer.iter().flatten().all(|m| m.z >= 0.5 - 1e-4));
        // Looking at the box's far face (y = -8, 2 m ahead) from inside: every pixel sees it.
        assert!(layer.iter().all(|m| m.is_some()));
        let none_behind = TriangleMesh::cuboid(
            Vec3::new(-1.0, -20.0, -1.0),
            Vec3::new(1.0, -18.0, 1.0),
            Vec3::ONE,
        );
        assert!(mesh_layer(&cam, &[none_behind], 0.01).is_none());
    }
}
