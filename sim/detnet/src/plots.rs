//! The precision-recall figure of an evaluation (IoU 0.5, COCO's 101 recall points), one curve per band.

use std::path::Path;

use plotters::prelude::*;

use crate::error::DetError;
use crate::eval::BandResult;

/// Draw the PR curves of `bands` (those with ground truth) into `path` (PNG).
pub fn pr_curves(path: &Path, title: &str, bands: &[&BandResult]) -> Result<(), DetError> {
    let err = |e: String| DetError::File {
        path: path.to_path_buf(),
        message: format!("the figure could not be drawn: {e}"),
    };
    swarm::plots::register_font().map_err(|e| err(e.to_string()))?;
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..1.0, 0.0..1.02)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("recall (IoU 0.5)")
            .y_desc("precision")
            .draw()
            .map_err(|e| err(e.to_string()))?;
        let recalls = crate::coco::recall_points();
        for (i, b) in bands.iter().enumerate() {
            let Some(ap50) = b.ap50 else { continue };
            let colour = Palette99::pick(i).to_rgba();
            // COCO reads precision 0 past the largest recall reached: the curve ends there instead.
            let points: Vec<(f64, f64)> = recalls
                .iter()
                .copied()
                .zip(b.curve.precision_at_50.iter().copied())
                .filter(|(r, _)| *r <= b.curve.recall_at_50 + 1e-9)
                .collect();
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?
                .label(format!(
                    "{} (AP50 {:.2}, {} boxes)",
                    b.band.name, ap50, b.truths
                ))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}
