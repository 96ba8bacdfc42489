//! What the trainer trusts in a sparse model: cameras the model backs, and points inside the scene.
//!
//! One outlier is enough to wreck a run: the scene scale multiplies every position learning rate, and a camera
//! 30,000 units from the others (a pose the mapper could not support) makes it thousands of times too large; a
//! stray point far outside the scene becomes a splat that covers every view. So before training:
//! * cameras with no triangulated observation are ignored (when the model records observations at all), and so
//!   are cameras whose centre lies farther than [`OUTLIER_FACTOR`] times the median distance from the median
//!   centre (the ends of a survey strip lie about 2x the median away);
//! * points farther from the median point than [`OUTLIER_FACTOR`] times the 95th-percentile distance are dropped.
//!
//! The reconstruction stage applies the same rule to its cameras (`recon/drone_sfm/support.py`); this is the guard
//! for models made elsewhere.

use glam::Vec3;

/// Distance from the median, in units of the typical distance, beyond which a camera or point is an outlier.
pub const OUTLIER_FACTOR: f32 = 10.0;

/// A camera left out of training, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IgnoredCamera {
    pub name: String,
    pub reason: String,
}

/// Component-wise median (a robust centre: one far outlier cannot move it).
pub fn median_point(points: &[Vec3]) -> Vec3 {
    let med = |k: usize| {
        let mut v: Vec<f32> = points.iter().map(|p| p[k]).collect();
        quantile(&mut v, 0.5)
    };
    Vec3::new(med(0), med(1), med(2))
}

/// The `q`-quantile (0..1) of `v` by nearest rank; 0 for an empty slice. Reorders `v`.
pub fn quantile(v: &mut [f32], q: f32) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f32 * q.clamp(0.0, 1.0)).round() as usize;
    *v.select_nth_unstable_by(k, f32::total_cmp).1
}

/// Which cameras to train on. `observations[i]` counts camera i's 2-D points with a triangulated 3-D point;
/// when every count is 0 the model records no observations and only the centre rule applies.
/// Returns the kept indices (ascending) and the ignored cameras.
pub fn screen_cameras(
    names: &[String],
    centres: &[Vec3],
    observations: &[usize],
) -> (Vec<usize>, Vec<IgnoredCamera>) {
    let has_obs = observations.iter().any(|&n| n > 0);
    let mut ignored = Vec::new();
    let mut kept: Vec<usize> = Vec::new();
    for i in 0..names.len() {
        if !centres[i].is_finite() {
            ignored.push((i, "its camera centre is not finite".to_string()));
        } else if has_obs && observations[i] == 0 {
            ignored.push((i, "it observes no triangulated point".to_string()));
        } else {
            kept.push(i);
        }
    }
    if kept.len() >= 3 {
        let pts: Vec<Vec3> = kept.iter().map(|&i| centres[i]).collect();
        let med = median_point(&pts);
        let dist: Vec<f32> = pts.iter().map(|c| (*c - med).length()).collect();
        let typical = quantile(&mut dist.clone(), 0.5);
        if typical > 0.0 {
            let mut keep2 = Vec::new();
            for (&i, &d) in kept.iter().zip(&dist) {
                if d > OUTLIER_FACTOR * typical {
                    ignored.push((
                        i,
                        format!(
                            "its centre lies {:.0}x the median distance from the other cameras",
                            d / typical
                        ),
                    ));
                } else {
                    keep2.push(i);
                }
            }
            kept = keep2;
        }
    }
    ignored.sort_by_key(|(i, _)| *i);
    let ignored = ignored
        .into_iter()
        .map(|(i, reason)| IgnoredCamera {
            name: names[i].clone(),
            reason,
        })
        .collect();
    (kept, ignored)
}

