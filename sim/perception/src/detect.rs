//! Detection in one camera's frame, from pixels only: a pixel has changed when its largest channel difference
//! against the prior map exceeds the threshold; changed pixels form blobs (4-connected components); blobs too
//! small (noise) or too large (a friend filling the view) are dropped; each blob gives a bearing (the ray through
//! its centroid) and a range (the median ray distance of its pixels in the depth buffer), with noise, hence a
//! position in the scene. [`friend_or_foe`] then drops blobs where the UAV knows a friend is.

use glam::Vec3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use splat_render::Camera;
use swarm::perception::DetectionConfig;

/// A blob of changed pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    pub pixels: usize,
    /// Centroid in pixel coordinates (centres at `i + 0.5`).
    pub centroid: (f32, f32),
    /// Median ray distance of its pixels (metres; 0 when none had a depth).
    pub range: f32,
}

/// The changed-pixel mask.
pub fn changed(observed: &[Vec3], prior: &[Vec3], threshold: f32) -> Vec<bool> {
    observed
        .iter()
        .zip(prior)
        .map(|(a, b)| (*a - *b).abs().max_element() > threshold)
        .collect()
}

/// 4-connected components of `mask` (row-major `width` wide), with their pixel counts, centroids and median
/// distances from `dist`. Deterministic order: by first pixel.
pub fn blobs(mask: &[bool], width: usize, dist: &[f32]) -> Vec<Blob> {
    regions(mask, width, dist, |_, m| mask[m])
        .into_iter()
        .map(|(b, _)| b)
        .collect()
}

/// Regions grown from the pixels of `mask`: from a pixel `k` of a region, its 4-neighbour `m` joins when
/// `joins(k, m)`. Each region as a [`Blob`] (pixel count, centroid, median of its positive distances) with the
/// number of its pixels that are in `mask`; in the order of their first pixel.
pub fn regions(
    mask: &[bool],
    width: usize,
    dist: &[f32],
    joins: impl Fn(usize, usize) -> bool,
) -> Vec<(Blob, usize)> {
    let height = mask.len() / width.max(1);
    let mut seen = vec![false; mask.len()];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut n, mut sx, mut sy, mut seeds) = (0usize, 0f64, 0f64, 0usize);
        let mut ds = Vec::new();
        while let Some(k) = stack.pop() {
            let (x, y) = (k % width, k / width);
            n += 1;
            seeds += mask[k] as usize;
            sx += x as f64 + 0.5;
            sy += y as f64 + 0.5;
            if dist[k] > 0.0 {
                ds.push(dist[k]);
            }
            let neighbours = [
                (x > 0).then(|| k - 1),
                (x + 1 < width).then(|| k + 1),
                (y > 0).then(|| k - width),
                (y + 1 < height).then(|| k + width),
            ];
            for m in neighbours.into_iter().flatten() {
                if !seen[m] && joins(k, m) {
                    seen[m] = true;
                    stack.push(m);
                }
            }
        }
        ds.sort_by(f32::total_cmp);
        out.push((
            Blob {
                pixels: n,
                centroid: ((sx / n as f64) as f32, (sy / n as f64) as f32),
                range: ds.get(ds.len() / 2).copied().unwrap_or(0.0),
            },
            seeds,
        ));
    }
    out
}

/// A blob seen from a camera, turned into a noisy position estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub position: Vec3,
    pub range: f32,
    /// Standard deviation of the position per axis (metres).
    pub sigma: f32,
    pub pixels: usize,
}

