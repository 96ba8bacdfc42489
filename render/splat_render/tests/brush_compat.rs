//! Splats trained by another tool (Brush, on the banana photos) rendered from their COLMAP cameras reproduce that
//! tool's own renders of the held-out views.

use std::path::Path;

use splat_render::{Camera, RenderSettings, render_reference};

fn psnr(a: &[f32], b: &[f32]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (1.0 / mse).log10()
}

#[test]
fn reference_rasteriser_matches_brush_renders() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/banana_brush");
    let splats = gaussians::read_ply(&root.join("splats.ply"))
        .expect("shared datasets beside the repository");
    let model = sparse_model::SparseModel::read(&root.join("sparse/0")).unwrap();
    for name in ["DSC_0423", "DSC_0431"] {
        let want = image::open(root.join(format!("reference_renders/{name}.png")))
            .unwrap()
            .to_rgb8();
        let im = model.image_by_name(&format!("{name}.JPG")).unwrap();
        let cam = Camera::from_colmap(im, model.camera_of(im), want.width(), want.height());
        let frame = render_reference(&splats, &cam, &RenderSettings::default());
        let ours: Vec<f32> = frame
            .rgb
            .iter()
            .flat_map(|c| c.to_array())
            .map(|v| v.clamp(0.0, 1.0))
            .collect();
        let theirs: Vec<f32> = want.as_raw().iter().map(|&v| v as f32 / 255.0).collect();
        let p = psnr(&ours, &theirs);
        println!("{name}: {p:.2} dB");
        assert!(p >= 25.0, "{name}: PSNR {p:.2} dB against Brush's render");
    }
}
