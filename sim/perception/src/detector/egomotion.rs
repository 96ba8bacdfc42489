//! The `egomotion` baseline: what a UAV can do with its own frames and no map. Each pixel of the current frame is
//! carried into the UAV's previous frame through the depth it rendered and the known motion between the two poses
//! (back-project along the pixel's ray to the distance seen, project into the previous camera; pixels on the sky
//! are carried by rotation alone); where the colours disagree by more than a threshold, something moved. Two
//! safeguards against false motion: the best match within one pixel of the warped position is taken (sub-pixel
//! misregistration and resampling are not motion), and a pixel the previous frame could not see (something nearer
//! stood in front of that point: a disocclusion, or the old place of a mover) is not compared. A region of changed
//! pixels is a target only where it stands in front of its surroundings in the depth (a false change on the
//! scene's own surface lies at the surface's distance). A camera's first frame has nothing to compare with and
//! gives no blobs.

use std::collections::BTreeMap;

use glam::Vec3;
use splat_render::Camera;
use swarm::perception::{EgoMotionConfig, MotionCue};

use super::{Blob, Detector, DetectorError, FrameInput};
use crate::detect::regions;

/// A UAV's previous frame.
struct Past {
    camera: Camera,
    rgb: Vec<Vec3>,
    distance: Vec<f32>,
}

pub struct EgoMotionDetector {
    cfg: EgoMotionConfig,
    /// Regions larger than this fraction of the frame are scene, not targets (`detection.max_fraction`).
    max_fraction: f32,
    past: BTreeMap<usize, Past>,
}

impl EgoMotionDetector {
    pub fn new(cfg: EgoMotionConfig, max_fraction: f32) -> Self {
        Self {
            cfg,
            max_fraction,
            past: BTreeMap::new(),
        }
    }
}

/// Where pixel `(i, j)` of `cam` (seeing `dist` metres along its ray; 0: sky) lands in `prev`: its pixel
/// coordinates there and the distance from `prev`'s centre to the point (`f32::INFINITY` for the sky); `None`
/// when it is behind `prev`.
fn warp(cam: &Camera, prev: &Camera, i: usize, j: usize, dist: f32) -> Option<(f32, f32, f32)> {
    let dir = cam.ray(i as f32 + 0.5, j as f32 + 0.5);
    let (q, expected) = if dist > 0.0 {
        let x = cam.centre() + dir * dist;
        (prev.to_camera(x), x.distance(prev.centre()))
    } else {
        (prev.rot_cw * dir, f32::INFINITY)
    };
    if q.z <= 1e-3 {
        return None;
    }
    let (u, v) = prev.project(q);
    Some((u, v, expected))
}

/// The changed-pixel mask of `now` against `past`.
fn motion_mask(
    cam: &Camera,
    rgb: &[Vec3],
    dist: &[f32],
    past: &Past,
    cfg: &EgoMotionConfig,
) -> Vec<bool> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let (pw, ph) = (past.camera.width as i64, past.camera.height as i64);
    let mut mask = vec![false; w * h];
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            let Some((u, v, expected)) = warp(cam, &past.camera, i, j, dist[k]) else {
                continue;
            };
            let (pi, pj) = (u.floor() as i64, v.floor() as i64);
            if pi < 0 || pj < 0 || pi >= pw || pj >= ph {
                continue;
            }
            let seen_at = |k: usize| match past.distance[k] {
                d if d > 0.0 => d,
                _ => f32::INFINITY,
            };
            let seen = seen_at((pj * pw + pi) as usize);
            let tol = cfg.occlusion_tolerance;
            // Something nearer stood in front of this point in the previous frame: it was not visible then.
            if seen.is_finite() && seen < expected * (1.0 - tol) {
                continue;
            }
            // Motion only where no pixel near the warped position explains this one.
            let mut explained = false;
            for dj in -1..=1 {
                for di in -1..=1 {
                    let (x, y) = (pi + di, pj + dj);
                    if x < 0 || y < 0 || x >= pw || y >= ph {
                        continue;
                    }
                    let n = (y * pw + x) as usize;
                    let colour = (rgb[k] - past.rgb[n]).abs().max_element() > cfg.colour_threshold;
                    // Seen through: the previous frame looked past this point at something farther.
                    let through = expected.is_finite() && seen_at(n) > expected * (1.0 + tol);
                    let moved = match cfg.cue {
                        MotionCue::Colour => colour,
                        MotionCue::Depth => through,
                        MotionCue::Either => colour || through,
                        MotionCue::Both => colour && through,
                    };
                    if !moved {
                        explained = true;
                    }
                }
            }
            mask[k] = !explained;
        }
    }
    mask
}

