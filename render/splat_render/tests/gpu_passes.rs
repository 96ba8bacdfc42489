//! Each forward GPU pass against its CPU reference (gsplat's `_torch_impl` pattern), on a random scene seen by a
//! batch of three cameras of different sizes: `project` against the reference projection (float tolerance), then
//! every later pass against the CPU version of that pass fed the GPU's own input (compaction and depth sort, tile
//! counts and their prefix sum, the tile-sorted intersection list and tile ranges: exact; rasterisation: float
//! tolerance). A failure names the pass that broke instead of a frame that differs.

mod common;

use common::*;
use glam::{Vec2, Vec3};
use splat_render::forward::inspect::BatchPasses;
use splat_render::gpu_types::ProjectedGpu;
use splat_render::reference::{self, Projected};
use splat_render::types::{splat_tile_rect, tiles};
use splat_render::{Camera, RenderSettings, SplatRenderer};

struct Fixture {
    g: gaussians::Gaussians,
    cams: Vec<Camera>,
    s: RenderSettings,
    passes: BatchPasses,
}

fn fixture() -> Fixture {
    let ctx = gpu();
    let mut r = SplatRenderer::new(&ctx);
    let g = random_scene(1200, 2, 21);
    let cams: Vec<Camera> = [(96u32, 64u32), (50, 70), (33, 17)]
        .iter()
        .enumerate()
        .map(|(i, &(w, h))| {
            let a = 0.7 + i as f32 * 2.1;
            look_at(
                Vec3::new(3.2 * a.cos(), 3.2 * a.sin(), 0.8),
                Vec3::ZERO,
                w,
                h,
                0.8 * w.max(h) as f32,
            )
        })
        .collect();
    let s = RenderSettings {
        background: Vec3::new(0.1, 0.2, 0.3),
        ..Default::default()
    };
    let scene = r.upload(&g).unwrap();
    let passes = r.inspect(&scene, &cams, &s).unwrap();
    Fixture { g, cams, s, passes }
}

fn visible(p: &ProjectedGpu) -> bool {
    p.conic_radius[3] > 0.0
}

fn rect(p: &ProjectedGpu, cam: &Camera) -> [u32; 4] {
    let xy = Vec2::new(p.xy_depth_opacity[0], p.xy_depth_opacity[1]);
    let conic = Vec3::from_slice(&p.conic_radius[..3]);
    let opacity = p.xy_depth_opacity[3];
    splat_tile_rect(
        xy,
        p.conic_radius[3],
        conic,
        opacity,
        tiles(cam.width, cam.height),
    )
}

fn first_tiles(cams: &[Camera]) -> Vec<u32> {
    cams.iter()
        .scan(0, |acc, c| {
            let at = *acc;
            let (x, y) = tiles(c.width, c.height);
            *acc += x * y;
            Some(at)
        })
        .collect()
}

