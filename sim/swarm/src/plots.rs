//! Figures in the style of the paper's: top and 3-D views of the trajectories with the phases coloured, and
//! polarization / differentiation / counterpoint accuracy / SINR / distance over time (plotters, PNG).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::error::SimError;
use crate::run::RunResult;

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Register DejaVu Sans as plotters' `sans-serif` (once per process); every figure of the project calls this.
pub fn register_font() -> Result<(), SimError> {
    static ONCE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        let bytes = FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()).ok_or_else(|| {
            format!("no font found at {FONT_PATHS:?}: install Debian's fonts-dejavu-core (`make setup` does)")
        })?;
        let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, leaked).map_err(|_| "invalid font file".to_string())
    })
    .clone()
    .map_err(|message| SimError::Plot { path: PathBuf::from("font"), message })
}

fn perr(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn group_colour(g: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
    ];
    C[g % C.len()]
}

/// A picture of the site under the top view: an RGB image (row-major, top row north) covering `bounds`
/// (`[x_min, y_min, x_max, y_max]`, scene frame), e.g. the site's orthophoto.
pub struct Backdrop {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub bounds: [f64; 4],
}

impl Backdrop {
    /// The colour at scene `(x, y)`, or None outside the picture.
    fn colour(&self, x: f64, y: f64) -> Option<RGBColor> {
        let [bx0, by0, bx1, by1] = self.bounds;
        let u = (x - bx0) / (bx1 - bx0);
        let v = (by1 - y) / (by1 - by0);
        if !(0.0..1.0).contains(&u) || !(0.0..1.0).contains(&v) {
            return None;
        }
        let (i, j) = (
            (u * self.width as f64) as usize,
            (v * self.height as f64) as usize,
        );
        let k = 3 * (j * self.width as usize + i);
        let c = self.rgb.get(k..k + 3)?;
        // Lightened so that the trajectories stand out.
        let l = |v: u8| (v as f64 * 0.6 + 255.0 * 0.4) as u8;
        Some(RGBColor(l(c[0]), l(c[1]), l(c[2])))
    }
}

