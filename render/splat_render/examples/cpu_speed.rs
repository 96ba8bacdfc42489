use splat_render::{CpuRenderer, RenderSettings, bench, reference};
use std::time::Instant;
fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("out/demo/site/splats.ply".into());
    let (w, h): (u32, u32) = (256, 144);
    let g = if path == "random" {
        bench::synthetic_scene(10_000, 3, 42)
    } else {
        gaussians::read_ply(std::path::Path::new(&path)).unwrap()
    };
    let cams = if path == "random" {
        bench::orbit_cameras(20, w, h)
    } else {
        bench::site_cameras(&g, 20, w, h)
    };
    let s = RenderSettings::default();
    let r = CpuRenderer::new();
    let (f, st) = r.render_counted(&g, &cams, &s).unwrap();
    println!(
        "visible {} pairs {} per cam {}",
        st.visible,
        st.pairs,
        st.pairs / 20
    );
    for _ in 0..3 {
        let t = Instant::now();
        let n = 5;
        for _ in 0..n {
            r.render(&g, &cams, &s, &[]).unwrap();
        }
        println!("cpu {:.1} fps", (n * 20) as f64 / t.elapsed().as_secs_f64());
    }
    let t = Instant::now();
    let proj: Vec<_> = cams
        .iter()
        .map(|c| reference::project_sorted(&g, c, &s))
        .collect();
    println!(
        "projection alone {:.1} ms per batch",
        t.elapsed().as_secs_f64() * 1e3
    );
    drop(proj);
    let t = Instant::now();
    let refs: Vec<_> = cams
        .iter()
        .map(|c| reference::render_reference(&g, c, &s))
        .collect();
    println!("reference {:.1} fps", 20.0 / t.elapsed().as_secs_f64());
    let mut worst = 0f32;
    for (a, b) in f.iter().zip(&refs) {
        for (x, y) in a.rgb.iter().zip(&b.rgb) {
            worst = worst.max((*x - *y).abs().max_element());
        }
    }
    println!("max rgb diff {worst}");
}