/// Whether `blob` stands in front of its surroundings: the median distance of the pixels on the outline one to
/// two pixels outside its box (`dist` row-major, `width` wide; the sky, 0, counts as infinitely far; pixels off the
/// frame are skipped) exceeds its range by more than `margin` of it. A blob without a range (on the sky) or
/// without a surrounding pixel passes.
fn stands_out(blob: &Blob, dist: &[f32], width: usize, margin: f32) -> bool {
    if margin < 0.0 || blob.range <= 0.0 {
        return true;
    }
    let height = (dist.len() / width.max(1)) as i64;
    let [x0, y0, x1, y1] = blob.bbox.map(|v| v as i64);
    let mut ring = Vec::new();
    for pad in 1..=2i64 {
        let (a, b, c, d) = (x0 - pad, y0 - pad, x1 - 1 + pad, y1 - 1 + pad);
        for y in b..=d {
            for x in a..=c {
                let on_outline = x == a || x == c || y == b || y == d;
                if on_outline && x >= 0 && y >= 0 && x < width as i64 && y < height {
                    let v = dist[(y * width as i64 + x) as usize];
                    ring.push(if v > 0.0 { v } else { f32::INFINITY });
                }
            }
        }
    }
    if ring.is_empty() {
        return true;
    }
    ring.sort_by(f32::total_cmp);
    ring[ring.len() / 2] > blob.range * (1.0 + margin)
}

/// The blobs of a changed-pixel `mask` (row-major, `width` wide), on surfaces: changed pixels join a region, and
/// the region grows into its 4-neighbours, only across a distance step under `tol` of the pixel it grows from
/// (so a mover is not joined to the ground behind it, and its parts whose colour did not change, since only its
/// leading edge covers new background, join it); the sky joins only the sky, and with `tol = 0` only changed
/// pixels join. A region over `cap` pixels, or with changed pixels under `min_seed_fraction` of it, is a surface
/// of the scene, not a target (a false change spreading over the continuous ground), and is dropped.
fn surface_blobs(
    mask: &[bool],
    width: usize,
    dist: &[f32],
    tol: f32,
    cap: usize,
    min_seed_fraction: f32,
) -> Vec<Blob> {
    let joins = |k: usize, m: usize| {
        let (d, dm) = (dist[k], dist[m]);
        if d > 0.0 {
            dm > 0.0 && ((dm - d).abs() < tol * d || (tol <= 0.0 && mask[m]))
        } else {
            dm <= 0.0 && mask[m]
        }
    };
    regions(mask, width, dist, joins)
        .into_iter()
        .filter(|(b, seeds)| {
            b.pixels <= cap && *seeds as f32 >= min_seed_fraction * b.pixels as f32
        })
        .map(|(b, _)| b)
        .collect()
}

impl Detector for EgoMotionDetector {
    fn name(&self) -> String {
        "egomotion".into()
    }

    fn detect(&mut self, frames: &[FrameInput<'_>]) -> Result<Vec<Vec<Blob>>, DetectorError> {
        let out = frames
            .iter()
            .map(|f| match self.past.get(&f.uav) {
                Some(p) => {
                    let mask = motion_mask(f.camera, f.rgb, f.distance, p, &self.cfg);
                    let cap = (self.max_fraction * f.rgb.len() as f32) as usize;
                    let width = f.camera.width as usize;
                    let mut blobs = surface_blobs(
                        &mask,
                        width,
                        f.distance,
                        self.cfg.grow_tolerance,
                        cap,
                        self.cfg.min_seed_fraction,
                    );
                    blobs.retain(|b| stands_out(b, f.distance, width, self.cfg.figure_margin));
                    blobs
                }
                None => Vec::new(),
            })
            .collect();
        for f in frames {
            self.past.insert(
                f.uav,
                Past {
                    camera: *f.camera,
                    rgb: f.rgb.to_vec(),
                    distance: f.distance.to_vec(),
                },
            );
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 x 3 blob at pixels (4..7, 4..7) of a 12 x 12 frame whose distances are `inside` on the blob and
    /// `around` elsewhere.
    fn frame(inside: f32, around: f32) -> (Blob, Vec<f32>) {
        let mut dist = vec![around; 144];
        for y in 4..7 {
            for x in 4..7 {
                dist[y * 12 + x] = inside;
            }
        }
        let blob = Blob {
            pixels: 9,
            centroid: (5.5, 5.5),
            range: inside,
            bbox: [4.0, 4.0, 7.0, 7.0],
        };
        (blob, dist)
    }

    #[test]
    fn a_target_stands_in_front_of_its_surroundings_and_a_patch_of_surface_does_not() {
        let (b, d) = frame(10.0, 30.0);
        assert!(stands_out(&b, &d, 12, 0.1), "a body before the far ground");
        let (b, d) = frame(10.0, 0.0);
        assert!(stands_out(&b, &d, 12, 0.1), "a body against the sky");
        let (b, d) = frame(20.0, 20.5);
        assert!(!stands_out(&b, &d, 12, 0.1), "a patch of the ground");
        assert!(stands_out(&b, &d, 12, -1.0), "no test");
        // Only the outline outside the box counts: a nearer surface under most of it hides the body.
        let (b, mut d) = frame(10.0, 30.0);
        for v in d.iter_mut().filter(|v| **v == 30.0).take(100) {
            *v = 9.0;
        }
        assert!(!stands_out(&b, &d, 12, 0.1));
    }
}