/// Write `trajectories_top.png` (over `backdrop` when given), `trajectories_3d.png` and `timeseries.png` into
/// `dir`; returns their paths.
pub fn write_plots(
    dir: &Path,
    r: &RunResult,
    backdrop: Option<&Backdrop>,
) -> Result<Vec<PathBuf>, SimError> {
    register_font()?;
    let mut out = Vec::new();
    let pts: Vec<&crate::run::TrajectoryRow> = r.trajectories.iter().collect();
    let (mut x0, mut x1, mut y0, mut y1, mut z0, mut z1) =
        (f64::MAX, f64::MIN, f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &pts {
        x0 = x0.min(p.p[0]);
        x1 = x1.max(p.p[0]);
        y0 = y0.min(p.p[1]);
        y1 = y1.max(p.p[1]);
        z0 = z0.min(p.p[2]);
        z1 = z1.max(p.p[2]);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // With a site picture, show the site around the trajectories too.
    let (x0, x1, y0, y1) = match backdrop {
        Some(b) => (
            x0.min(b.bounds[0]),
            x1.max(b.bounds[2]),
            y0.min(b.bounds[1]),
            y1.max(b.bounds[3]),
        ),
        None => (x0, x1, y0, y1),
    };
    let fission = r
        .world
        .events
        .iter()
        .filter(|e| e.kind == "fission")
        .map(|e| e.t)
        .collect::<Vec<_>>();
    let fusion = r
        .world
        .events
        .iter()
        .filter(|e| e.kind == "fusion")
        .map(|e| e.t)
        .collect::<Vec<_>>();

    // Top view.
    let path = dir.join("trajectories_top.png");
    {
        let root = BitMapBackend::new(&path, (1000, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| perr(&path, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Trajectories (top view; colour = parent / sub-swarm, red = disturbances)",
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| perr(&path, e))?;
        chart
            .configure_mesh()
            .x_desc("x east")
            .y_desc("y north")
            .draw()
            .map_err(|e| perr(&path, e))?;
        if let Some(b) = backdrop {
            let n = 300;
            let (dx, dy) = ((x1 - x0) / n as f64, (y1 - y0) / n as f64);
            let cells = (0..n * n).filter_map(|k| {
                let (x, y) = (x0 + (k % n) as f64 * dx, y0 + (k / n) as f64 * dy);
                b.colour(x + 0.5 * dx, y + 0.5 * dy)
                    .map(|c| Rectangle::new([(x, y), (x + dx, y + dy)], c.filled()))
            });
            chart.draw_series(cells).map_err(|e| perr(&path, e))?;
        }
        chart
            .draw_series(
                pts.iter()
                    .filter(|p| p.kind == "uav")
                    .map(|p| Circle::new((p.p[0], p.p[1]), 1, group_colour(p.group).filled())),
            )
            .map_err(|e| perr(&path, e))?;
        chart
            .draw_series(
                pts.iter()
                    .filter(|p| p.kind == "disturbance")
                    .map(|p| Circle::new((p.p[0], p.p[1]), 2, RED.filled())),
            )
            .map_err(|e| perr(&path, e))?;
        // Mark where the swarm was at each fission/fusion.
        for (times, label, colour) in [(&fission, "fission", BLACK), (&fusion, "fusion", GREEN)] {
            for t in times.iter() {
                let at: Vec<_> = pts
                    .iter()
                    .filter(|p| p.kind == "uav" && (p.t - t).abs() < 1e-6)
                    .collect();
                if at.is_empty() {
                    continue;
                }
                let cx = at.iter().map(|p| p.p[0]).sum::<f64>() / at.len() as f64;
                let cy = at.iter().map(|p| p.p[1]).sum::<f64>() / at.len() as f64;
                chart
                    .draw_series([Cross::new((cx, cy), 8, colour.stroke_width(3))])
                    .map_err(|e| perr(&path, e))?;
                chart
                    .draw_series([Text::new(
                        format!("{label} t={t:.0}s"),
                        (cx, cy),
                        ("sans-serif", 16),
                    )])
                    .map_err(|e| perr(&path, e))?;
            }
        }
        root.present().map_err(|e| perr(&path, e))?;
    }
    out.push(path);

    // 3-D view.
    let path = dir.join("trajectories_3d.png");
    {
        let root = BitMapBackend::new(&path, (1000, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| perr(&path, e))?;
        let zpad = ((z1 - z0) * 0.5).max(1.0);
        let mut chart = ChartBuilder::on(&root)
            .caption("Trajectories (3-D)", ("sans-serif", 22))
            .margin(15)
            .build_cartesian_3d(x0..x1, (z0 - zpad)..(z1 + zpad), y0..y1)
            .map_err(|e| perr(&path, e))?;
        chart.with_projection(|mut p| {
            p.pitch = 0.5;
            p.yaw = 0.6;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart.configure_axes().draw().map_err(|e| perr(&path, e))?;
        chart
            .draw_series(pts.iter().map(|p| {
                let c = if p.kind == "uav" {
                    group_colour(p.group)
                } else {
                    RED
                };
                Circle::new((p.p[0], p.p[2], p.p[1]), 1, c.filled())
            }))
            .map_err(|e| perr(&path, e))?;
        root.present().map_err(|e| perr(&path, e))?;
    }
    out.push(path);

    // Time series.
    let path = dir.join("timeseries.png");
    {
        let root = BitMapBackend::new(&path, (1200, 1400)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| perr(&path, e))?;
        let panels = root.split_evenly((5, 1));
        let t1 = r.timeline.last().map_or(1.0, |m| m.t).max(1.0);
        type Getter = fn(&crate::metrics::StepMetrics) -> f64;
        let series: [(&str, Vec<(&str, Getter)>); 5] = [
            (
                "polarization",
                vec![
                    ("all", |m| m.polarization_all),
                    ("parent", |m| m.polarization_parent),
                    ("sub-swarms", |m| m.polarization_sub),
                ],
            ),
            ("differentiation index", vec![("D", |m| m.differentiation)]),
            (
                "counterpoint accuracy",
                vec![("CA", |m| m.counterpoint_accuracy)],
            ),
            ("parent mean SINR", vec![("SINR", |m| m.mean_parent_sinr)]),
            (
                "min disturbance distance to parent centroid",
                vec![("distance", |m| m.min_disturbance_parent_distance.min(1e6))],
            ),
        ];
        for (area, (title, lines)) in panels.iter().zip(series.iter()) {
            let vals: Vec<f64> = r
                .timeline
                .iter()
                .flat_map(|m| lines.iter().map(move |(_, f)| f(m)))
                .filter(|v| v.is_finite())
                .collect();
            let lo = vals.iter().copied().fold(f64::MAX, f64::min).min(0.0);
            let hi = vals.iter().copied().fold(f64::MIN, f64::max).max(lo + 1e-3) * 1.05;
            let mut chart = ChartBuilder::on(area)
                .caption(*title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..t1, lo..hi)
                .map_err(|e| perr(&path, e))?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .draw()
                .map_err(|e| perr(&path, e))?;
            for (k, (name, f)) in lines.iter().enumerate() {
                let c = group_colour(k);
                chart
                    .draw_series(LineSeries::new(
                        r.timeline
                            .iter()
                            .map(|m| (m.t, f(m)))
                            .filter(|p| p.1.is_finite()),
                        c.stroke_width(2),
                    ))
                    .map_err(|e| perr(&path, e))?
                    .label(*name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], c));
            }
            for t in fission.iter().chain(fusion.iter()) {
                chart
                    .draw_series(LineSeries::new([(*t, lo), (*t, hi)], BLACK.mix(0.4)))
                    .map_err(|e| perr(&path, e))?;
            }
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| perr(&path, e))?;
        }
        root.present().map_err(|e| perr(&path, e))?;
    }
    out.push(path);
    Ok(out)
}

/// The world now, seen from above, as an RGB image (`width x height x 3`, row-major, top row north): a square
/// around the parent's centroid wide enough for every UAV and disturbance (at least 2 `r_safe`), each UAV a disc in
/// its group's colour, each disturbance a black-ringed red disc, the parent's `r_safe` as a grey circle. The
/// environments' `render_mode="rgb_array"`.
pub fn top_view_rgb(w: &crate::World, width: u32, height: u32) -> Vec<u8> {
    let mut buf = vec![255u8; (width * height * 3) as usize];
    let stats = w.group_stats();
    let c = stats[0].centroid;
    let mut half = 2.0 * w.cfg.metrics.r_safe.max(1e-3);
    for p in w
        .uavs
        .iter()
        .map(|u| u.s.position())
        .chain(w.disturbances.iter().map(|d| d.position()))
    {
        half = half
            .max((p[0] - c[0]).abs() * 1.15)
            .max((p[1] - c[1]).abs() * 1.15);
    }
    let scale = (width.min(height) as f64 / 2.0) / half;
    let px = |p: [f64; 3]| -> (i32, i32) {
        (
            (width as f64 / 2.0 + (p[0] - c[0]) * scale) as i32,
            (height as f64 / 2.0 - (p[1] - c[1]) * scale) as i32,
        )
    };
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let r = (width.min(height) / 100).max(2) as i32;
        let safe = (w.cfg.metrics.r_safe * scale) as i32;
        let _ = root.draw(&Circle::new(
            px(c),
            safe,
            RGBColor(160, 160, 160).stroke_width(1),
        ));
        for u in &w.uavs {
            let _ = root.draw(&Circle::new(
                px(u.s.position()),
                r,
                group_colour(u.group).filled(),
            ));
        }
        for d in w.disturbances.iter().filter(|d| d.active()) {
            let _ = root.draw(&Circle::new(px(d.position()), r + 1, BLACK.filled()));
            let _ = root.draw(&Circle::new(px(d.position()), r, RED.filled()));
        }
        let _ = root.present();
    }
    buf
}

#[cfg(test)]
mod top_view_tests {
    #[test]
    fn the_top_view_shows_the_swarm_in_its_colours() {
        let s = crate::builtin("fission_fusion", None).unwrap();
        let w = s.make_world(std::sync::Arc::new(site::GroundPlane::default()));
        let img = super::top_view_rgb(&w, 160, 120);
        assert_eq!(img.len(), 160 * 120 * 3);
        // The parent's blue and the disturbances' red are both drawn on the white ground.
        let has = |c: [u8; 3]| img.chunks_exact(3).any(|p| p == c);
        assert!(has([31, 119, 180]) && has([255, 0, 0]) && has([255, 255, 255]));
    }
}
