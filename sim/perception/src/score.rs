//! Scoring detections against the truth (for the reports only; the swarm never sees this). Per distance band:
//! recall over the disturbances a camera could see (inside its image, within `max_range_m`, line of sight clear of
//! the site), precision over the foe sightings it made, and the range error of the sightings that match a
//! disturbance (within `max(1 m, 3σ)` of its body).

use glam::Vec3;
use serde::Serialize;
use splat_render::Camera;

use crate::detect::Sighting;

/// Band edges (metres): 0–10, 10–20, 20–40, 40+.
pub const BAND_EDGES: [f64; 4] = [0.0, 10.0, 20.0, 40.0];

#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Counts {
    /// Disturbances a camera could see, and how many of them it sighted.
    pub visible: u64,
    pub found: u64,
    /// Foe sightings, and how many matched a disturbance.
    pub sightings: u64,
    pub matched: u64,
    pub range_error_sum: f64,
}

impl Counts {
    fn add(&mut self, o: &Counts) {
        self.visible += o.visible;
        self.found += o.found;
        self.sightings += o.sightings;
        self.matched += o.matched;
        self.range_error_sum += o.range_error_sum;
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct BandScore {
    pub band: String,
    pub precision: Option<f64>,
    pub recall: Option<f64>,
    pub range_error_m: Option<f64>,
    #[serde(flatten)]
    pub counts: Counts,
}

fn ratio(a: u64, b: u64) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

impl BandScore {
    fn new(band: String, c: Counts) -> Self {
        Self {
            band,
            precision: ratio(c.matched, c.sightings),
            recall: ratio(c.found, c.visible),
            range_error_m: (c.matched > 0).then(|| c.range_error_sum / c.matched as f64),
            counts: c,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Scorer {
    bands: [Counts; 4],
    /// Sightings dropped as friends, and ticks scored.
    pub friend_rejections: u64,
    /// Foe sightings that matched no disturbance but lie within the match gate of one of the swarm's own UAVs:
    /// friends that friend-or-foe did not recognise (the rest of the false foes are clutter).
    pub foes_of_friends: u64,
    pub frames: u64,
}

fn band(r: f64) -> usize {
    BAND_EDGES.iter().rposition(|&e| r >= e).unwrap_or(0)
}

impl Scorer {
    /// Score one camera's foe sightings against the disturbances it could see (`visible`, true centres of bodies
    /// of `radius` metres: a sighting of a body's edge is up to `radius` off its centre); `friends`: the other UAVs'
    /// true positions (to tell why a false foe is false).
    pub fn score(
        &mut self,
        cam: &Camera,
        foes: &[Sighting],
        visible: &[Vec3],
        radius: f32,
        friends: &[Vec3],
    ) {
        self.frames += 1;
        let c = cam.centre();
        let gate = |s: &Sighting| (3.0 * s.sigma).max(1.0) + radius;
        for t in visible {
            let r = t.distance(c) as f64;
            let b = &mut self.bands[band(r)];
            b.visible += 1;
            if foes.iter().any(|s| s.position.distance(*t) <= gate(s)) {
                b.found += 1;
            }
        }
        for s in foes {
            let nearest = visible
                .iter()
                .map(|t| (s.position.distance(*t), *t))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match nearest.filter(|(d, _)| *d <= gate(s)) {
                Some((_, t)) => {
                    let r = t.distance(c) as f64;
                    let b = &mut self.bands[band(r)];
                    b.sightings += 1;
                    b.matched += 1;
                    b.range_error_sum += (s.range as f64 - r).abs();
                }
                None => {
                    self.bands[band(s.range as f64)].sightings += 1;
                    if friends
                        .iter()
                        .any(|f| s.position.distance(*f) <= gate(s) - radius)
                    {
                        self.foes_of_friends += 1;
                    }
                }
            }
        }
    }

    pub fn total(&self) -> BandScore {
        let mut c = Counts::default();
        for b in &self.bands {
            c.add(b);
        }
        BandScore::new("all".into(), c)
    }

    pub fn bands(&self) -> Vec<BandScore> {
        (0..4)
            .map(|k| {
                let name = match BAND_EDGES.get(k + 1) {
                    Some(hi) => format!("{}-{} m", BAND_EDGES[k], hi),
                    None => format!("{}+ m", BAND_EDGES[k]),
                };
                BandScore::new(name, self.bands[k])
            })
            .collect()
    }
}

/// Whether a camera could see (part of) a body of `radius` metres centred at `p`: within `max_range`, and its
/// sphere reaches into the image (the centre in front and inside the image grown by the projected radius, or the
/// sphere straddling the lens plane within the field of view). `clear` (line of sight) is the caller's.
pub fn in_view(cam: &Camera, p: Vec3, max_range: f64, radius: f32) -> bool {
    let q = cam.to_camera(p);
    if (p.distance(cam.centre()) as f64) > max_range + radius as f64 || q.z <= -radius {
        return false;
    }
    if q.z <= radius.max(0.1) {
        // Next to the lens: visible when it lies within the field of view's cone grown by its radius.
        let half = (0.5 * cam.width as f32 / cam.fx).max(0.5 * cam.height as f32 / cam.fy);
        return q.x.hypot(q.y) <= radius + q.z.max(0.0) * half;
    }
    let (u, v) = cam.project(q);
    let grow = radius * cam.fx / q.z;
    u >= -grow && v >= -grow && u < cam.width as f32 + grow && v < cam.height as f32 + grow
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_render::Intrinsics;

    fn cam() -> Camera {
        Camera::look_at(
            Vec3::ZERO,
            Vec3::X,
            Vec3::Z,
            Intrinsics::from_fov(256, 144, 90.0),
        )
        .expect("camera")
    }

    fn sighting(p: Vec3) -> Sighting {
        Sighting {
            position: p,
            range: p.length(),
            sigma: 0.2,
            pixels: 5,
            ray: p.normalize(),
            sigma_range: 0.2,
            sigma_across: 0.2,
            bbox: [0.0; 4],
            masked: false,
        }
    }

    #[test]
    fn precision_recall_and_range_error_by_band() {
        let mut s = Scorer::default();
        let near = Vec3::new(5.0, 0.0, 0.0);
        let far = Vec3::new(30.0, 0.0, 0.0);
        // The near one found (0.5 m long in range), the far one missed, one false alarm at 15 m.
        s.score(
            &cam(),
            &[
                sighting(Vec3::new(5.5, 0.0, 0.0)),
                sighting(Vec3::new(15.0, 5.0, 0.0)),
            ],
            &[near, far],
            0.0,
            &[Vec3::new(15.0, 5.5, 0.0)],
        );
        let b = s.bands();
        assert_eq!(b[0].recall, Some(1.0));
        assert_eq!(b[0].precision, Some(1.0));
        assert!((b[0].range_error_m.expect("matched") - 0.5).abs() < 1e-5);
        assert_eq!(b[1].precision, Some(0.0), "the false alarm");
        assert_eq!(b[2].recall, Some(0.0), "the far one was missed");
        let t = s.total();
        assert_eq!(t.precision, Some(0.5));
        assert_eq!(t.recall, Some(0.5));
        assert_eq!(s.foes_of_friends, 1, "the false alarm was a friend");
    }

    #[test]
    fn view_test() {
        let c = cam();
        assert!(in_view(&c, Vec3::new(10.0, 1.0, 0.0), 60.0, 0.0));
        assert!(
            !in_view(&c, Vec3::new(-10.0, 0.0, 0.0), 60.0, 0.4),
            "behind"
        );
        // Just outside the left edge, its body reaching in; beside the lens, partly in front of it.
        assert!(!in_view(&c, Vec3::new(5.0, 5.3, 0.0), 60.0, 0.0));
        assert!(in_view(&c, Vec3::new(5.0, 5.3, 0.0), 60.0, 0.4));
        assert!(in_view(&c, Vec3::new(0.05, 0.2, 0.0), 60.0, 0.4));
        assert!(
            !in_view(&c, Vec3::new(10.0, 20.0, 0.0), 60.0, 0.4),
            "outside the image"
        );
        assert!(
            !in_view(&c, Vec3::new(100.0, 0.0, 0.0), 60.0, 0.4),
            "too far"
        );
    }
}
