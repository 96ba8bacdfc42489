//! `train/heldout.png`: the held-out curve of a training run (PSNR over all held-out views and the interior ones,
//! SSIM), from `train.json`'s `evaluations`, with the step the run kept marked.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

/// (step, PSNR all, PSNR interior, SSIM) per evaluation of a `train.json` report.
fn curve(report: &serde_json::Value) -> Vec<(f64, f64, Option<f64>, f64)> {
    let Some(evals) = report["evaluations"].as_array() else {
        return Vec::new();
    };
    evals
        .iter()
        .filter_map(|e| {
            let views = e["views"].as_array();
            let interior: Vec<f64> = views
                .into_iter()
                .flatten()
                .filter(|v| v["interior"].as_bool() == Some(true))
                .filter_map(|v| v["psnr"].as_f64())
                .collect();
            Some((
                e["step"].as_f64()?,
                e["psnr"].as_f64()?,
                (!interior.is_empty())
                    .then(|| interior.iter().sum::<f64>() / interior.len() as f64),
                e["ssim"].as_f64()?,
            ))
        })
        .collect()
}

/// Draw the curve into `path` when the run evaluated at least twice; returns the path written.
pub fn heldout_figure(report: &serde_json::Value, path: &Path) -> Result<Option<PathBuf>> {
    let pts = curve(report);
    if pts.len() < 2 {
        return Ok(None);
    }
    swarm::plots::register_font()?;
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", path.display());
    let root = BitMapBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (top, bottom) = root.split_vertically(420);
    let x1 = pts.last().map_or(1.0, |p| p.0).max(1.0);
    let psnrs = pts.iter().flat_map(|p| [Some(p.1), p.2]).flatten();
    let (lo, hi) = psnrs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let kept = report["kept_step"].as_f64();
    let title = format!(
        "held-out PSNR, {} steps at {} px ({})",
        report["steps"],
        report["width"],
        report["config"]["strategy"].as_str().unwrap_or("?")
    );
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..x1, (lo - 0.5)..(hi + 0.5))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("PSNR (dB)")
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|p| (p.0, p.1)),
            BLUE.stroke_width(2),
        ))
        .map_err(|e| err(&e))?
        .label("all held-out views")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE.stroke_width(2)));
    chart
        .draw_series(PointSeries::of_element(
            pts.iter().map(|p| (p.0, p.1)),
            3,
            BLUE.filled(),
            &|c, s, st| EmptyElement::at(c) + Circle::new((0, 0), s, st),
        ))
        .map_err(|e| err(&e))?;
    if pts.iter().any(|p| p.2.is_some()) {
        chart
            .draw_series(LineSeries::new(
                pts.iter().filter_map(|p| p.2.map(|v| (p.0, v))),
                GREEN.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label("interior views")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], GREEN.stroke_width(2)));
    }
    if let Some(k) = kept {
        chart
            .draw_series(LineSeries::new(
                [(k, lo - 0.5), (k, hi + 0.5)],
                RED.stroke_width(1),
            ))
            .map_err(|e| err(&e))?
            .label(format!("kept: step {k}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| err(&e))?;
    let (slo, shi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.3), b.max(p.3))
        });
    let mut chart = ChartBuilder::on(&bottom)
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..x1, (slo - 0.02)..(shi + 0.02))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("held-out SSIM")
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|p| (p.0, p.3)),
            BLUE.stroke_width(2),
        ))
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(Some(path.to_path_buf()))
}

/// Write the figure beside a site's training outputs (`SITE/train/heldout.png`), warning rather than failing.
pub fn write_for_site(site: &Path, report: &serde_json::Value) -> Option<PathBuf> {
    let path = site.join("train").join("heldout.png");
    match heldout_figure(report, &path).with_context(|| "the held-out curve") {
        Ok(p) => p,
        Err(e) => {
            tracing::warn!("{e:#}");
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_curve_is_drawn_from_the_evaluations() {
        let report = serde_json::json!({
            "steps": 300, "width": 320, "config": {"strategy": "mcmc"}, "kept_step": 200,
            "evaluations": [
                {"step": 100, "psnr": 17.0, "ssim": 0.40, "views": [{"psnr": 18.0, "interior": true}]},
                {"step": 200, "psnr": 18.5, "ssim": 0.50, "views": [{"psnr": 19.5, "interior": true}]},
                {"step": 300, "psnr": 18.1, "ssim": 0.49, "views": [{"psnr": 19.0, "interior": true}]},
            ],
        });
        assert_eq!(curve(&report).len(), 3);
        assert_eq!(curve(&report)[1].2, Some(19.5));
        let d = tempfile::tempdir().unwrap();
        let p = heldout_figure(&report, &d.path().join("c.png"))
            .unwrap()
            .unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (900, 700));
        // Not blank: the curves and axes drew something other than white.
        assert!(img.pixels().filter(|p| p.0 != [255, 255, 255]).count() > 2_000);
        // One evaluation: no curve.
        let one = serde_json::json!({"evaluations": [{"step": 1, "psnr": 1.0, "ssim": 0.1, "views": []}]});
        assert!(
            heldout_figure(&one, &d.path().join("none.png"))
                .unwrap()
                .is_none()
        );
    }
}
