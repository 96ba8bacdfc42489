//! The collision mesh (`bench mesh`).

use anyhow::{Context, Result};

use super::args::Args;

/// Ray casts against a site's collision mesh: `rays` random rays (origins uniform in the mesh's bounds grown by
/// 10 %, directions uniform on the sphere, seed 0) on `threads` threads, after building the BVH.
pub(super) fn bench_mesh(a: &Args) -> Result<()> {
    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;

    let path = ["collision.ply", "collision.obj"]
        .iter()
        .map(|n| a.site.join(n))
        .find(|p| p.is_file())
        .with_context(|| {
            format!(
                "{} has no collision mesh: run `make demo` (or `swarmtwin mesh SITE`), or pass --site",
                a.site.display()
            )
        })?;
    let (vertices, triangles) = site::SiteMesh::load(&path)?.triangles();
    let t = std::time::Instant::now();
    let mesh = site::SiteMesh::from_triangles(vertices, triangles, "collision")?;
    let build_seconds = t.elapsed().as_secs_f64();
    let (lo, hi) = mesh.bounds();
    let (lo, hi) = (lo - (hi - lo) * 0.05, hi + (hi - lo) * 0.05);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let rays: Vec<(glam::Vec3, glam::Vec3)> = (0..a.rays)
        .map(|_| {
            let o = glam::Vec3::new(
                rng.random_range(lo.x..=hi.x),
                rng.random_range(lo.y..=hi.y),
                rng.random_range(lo.z..=hi.z),
            );
            let z: f32 = rng.random_range(-1.0..=1.0);
            let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
            let r = (1.0 - z * z).max(0.0).sqrt();
            (o, glam::Vec3::new(r * phi.cos(), r * phi.sin(), z))
        })
        .collect();
    let max_dist = (hi - lo).length();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.max(1))
        .build()?;
    // Median of 3 runs each: distances only (range sensors), and with the surface normal.
    let time = |f: &dyn Fn() -> usize| {
        let mut runs: Vec<(f64, usize)> = (0..3)
            .map(|_| {
                let t = std::time::Instant::now();
                let hits = f();
                (t.elapsed().as_secs_f64(), hits)
            })
            .collect();
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        runs[1]
    };
    let (best, hits) = time(&|| {
        pool.install(|| mesh.hit_distances(&rays, max_dist))
            .par_iter()
            .filter(|h| h.is_some())
            .count()
    });
    let (with_normals, _) = time(&|| {
        pool.install(|| mesh.first_hits(&rays, max_dist))
            .par_iter()
            .filter(|h| h.is_some())
            .count()
    });
    let report: serde_json::Value = std::fs::read_to_string(a.site.join("mesh.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let row = serde_json::json!({
        "bench": "mesh",
        "mesh": path.display().to_string(),
        "triangles": mesh.num_triangles(),
        "rays": a.rays,
        "threads": a.threads,
        "hit_share": hits as f64 / a.rays.max(1) as f64,
        "rays_per_second": a.rays as f64 / best,
        "rays_per_second_with_normals": a.rays as f64 / with_normals,
        "build_seconds": build_seconds,
        "mesh_stage_seconds": report.get("seconds"),
    });
    if a.json {
        println!("{row}");
    } else {
        println!(
            "{} triangles: {:.2} M rays/s on {} threads ({:.0} % hit), BVH built in {:.3} s",
            mesh.num_triangles(),
            a.rays as f64 / best / 1e6,
            a.threads,
            100.0 * hits as f64 / a.rays.max(1) as f64,
            build_seconds
        );
    }
    Ok(())
}
