//! What the other aircraft look like: small flat-shaded meshes, all one colour (friend or foe is not in the
//! colour). A quadrotor is a hub and four rotor pads on the diagonals; a fixed-wing is a fuselage along the
//! heading and a wing across it.

use glam::{Mat3, Vec3};
use splat_render::TriangleMesh;
use swarm::perception::Body;

/// A box of half-extents `half` (body axes: forward, left, up) at `centre`, yawed by `heading`.
fn oriented_box(centre: Vec3, half: Vec3, heading: f32, colour: Vec3) -> TriangleMesh {
    let mut m = TriangleMesh::cuboid(-half, half, colour);
    let r = Mat3::from_rotation_z(heading);
    for p in &mut m.positions {
        *p = centre + r * *p;
    }
    m
}

fn merge(parts: Vec<TriangleMesh>, colour: Vec3) -> TriangleMesh {
    let mut out = TriangleMesh {
        positions: Vec::new(),
        triangles: Vec::new(),
        colour,
    };
    for p in parts {
        let base = out.positions.len() as u32;
        out.positions.extend(p.positions);
        out.triangles
            .extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    out
}

/// The mesh of one aircraft of tip-to-tip `span` (metres).
pub fn body_mesh(b: &Body, span: f64, colour: [f32; 3]) -> TriangleMesh {
    let c = Vec3::new(
        b.position[0] as f32,
        b.position[1] as f32,
        b.position[2] as f32,
    );
    let (s, psi, colour) = (span as f32, b.heading as f32, Vec3::from_array(colour));
    let parts = if b.fixed_wing {
        vec![
            oriented_box(c, Vec3::new(0.5 * s, 0.06 * s, 0.06 * s), psi, colour),
            oriented_box(c, Vec3::new(0.1 * s, 0.5 * s, 0.02 * s), psi, colour),
        ]
    } else {
        let arm = 0.35 * s;
        let mut v = vec![oriented_box(c, Vec3::splat(0.12 * s), psi, colour)];
        for (dx, dy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let r = Mat3::from_rotation_z(psi);
            let at = c + r * Vec3::new(dx * arm / 2f32.sqrt(), dy * arm / 2f32.sqrt(), 0.0);
            v.push(oriented_box(
                at,
                Vec3::new(0.15 * s, 0.15 * s, 0.02 * s),
                psi,
                colour,
            ));
        }
        v
    };
    merge(parts, colour)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bodies_have_their_span() {
        for fixed_wing in [false, true] {
            let b = Body {
                position: [10.0, 0.0, 5.0],
                heading: 0.3,
                fixed_wing,
            };
            let m = body_mesh(&b, 0.5, [0.1; 3]);
            let centre = Vec3::new(10.0, 0.0, 5.0);
            let reach = m
                .positions
                .iter()
                .map(|p| (*p - centre).truncate().length())
                .fold(0.0f32, f32::max);
            assert!(reach > 0.2 && reach < 0.4, "{fixed_wing}: {reach}");
            assert!(
                m.triangles
                    .iter()
                    .flatten()
                    .all(|&i| (i as usize) < m.positions.len())
            );
        }
    }
}
