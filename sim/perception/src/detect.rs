//! Detection in one camera's frame, from pixels only: a pixel has changed when its largest channel difference
//! against the prior map exceeds the threshold; changed pixels form blobs (4-connected components); blobs too
//! small (noise) or too large (a friend filling the view) are dropped; each blob gives a bearing (the ray through
//! its centroid) and a range (the median ray distance of its pixels in the depth buffer), with noise, hence a
//! position in the scene. [`friend_or_foe`] then tells the sightings of friends (where the UAV knows a friend is,
//! within both uncertainties) from the foes.

use glam::Vec3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use splat_render::Camera;
use swarm::perception::{Detection, DetectionConfig, Friend};

/// A blob of changed pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    pub pixels: usize,
    /// Centroid in pixel coordinates (centres at `i + 0.5`).
    pub centroid: (f32, f32),
    /// Median ray distance of its pixels (metres; 0 when none had a depth).
    pub range: f32,
    /// Its pixel bounds `[x0, y0, x1, y1]` (pixel `i` covers `[i, i + 1)`).
    pub bbox: [f32; 4],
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
        let mut bbox = [f32::INFINITY, f32::INFINITY, 0f32, 0f32];
        let mut ds = Vec::new();
        while let Some(k) = stack.pop() {
            let (x, y) = (k % width, k / width);
            n += 1;
            seeds += mask[k] as usize;
            sx += x as f64 + 0.5;
            sy += y as f64 + 0.5;
            bbox = [
                bbox[0].min(x as f32),
                bbox[1].min(y as f32),
                bbox[2].max(x as f32 + 1.0),
                bbox[3].max(y as f32 + 1.0),
            ];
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
                bbox,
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
    /// Standard deviation of the position per axis (metres): the mean of the covariance `σ_r² r̂r̂ᵀ + σ_⊥² (I − r̂r̂ᵀ)`
    /// of the fields below.
    pub sigma: f32,
    pub pixels: usize,
    /// The unit ray from the camera centre (scene ENU), and the standard deviations along it (range) and across it
    /// (bearing times range).
    pub ray: Vec3,
    pub sigma_range: f32,
    pub sigma_across: f32,
    /// The blob's pixel bounds.
    pub bbox: [f32; 4],
    /// Its range is the site's own, not the aircraft's: the prior map (the empty site) lies at the same range over
    /// the blob's box, so a translucent surface in front (foliage, a splat the camera flies inside) took the depth,
    /// and the aircraft is somewhere behind it. Set by [`mark_masked`]; false without a prior map.
    pub masked: bool,
}

impl Sighting {
    /// As the swarm's [`Detection`] by UAV `observer` (the one friend-or-foe distance lives there).
    pub fn detection(&self, observer: usize, friend: bool) -> Detection {
        let v = |p: Vec3| [p.x as f64, p.y as f64, p.z as f64];
        Detection {
            observer,
            position: v(self.position),
            range: self.range as f64,
            sigma: self.sigma as f64,
            ray: v(self.ray),
            sigma_range: self.sigma_range as f64,
            sigma_across: self.sigma_across as f64,
            friend,
        }
    }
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
                ray,
                sigma_range: sigma_r,
                sigma_across: across,
                bbox: b.bbox,
                masked: false,
            }
        })
        .collect()
}

/// Marks the sightings whose range is the site's (`Sighting::masked`): the median of the prior map's distances
/// (`prior_distance`, row-major `width` wide; 0 = the sky) over the sighting's box agrees with its range within
/// three standard deviations of the range.
pub fn mark_masked(sightings: &mut [Sighting], prior_distance: &[f32], width: usize) {
    for s in sightings.iter_mut() {
        let [x0, y0, x1, y1] = s.bbox.map(|v| v.max(0.0) as usize);
        let mut ds: Vec<f32> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| y * width + x))
            .filter_map(|k| prior_distance.get(k).copied())
            .filter(|&d| d > 0.0)
            .collect();
        if ds.is_empty() {
            continue;
        }
        let mid = ds.len() / 2;
        let (_, &mut med, _) = ds.select_nth_unstable_by(mid, f32::total_cmp);
        s.masked = (med - s.range).abs() <= 3.0 * s.sigma_range;
    }
}