/// The blobs that pass the size checks, as noisy position estimates: bearing noise on both image axes, range noise
/// `range_sigma_m + range_sigma_per_m · r`.
pub fn sightings<R: Rng + ?Sized>(
    blobs: &[Blob],
    cam: &Camera,
    cfg: &DetectionConfig,
    rng: &mut R,
) -> Vec<Sighting> {
    let total = (cam.width * cam.height) as f32;
    let bearing =
        Normal::new(0.0f32, cfg.bearing_sigma_deg.to_radians() as f32).expect("sigma >= 0");
    blobs
        .iter()
        .filter(|b| {
            b.pixels >= cfg.min_pixels
                && (b.pixels as f32) <= cfg.max_fraction * total
                && b.range > 0.0
                && (b.range as f64) <= cfg.max_range_m
        })
        .map(|b| {
            let sigma_r = (cfg.range_sigma_m + cfg.range_sigma_per_m * b.range as f64) as f32;
            let range =
                (b.range + Normal::new(0.0, sigma_r).expect("sigma > 0").sample(rng)).max(0.1);
            let u = b.centroid.0 + bearing.sample(rng) * cam.fx;
            let v = b.centroid.1 + bearing.sample(rng) * cam.fy;
            let ray = cam.ray(u, v);
            let across = range * cfg.bearing_sigma_deg.to_radians() as f32;
            Sighting {
                position: cam.centre() + ray * range,
                range,
                sigma: (sigma_r * sigma_r + 2.0 * across * across).sqrt() / 3f32.sqrt(),
                pixels: b.pixels,
            }
        })
        .collect()
}

/// Whether a sighting is a friend: within `max(friend_gate_m, 3σ)` of a friend the UAV knows over its links
/// (`observer` itself excluded by the caller).
pub fn friend_or_foe(s: &Sighting, friends: &[[f64; 3]], gate: f64) -> bool {
    let g = gate.max(3.0 * s.sigma as f64);
    friends.iter().any(|f| {
        let d = s.position - Vec3::new(f[0] as f32, f[1] as f32, f[2] as f32);
        (d.length() as f64) <= g
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use splat_render::Intrinsics;

    #[test]
    fn blobs_are_connected_changed_pixels() {
        let w = 6;
        #[rustfmt::skip]
        let m = [
            1, 1, 0, 0, 0, 0,
            1, 0, 0, 0, 1, 0,
            0, 0, 0, 1, 1, 0,
        ];
        let mask: Vec<bool> = m.iter().map(|&v| v == 1).collect();
        let dist: Vec<f32> = (0..18).map(|i| i as f32).collect();
        let b = blobs(&mask, w, &dist);
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].pixels, 3);
        assert!((b[0].centroid.0 - (0.5 + 1.5 + 0.5) / 3.0).abs() < 1e-5);
        assert_eq!(b[1].pixels, 3);
        assert_eq!(b[1].range, 15.0, "median of 10, 15, 16");
    }

    #[test]
    fn a_sighting_lands_where_the_blob_points() {
        let cam = Camera::look_at(
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::Z,
            Intrinsics::from_fov(256, 144, 90.0),
        )
        .expect("camera");
        let target = Vec3::new(20.0, -3.0, 2.0);
        let (u, v) = cam.project(cam.to_camera(target));
        let blob = Blob {
            pixels: 12,
            centroid: (u, v),
            range: target.length(),
        };
        let cfg = DetectionConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let s = sightings(std::slice::from_ref(&blob), &cam, &cfg, &mut rng);
        assert_eq!(s.len(), 1);
        assert!(
            s[0].position.distance(target) < 4.0 * s[0].sigma,
            "{:?}",
            s[0]
        );
        let tiny = Blob {
            pixels: 1,
            ..blob.clone()
        };
        let far = Blob {
            range: 500.0,
            ..blob
        };
        assert!(sightings(&[tiny, far], &cam, &cfg, &mut rng).is_empty());
    }

    #[test]
    fn friends_are_told_apart_only_where_they_are_known() {
        let s = Sighting {
            position: Vec3::new(10.0, 0.0, 5.0),
            range: 10.0,
            sigma: 0.2,
            pixels: 9,
        };
        assert!(friend_or_foe(&s, &[[10.3, 0.0, 5.0]], 1.0));
        assert!(!friend_or_foe(&s, &[[14.0, 0.0, 5.0]], 1.0));
        assert!(
            !friend_or_foe(&s, &[], 1.0),
            "no link, no friend: a false alarm"
        );
    }
}