#[test]
fn each_forward_pass_matches_its_cpu_reference() {
    let f = fixture();
    let n = f.g.len();
    let p = &f.passes;
    assert_eq!(p.projected.len(), n * f.cams.len());

    // project: every (camera, splat) pair against the reference projection.
    let mut disagree = 0;
    for (c, cam) in f.cams.iter().enumerate() {
        for i in 0..n {
            let gpu = &p.projected[c * n + i];
            match (visible(gpu), reference::project(&f.g, i, cam, &f.s)) {
                (true, Some(cpu)) => {
                    let [x, y, z, o] = gpu.xy_depth_opacity;
                    let what = format!("project: camera {c} splat {i}");
                    assert!(
                        (Vec2::new(x, y) - cpu.mean2d).length() < 2e-3,
                        "{what} mean2d"
                    );
                    assert!((z - cpu.depth).abs() <= 1e-5 * cpu.depth, "{what} depth");
                    assert!((o - cpu.opacity).abs() < 1e-5, "{what} opacity");
                    let conic = Vec3::from_slice(&gpu.conic_radius[..3]);
                    let scale = cpu.conic.abs().max_element();
                    assert!(
                        (conic - cpu.conic).abs().max_element() <= 2e-3 * scale,
                        "{what} conic"
                    );
                    assert!(
                        (gpu.conic_radius[3] - cpu.radius).abs() <= 1.0,
                        "{what} radius"
                    );
                    let colour = Vec3::from_slice(&gpu.colour[..3]);
                    assert!(
                        (colour - cpu.colour).abs().max_element() < 1e-4,
                        "{what} colour"
                    );
                }
                (false, None) => {}
                // A pair on a culling boundary may fall either way in f32.
                _ => disagree += 1,
            }
        }
    }
    assert!(
        disagree <= 3,
        "project: {disagree} pairs culled on one side only"
    );

    // Compaction + depth sort: the visible pairs, keyed by their depth bits, in (depth, pair) order.
    let mut expected: Vec<(u32, u32)> = p
        .projected
        .iter()
        .enumerate()
        .filter(|(_, q)| visible(q))
        .map(|(pair, q)| (q.xy_depth_opacity[2].to_bits(), pair as u32))
        .collect();
    expected.sort();
    assert!(!expected.is_empty());
    assert_eq!(p.depth_sorted, expected, "compaction and depth sort");

    // count_tiles + exclusive scan.
    let cam_of = |pair: u32| (pair as usize / n, &f.cams[pair as usize / n]);
    let counts: Vec<u32> = expected
        .iter()
        .map(|&(_, pair)| {
            let r = rect(&p.projected[pair as usize], cam_of(pair).1);
            (r[2] - r[0]) * (r[3] - r[1])
        })
        .collect();
    assert_eq!(p.tile_counts, counts, "count_tiles");
    let offsets: Vec<u32> = counts
        .iter()
        .scan(0, |acc, k| {
            let at = *acc;
            *acc += k;
            Some(at)
        })
        .collect();
    assert_eq!(p.tile_offsets, offsets, "exclusive prefix sum");

    // emit_intersections + stable tile sort: each pair's tiles row by row, in depth order, grouped by batch tile.
    let first = first_tiles(&f.cams);
    let mut isects: Vec<(u32, u32)> = Vec::new();
    for &(_, pair) in &expected {
        let (c, cam) = cam_of(pair);
        let r = rect(&p.projected[pair as usize], cam);
        let tiles_x = tiles(cam.width, cam.height).0;
        for ty in r[1]..r[3] {
            for tx in r[0]..r[2] {
                isects.push((first[c] + ty * tiles_x + tx, pair));
            }
        }
    }
    isects.sort_by_key(|&(tile, _)| tile);
    assert_eq!(p.intersections, isects, "emit_intersections and tile sort");

    // tile_ranges.
    let total_tiles: u32 = f
        .cams
        .iter()
        .map(|c| tiles(c.width, c.height).0 * tiles(c.width, c.height).1)
        .sum();
    let mut ranges = vec![[0u32; 2]; total_tiles as usize];
    for (k, &(tile, _)) in isects.iter().enumerate() {
        let r = &mut ranges[tile as usize];
        if r[1] == 0 {
            r[0] = k as u32;
        }
        r[1] = k as u32 + 1;
    }
    assert_eq!(p.ranges, ranges, "tile_ranges");
}

#[test]
fn rasterize_matches_the_reference_blend_of_the_gpu_projection() {
    let f = fixture();
    let n = f.g.len();
    let p = &f.passes;
    for (c, cam) in f.cams.iter().enumerate() {
        // This camera's visible pairs in the GPU's depth order, as the reference blends them.
        let splats: Vec<Projected> = p
            .depth_sorted
            .iter()
            .filter(|&&(_, pair)| pair as usize / n == c)
            .map(|&(_, pair)| {
                let q = &p.projected[pair as usize];
                Projected {
                    index: pair as usize % n,
                    mean2d: Vec2::new(q.xy_depth_opacity[0], q.xy_depth_opacity[1]),
                    conic: Vec3::from_slice(&q.conic_radius[..3]),
                    radius: q.conic_radius[3],
                    depth: q.xy_depth_opacity[2],
                    colour: Vec3::from_slice(&q.colour[..3]),
                    opacity: q.xy_depth_opacity[3],
                }
            })
            .collect();
        let cpu = reference::rasterize(&splats, cam.width, cam.height, &f.s, None);
        let gpu = &p.frames[c];
        let worst = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
                .fold(0.0f32, f32::max)
        };
        let rgb = |fr: &splat_render::Frame| -> Vec<f32> {
            fr.rgb.iter().flat_map(|v| v.to_array()).collect()
        };
        assert!(
            worst(&rgb(gpu), &rgb(&cpu)) < 1e-4,
            "rasterize rgb, camera {c}"
        );
        assert!(
            worst(&gpu.alpha, &cpu.alpha) < 1e-4,
            "rasterize alpha, camera {c}"
        );
        assert!(
            worst(&gpu.depth, &cpu.depth) < 1e-4,
            "rasterize depth, camera {c}"
        );
        let median_off = gpu
            .depth_median
            .iter()
            .zip(&cpu.depth_median)
            .filter(|(a, b)| a != b)
            .count();
        // The median's ½ crossing may flip at a rounding boundary.
        assert!(
            median_off * 200 <= gpu.depth_median.len(),
            "rasterize median depth, camera {c}: {median_off} pixels differ"
        );
    }
}