/// Indices of the points to initialise from: finite, and within [`OUTLIER_FACTOR`] x the 95th-percentile
/// distance of the median point.
pub fn screen_points(points: &[Vec3]) -> Vec<usize> {
    let finite: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].is_finite())
        .collect();
    if finite.len() < 20 {
        return finite;
    }
    let pts: Vec<Vec3> = finite.iter().map(|&i| points[i]).collect();
    let med = median_point(&pts);
    let dist: Vec<f32> = pts.iter().map(|p| (*p - med).length()).collect();
    let p95 = quantile(&mut dist.clone(), 0.95);
    if p95 <= 0.0 {
        return finite;
    }
    finite
        .into_iter()
        .zip(dist)
        .filter(|(_, d)| *d <= OUTLIER_FACTOR * p95)
        .map(|(i, _)| i)
        .collect()
}

/// 1.1 x the largest distance of a kept camera centre from their mean (multiplies the position LR and 3-D sizes).
pub fn scene_scale(centres: &[Vec3]) -> f32 {
    if centres.is_empty() {
        return 1.0;
    }
    let mean = centres.iter().copied().sum::<Vec3>() / centres.len() as f32;
    let radius = centres
        .iter()
        .map(|c| (*c - mean).length())
        .fold(0.0, f32::max);
    (1.1 * radius).max(1e-3)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize, r: f32) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                Vec3::new(r * a.cos(), r * a.sin(), 1.0)
            })
            .collect()
    }

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("im{i:02}.jpg")).collect()
    }

    #[test]
    fn clean_cameras_are_all_kept() {
        let c = ring(16, 4.0);
        let (kept, ignored) = screen_cameras(&names(16), &c, &[100; 16]);
        assert_eq!(kept.len(), 16);
        assert!(ignored.is_empty());
    }

    #[test]
    fn a_far_camera_without_points_is_ignored_and_the_scale_stays_sane() {
        let mut c = ring(16, 4.0);
        c[11] = Vec3::new(30_000.0, 5.0, 2.0);
        let mut obs = vec![500; 16];
        obs[11] = 0;
        let (kept, ignored) = screen_cameras(&names(16), &c, &obs);
        assert_eq!(kept.len(), 15);
        assert_eq!(ignored.len(), 1);
        assert_eq!(ignored[0].name, "im11.jpg");
        assert!(ignored[0].reason.contains("no triangulated"));
        let kept_c: Vec<Vec3> = kept.iter().map(|&i| c[i]).collect();
        let s = scene_scale(&kept_c);
        assert!((4.4..5.0).contains(&s), "scale {s}");
        assert!(
            scene_scale(&c) > 10_000.0,
            "the unscreened scale takes the outlier"
        );
    }

    #[test]
    fn a_far_camera_with_points_is_ignored_by_the_centre_rule() {
        let mut c = ring(12, 2.0);
        c[3] = Vec3::new(0.0, 500.0, 0.0);
        let (kept, ignored) = screen_cameras(&names(12), &c, &[50; 12]);
        assert_eq!(kept.len(), 11);
        assert!(ignored[0].reason.contains("median distance"), "{ignored:?}");
    }

    #[test]
    fn a_model_without_observations_keeps_its_cameras() {
        let c = ring(8, 1.0);
        let (kept, ignored) = screen_cameras(&names(8), &c, &[0; 8]);
        assert_eq!(kept.len(), 8);
        assert!(ignored.is_empty());
    }

    #[test]
    fn survey_strip_ends_are_not_outliers() {
        let c: Vec<Vec3> = (0..18)
            .map(|i| Vec3::new(i as f32 * 10.0, 0.0, 50.0))
            .collect();
        let (kept, _) = screen_cameras(&names(18), &c, &[300; 18]);
        assert_eq!(kept.len(), 18);
    }

    #[test]
    fn far_and_non_finite_points_are_dropped() {
        let mut p: Vec<Vec3> = (0..200)
            .map(|i| Vec3::new((i % 10) as f32, (i / 10) as f32 * 0.5, 0.0))
            .collect();
        p.push(Vec3::new(1e6, 0.0, 0.0));
        p.push(Vec3::new(f32::NAN, 0.0, 0.0));
        let kept = screen_points(&p);
        assert_eq!(kept.len(), 200);
        assert!(kept.iter().all(|&i| i < 200));
    }
}
