//! Figures: the learning curve (episodic return over environment steps) and the evaluation box plots.

use std::path::Path;

use plotters::prelude::*;

use crate::error::PolicyError;
use crate::eval::PolicyFigures;

fn err(path: &Path, e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// `points`: (global step, mean episodic return of the episodes that ended in that iteration).
pub fn learning_curve(path: &Path, title: &str, points: &[(f64, f64)]) -> Result<(), PolicyError> {
    swarm::plots::register_font()?;
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (x0, x1) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let (y0, y1) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let (x0, x1) = if x0.is_finite() {
        (x0, x1.max(x0 + 1.0))
    } else {
        (0.0, 1.0)
    };
    let (y0, y1) = if y0.is_finite() {
        let pad = ((y1 - y0) * 0.05).max(1e-6);
        (y0 - pad, y1 + pad)
    } else {
        (0.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc("mean episodic return")
        .draw()
        .map_err(|e| err(path, e))?;
    chart
        .draw_series(LineSeries::new(
            points.iter().copied(),
            BLUE.stroke_width(2),
        ))
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// One box plot per metric: PPO and the heuristic side by side (box: quartiles, whiskers: min and max).
pub fn box_plots(
    path: &Path,
    ppo: &PolicyFigures,
    heuristic: &PolicyFigures,
) -> Result<(), PolicyError> {
    swarm::plots::register_font()?;
    let root = BitMapBackend::new(path, (1200, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((2, 3));
    for ((panel, (name, p)), (_, h)) in panels.iter().zip(ppo.rows()).zip(heuristic.rows()) {
        let lo = p.min.min(h.min);
        let hi = p.max.max(h.max);
        let pad = ((hi - lo) * 0.08).max(1e-6);
        let mut chart = ChartBuilder::on(panel)
            .caption(name, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(
                ["ppo", "heuristic"].into_segmented(),
                (lo - pad) as f32..(hi + pad) as f32,
            )
            .map_err(|e| err(path, e))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .draw()
            .map_err(|e| err(path, e))?;
        let q = |v: &[f64]| Quartiles::new(&v.iter().map(|&x| x as f32).collect::<Vec<_>>());
        chart
            .draw_series([
                Boxplot::new_vertical(SegmentValue::CenterOf(&"ppo"), &q(&p.values))
                    .style(BLUE.stroke_width(2)),
                Boxplot::new_vertical(SegmentValue::CenterOf(&"heuristic"), &q(&h.values))
                    .style(RED.stroke_width(2)),
            ])
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}

/// The trade-off over evaluation seeds: mean risk against mean path length (left) and against the sub-swarms'
/// energy (right), one point per policy with its 95 % intervals as error bars in both directions; `points`:
/// (label, figures), the heuristic among them.
pub fn pareto(path: &Path, points: &[(String, &PolicyFigures)]) -> Result<(), PolicyError> {
    swarm::plots::register_font()?;
    let root = BitMapBackend::new(path, (1300, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let panels = root.split_evenly((1, 2));
    type Pick = fn(&PolicyFigures) -> &crate::eval::Spread;
    let xs: [(&str, &str, Pick); 2] = [
        ("risk vs path", "path length since fission (m)", |f| {
            &f.path_length_m
        }),
        ("risk vs energy", "sub-swarm control energy", |f| &f.energy),
    ];
    let palette = [
        RED,
        BLUE,
        GREEN,
        MAGENTA,
        CYAN,
        BLACK,
        RGBColor(230, 140, 0),
    ];
    let range = |v: &mut dyn Iterator<Item = [f64; 2]>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(r[0]), b.max(r[1]))
        });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
        let pad = ((hi - lo) * 0.12).max(1e-6);
        (lo - pad, hi + pad)
    };
    for (panel, (title, xlabel, pick)) in panels.iter().zip(xs) {
        let (x0, x1) = range(&mut points.iter().map(|(_, f)| pick(f).ci95));
        let (y0, y1) = range(&mut points.iter().map(|(_, f)| f.risk.ci95));
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 20))
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(path, e))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc("parent risk (time mean), 95 % CI")
            .draw()
            .map_err(|e| err(path, e))?;
        for (k, (label, f)) in points.iter().enumerate() {
            let c = palette[k % palette.len()];
            let (x, y) = (pick(f), &f.risk);
            chart
                .draw_series([
                    PathElement::new(
                        vec![(x.ci95[0], y.mean), (x.ci95[1], y.mean)],
                        c.stroke_width(2),
                    ),
                    PathElement::new(
                        vec![(x.mean, y.ci95[0]), (x.mean, y.ci95[1])],
                        c.stroke_width(2),
                    ),
                ])
                .map_err(|e| err(path, e))?;
            chart
                .draw_series([Circle::new((x.mean, y.mean), 6, c.filled())])
                .map_err(|e| err(path, e))?
                .label(format!("{label} ({} breaches)", f.breaches))
                .legend(move |(px, py)| Circle::new((px + 8, py), 5, c.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}