/// Whether a sighting is a friend, given the friends the UAV knows over its links (itself excluded by the
/// caller), each with its own uncertainty. Either test makes it a friend:
/// - **position**: the squared Mahalanobis distance between the sighting and the friend, under the sum of both
///   covariances (the sighting's along and across its ray, the friend's from the age of its news), is within
///   `friend_gate_chi2`;
/// - **image**: the friend projects into the blob's pixel box grown by the friend's projected half-span and
///   uncertainty, and the blob's range agrees with the friend's depth within the uncertainty (or is nearer, for
///   a friend within `friend_nearer_within_m`: translucent splats in front of it pull the range in). This is the case of two friends whose blobs merge into
///   one (the centroid lies between them, each projects into the box) and of a friend cut by the frame's edge (its
///   centroid is pulled inward; it projects just outside the frame, within its half-span of the box).
pub fn friend_or_foe(
    s: &Sighting,
    cam: &Camera,
    friends: &[Friend],
    cfg: &DetectionConfig,
    friend_span: f64,
) -> bool {
    let half_span = 0.5 * friend_span as f32;
    let as_detection = s.detection(0, false);
    friends.iter().any(|f| {
        if as_detection.friend_distance2(f, half_span as f64) <= cfg.friend_gate_chi2 {
            return true;
        }
        let fp = Vec3::new(
            f.position[0] as f32,
            f.position[1] as f32,
            f.position[2] as f32,
        );
        let var = (f.sigma as f32).powi(2);
        let q = cam.to_camera(fp);
        if q.z <= 0.05 {
            return false;
        }
        let (u, v) = cam.project(q);
        let grow = (half_span + 3.0 * f.sigma as f32) * cam.fx / q.z + 1.0;
        let [x0, y0, x1, y1] = s.bbox;
        let inside = u >= x0 - grow && u <= x1 + grow && v >= y0 - grow && v <= y1 + grow;
        let depth = fp.distance(cam.centre());
        let tol = 3.0 * (s.sigma_range.powi(2) + var).sqrt() + half_span;
        // Nearer is allowed for a friend close by: translucent splats in front of it (a tree it flies by) pull the
        // blob's range in, never out. Farther off, a blob well in front of a friend is something else.
        // A masked range is the surface's in front: the friend only has to lie behind it.
        let nearer_ok = s.masked || (depth as f64) <= cfg.friend_nearer_within_m;
        inside && s.range <= depth + tol && (nearer_ok || s.range >= depth - tol)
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
            bbox: [u - 2.0, v - 2.0, u + 2.0, v + 2.0],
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

    fn camera() -> Camera {
        Camera::look_at(
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::Z,
            Intrinsics::from_fov(256, 144, 90.0),
        )
        .expect("camera")
    }

    /// The blob a point target of `span` metres at `p` makes in `cam`.
    fn blob_at(cam: &Camera, p: Vec3, span: f32) -> Blob {
        let q = cam.to_camera(p);
        let (u, v) = cam.project(q);
        let r = 0.5 * span * cam.fx / q.z;
        Blob {
            pixels: ((2.0 * r).powi(2).round() as usize).max(1),
            centroid: (u, v),
            range: p.distance(cam.centre()),
            bbox: [u - r, v - r, u + r, v + r],
        }
    }

    fn friend(x: f32, y: f32, z: f32, sigma: f64) -> Friend {
        Friend {
            position: [x as f64, y as f64, z as f64],
            sigma,
        }
    }

    #[test]
    fn friends_are_told_apart_within_both_uncertainties() {
        let cam = camera();
        let cfg = DetectionConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let p = Vec3::new(10.0, 0.0, 0.0);
        let s = sightings(&[blob_at(&cam, p, 0.1)], &cam, &cfg, &mut rng)[0];
        let fof = |fs: &[Friend]| friend_or_foe(&s, &cam, fs, &cfg, 0.1);
        assert!(fof(&[friend(10.2, 0.0, 0.0, 0.05)]), "where the friend is");
        assert!(!fof(&[friend(14.0, 0.0, 0.0, 0.05)]), "4 m behind it");
        assert!(!fof(&[friend(10.0, 3.0, 0.0, 0.05)]), "3 m beside it");
        assert!(
            fof(&[friend(10.0, 3.0, 0.0, 1.5)]),
            "news old enough that 3 m is within its uncertainty"
        );
        assert!(!fof(&[]), "no link, no friend: a foe");
    }

    #[test]
    fn merged_and_edge_cut_friends_are_friends() {
        let cam = camera();
        let cfg = DetectionConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        // Two friends side by side at 2 m merge into one blob whose centroid lies between them.
        let (a, b) = (Vec3::new(2.0, 0.2, 0.0), Vec3::new(2.0, -0.2, 0.0));
        let (ba, bb) = (blob_at(&cam, a, 0.1), blob_at(&cam, b, 0.1));
        let merged = Blob {
            pixels: ba.pixels + bb.pixels,
            centroid: (0.5 * (ba.centroid.0 + bb.centroid.0), ba.centroid.1),
            range: 2.0,
            bbox: [
                ba.bbox[0].min(bb.bbox[0]),
                ba.bbox[1],
                ba.bbox[2].max(bb.bbox[2]),
                ba.bbox[3],
            ],
        };
        let s = sightings(&[merged], &cam, &cfg, &mut rng)[0];
        let fs = [friend(a.x, a.y, a.z, 0.05), friend(b.x, b.y, b.z, 0.05)];
        assert!(friend_or_foe(&s, &cam, &fs, &cfg, 0.1));
        // A friend at 1.5 m whose centre is just outside the left edge: the blob is the sliver inside.
        let edge = Vec3::new(1.5, 1.55, 0.0);
        let (u, v) = cam.project(cam.to_camera(edge));
        assert!(u < 0.0, "{u}");
        let sliver = Blob {
            pixels: 12,
            centroid: (1.0, v),
            range: edge.length(),
            bbox: [0.0, v - 3.0, 2.0, v + 3.0],
        };
        let s = sightings(&[sliver], &cam, &cfg, &mut rng)[0];
        assert!(friend_or_foe(
            &s,
            &cam,
            &[friend(edge.x, edge.y, edge.z, 0.05)],
            &cfg,
            0.1
        ));
        // The same sliver with the friend 3 m farther: not it.
        let far = edge + Vec3::new(3.0, 3.0, 0.0);
        assert!(!friend_or_foe(
            &s,
            &cam,
            &[friend(far.x, far.y, far.z, 0.05)],
            &cfg,
            0.1
        ));
    }

    /// A friend 8 m off seen through a translucent surface 1 m in front of the camera (the blob's range is the
    /// surface's, which the prior map shares): a friend once the range is marked masked, a foe before; a blob
    /// nearer than the prior map (an aircraft in front of the site) is not masked.
    #[test]
    fn a_friend_behind_a_translucent_surface_is_a_friend() {
        let cam = camera();
        let cfg = DetectionConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let p = Vec3::new(8.0, 1.0, 0.5);
        let through = Blob {
            range: 1.0,
            ..blob_at(&cam, p, 0.4)
        };
        let mut s = sightings(&[through], &cam, &cfg, &mut rng);
        let fs = [friend(p.x, p.y, p.z, 0.05)];
        assert!(
            !friend_or_foe(&s[0], &cam, &fs, &cfg, 0.4),
            "range far in front of the friend"
        );
        let (w, h) = (cam.width as usize, cam.height as usize);
        let surface = vec![s[0].range; w * h];
        mark_masked(&mut s, &surface, w);
        assert!(s[0].masked);
        assert!(friend_or_foe(&s[0], &cam, &fs, &cfg, 0.4));
        let mut open = sightings(&[blob_at(&cam, p, 0.4)], &cam, &cfg, &mut rng);
        mark_masked(&mut open, &vec![40.0; w * h], w);
        assert!(!open[0].masked, "the site is 40 m behind it");
    }
}
