//! The renderers (`bench render`).

use anyhow::{Result, bail};

use super::args::Args;

pub(super) fn bench_render(a: &Args) -> Result<()> {
    let site_splats = site::splats_file(&a.site).unwrap_or_else(|| a.site.join("splats.ply"));
    let site = if site_splats.is_file() {
        Some(gaussians::read_ply(&site_splats)?)
    } else {
        eprintln!(
            "bench render: no {} (run `make demo` or pass --site) - the site rows are skipped",
            site_splats.display()
        );
        None
    };
    for &renderer in &a.renderers {
        for &n in &a.splats {
            for res in &a.resolutions {
                let Some((w, h)) = res
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
                else {
                    bail!("--resolutions takes WxH values such as 640x480, not {res:?}");
                };
                let cameras = if (w, h) == (256, 144) {
                    a.cameras.max(1)
                } else {
                    1
                };
                let b =
                    splat_render::bench::bench_render(renderer, n, w, h, cameras, a.min_seconds)?;
                print_render_row(&b, a.json)?;
            }
        }
        // The demo site's trained splats seen by a 20-UAV swarm's cameras (what camera perception renders each
        // tick).
        if let Some(g) = &site {
            let cams = splat_render::bench::site_cameras(g, a.cameras.max(1), 256, 144);
            let label = site_splats.display().to_string();
            let b = splat_render::bench::bench_scene(renderer, &label, g, &cams, a.min_seconds)?;
            print_render_row(&b, a.json)?;
        }
    }
    Ok(())
}

pub(super) fn print_render_row(b: &splat_render::bench::RenderBench, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(b)?);
    } else {
        let work = b.work.map_or(String::new(), |w| {
            let frames = b.cameras.max(1) as f64;
            format!(
                "  [{:.2} M blends/frame, {:.2} M lane-rows/frame]",
                w.blends as f64 / frames / 1e6,
                w.rows as f64 * 16.0 / frames / 1e6
            )
        });
        println!(
            "{:>9} splats  {:>4}x{:<4} x{:<3} {:>8.2} frames/s  {} {}  ({}){work}",
            b.splats,
            b.width,
            b.height,
            b.cameras,
            b.frames_per_second,
            b.renderer,
            b.scene,
            b.adapter
        );
    }
    Ok(())
}
