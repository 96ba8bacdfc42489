//! Training samples: a crop of a frame (most of them around an aircraft, since a frame is mostly background),
//! flipped left-right at random and colour-jittered, with its CenterNet targets at stride 4. Weather (fog, dusk)
//! is not faked here: the dataset renders it (`swarmtwin dataset --conditions clear,fog,dusk`), as the camera
//! sees it.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::data::Frame;
use crate::net::STRIDE;

/// Colour jitter, drawn per crop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Jitter {
    /// Brightness gain drawn from `1 ± brightness`.
    pub brightness: f32,
    /// Contrast about the crop's mean drawn from `1 ± contrast`.
    pub contrast: f32,
    /// Per-channel gain drawn from `1 ± channel` (white balance).
    pub channel: f32,
}

impl Default for Jitter {
    fn default() -> Self {
        Self {
            brightness: 0.2,
            contrast: 0.2,
            channel: 0.08,
        }
    }
}

/// One sample: its input, planar `[3, h, w]` RGB in 0..1, and its targets.
pub struct Sample {
    pub input: Vec<f32>,
    pub targets: Targets,
}

/// What a crop is cut with.
pub struct CropSpec<'a> {
    pub frame: &'a Frame,
    /// The frame's size.
    pub frame_size: (u32, u32),
    /// The crop's size (multiples of 8, at most the frame's).
    pub crop: (u32, u32),
    /// Centre the crop near a box (when the frame has one) rather than anywhere.
    pub positive: bool,
    pub flip: bool,
    pub jitter: Jitter,
    /// Boxes less visible than this are not targets (the aircraft is hidden behind the site).
    pub min_visibility: f32,
}

/// Cut, augment and label one crop.
pub fn sample(spec: &CropSpec<'_>, rng: &mut impl Rng) -> Sample {
    let (fw, fh) = spec.frame_size;
    let (cw, ch) = spec.crop;
    let (max_x, max_y) = (fw - cw, fh - ch);
    let targets: Vec<&crate::data::GtBox> = spec
        .frame
        .boxes
        .iter()
        .filter(|b| b.visibility >= spec.min_visibility)
        .collect();
    let (x0, y0) = if spec.positive && !targets.is_empty() {
        let b = targets[rng.random_range(0..targets.len())];
        let (cx, cy) = (b.bbox[0] + 0.5 * b.bbox[2], b.bbox[1] + 0.5 * b.bbox[3]);
        // The box centre lands anywhere in the crop's inner 80 %.
        let ux = rng.random_range(0.1..0.9) * cw as f32;
        let uy = rng.random_range(0.1..0.9) * ch as f32;
        (
            ((cx - ux).round().max(0.0) as u32).min(max_x),
            ((cy - uy).round().max(0.0) as u32).min(max_y),
        )
    } else {
        (rng.random_range(0..=max_x), rng.random_range(0..=max_y))
    };
    let flip = spec.flip && rng.random_bool(0.5);
    let j = spec.jitter;
    let gain = 1.0 + rng.random_range(-1.0..=1.0) * j.brightness;
    let contrast = 1.0 + rng.random_range(-1.0..=1.0) * j.contrast;
    let channel: [f32; 3] = std::array::from_fn(|_| 1.0 + rng.random_range(-1.0..=1.0) * j.channel);
    let n = (cw * ch) as usize;
    let mut input = vec![0.0f32; 3 * n];
    for y in 0..ch {
        for x in 0..cw {
            let sx = if flip { x0 + cw - 1 - x } else { x0 + x };
            let p = (((y0 + y) * fw + sx) * 3) as usize;
            for c in 0..3 {
                input[c * n + (y * cw + x) as usize] = spec.frame.rgb[p + c] as f32 / 255.0;
            }
        }
    }
    let mean = input.iter().sum::<f32>() / input.len() as f32;
    for c in 0..3 {
        for v in &mut input[c * n..(c + 1) * n] {
            *v = (((*v - mean) * contrast + mean) * gain * channel[c]).clamp(0.0, 1.0);
        }
    }
    let boxes: Vec<[f32; 4]> = targets
        .iter()
        .map(|b| {
            let [bx, by, bw, bh] = b.bbox;
            let x = if flip {
                (x0 + cw) as f32 - (bx + bw)
            } else {
                bx - x0 as f32
            };
            [x, by - y0 as f32, bw, bh]
        })
        .collect();
    Sample {
        input,
        targets: targets_for(&boxes, cw as usize / STRIDE, ch as usize / STRIDE),
    }
}

/// The CenterNet targets of `boxes` (crop pixels) on a `gw x gh` grid.
pub struct Targets {
    /// `[1, gh, gw]` heatmap target: a Gaussian per box, 1 at its centre cell.
    pub heat: Vec<f32>,
    /// `[2, gh, gw]`: the box centre from the cell's corner (cells), where `regress` > 0.
    pub offset: Vec<f32>,
    /// `[2, gh, gw]`: log width and height (pixels), where `regress` > 0.
    pub size: Vec<f32>,
    /// `[1, gh, gw]`: 1 at centre cells.
    pub centre: Vec<f32>,
    /// `[1, gh, gw]`: the weight of each cell's offset and size targets (the Gaussian near a centre, 1 at it).
    pub regress: Vec<f32>,
}

/// The smallest box side a size target takes (pixels): log of a sub-pixel sliver is noise.
const MIN_SIDE_PX: f32 = 0.5;
/// Cells whose Gaussian is at least this regress their box too.
const REGRESS_MIN: f32 = 0.3;

pub fn targets_for(boxes: &[[f32; 4]], gw: usize, gh: usize) -> Targets {
    let cells = gw * gh;
    let mut t = Targets {
        heat: vec![0.0; cells],
        offset: vec![0.0; 2 * cells],
        size: vec![0.0; 2 * cells],
        centre: vec![0.0; cells],
        regress: vec![0.0; cells],
    };
    // Which box a cell regresses: the one whose Gaussian is highest there.
    let mut owner = vec![0.0f32; cells];
    let s = STRIDE as f32;
    for &[x, y, w, h] in boxes {
        let (cx, cy) = ((x + 0.5 * w) / s, (y + 0.5 * h) / s);
        if cx < 0.0 || cy < 0.0 || cx >= gw as f32 || cy >= gh as f32 {
            continue;
        }
        let (gx, gy) = (cx.floor() as usize, cy.floor() as usize);
        // An elliptic Gaussian a sixth of the box in cells, at least half a cell.
        let (sx, sy) = ((w / s / 6.0).max(0.5), (h / s / 6.0).max(0.5));
        let (rx, ry) = ((3.0 * sx).ceil() as i64, (3.0 * sy).ceil() as i64);
        let (lw, lh) = (w.max(MIN_SIDE_PX).ln(), h.max(MIN_SIDE_PX).ln());
        for yy in (gy as i64 - ry).max(0)..=(gy as i64 + ry).min(gh as i64 - 1) {
            for xx in (gx as i64 - rx).max(0)..=(gx as i64 + rx).min(gw as i64 - 1) {
                let (dx, dy) = ((xx - gx as i64) as f32, (yy - gy as i64) as f32);
                let g = (-(dx * dx / (2.0 * sx * sx) + dy * dy / (2.0 * sy * sy))).exp();
                let k = yy as usize * gw + xx as usize;
                t.heat[k] = t.heat[k].max(g);
                // Cells near the centre regress the box from where they are (TTFNet's dense regression: many
                // samples per aircraft instead of one), weighted by the Gaussian.
                if g >= REGRESS_MIN && g > owner[k] {
                    owner[k] = g;
                    t.regress[k] = g;
                    t.offset[k] = cx - xx as f32;
                    t.offset[cells + k] = cy - yy as f32;
                    t.size[k] = lw;
                    t.size[cells + k] = lh;
                }
            }
        }
        let k = gy * gw + gx;
        t.centre[k] = 1.0;
        t.heat[k] = 1.0;
        owner[k] = f32::INFINITY;
        t.regress[k] = 1.0;
        t.offset[k] = cx - gx as f32;
        t.offset[cells + k] = cy - gy as f32;
        t.size[k] = lw;
        t.size[cells + k] = lh;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::GtBox;
    use rand::SeedableRng;

    #[test]
    fn a_box_becomes_a_peak_at_its_centre_cell_with_its_offset_and_size() {
        let t = targets_for(&[[10.0, 6.0, 8.0, 2.0]], 8, 6);
        // Centre (14, 7) px -> (3.5, 1.75) cells.
        let k = 8 + 3;
        assert_eq!(t.heat[k], 1.0);
        assert_eq!(t.centre[k], 1.0);
        assert_eq!(t.centre.iter().sum::<f32>(), 1.0);
        assert_eq!(t.regress[k], 1.0);
        assert!((t.offset[k] - 0.5).abs() < 1e-6 && (t.offset[48 + k] - 0.75).abs() < 1e-6);
        assert!((t.size[k] - 8f32.ln()).abs() < 1e-6 && (t.size[48 + k] - 2f32.ln()).abs() < 1e-6);
        assert!(t.heat[k + 1] > 0.0 && t.heat[k + 1] < 1.0);
    }

    #[test]
    fn a_flipped_positive_crop_keeps_its_box_on_the_aircraft() {
        // A white 6x2 px aircraft on black at (40, 20) in a 64x48 frame.
        let (fw, fh) = (64u32, 48u32);
        let mut rgb = vec![0u8; (fw * fh * 3) as usize];
        for y in 20..22 {
            for x in 40..46 {
                let p = ((y * fw + x) * 3) as usize;
                rgb[p..p + 3].copy_from_slice(&[255, 255, 255]);
            }
        }
        let frame = Frame {
            id: 1,
            file: "f.png".into(),
            depth_file: None,
            condition: "clear".into(),
            rgb,
            boxes: vec![GtBox {
                id: 1,
                bbox: [40.0, 20.0, 6.0, 2.0],
                area: 12.0,
                distance_m: 10.0,
                visibility: 1.0,
            }],
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20 {
            let s = sample(
                &CropSpec {
                    frame: &frame,
                    frame_size: (fw, fh),
                    crop: (32, 24),
                    positive: true,
                    flip: true,
                    jitter: Jitter::default(),
                    min_visibility: 0.25,
                },
                &mut rng,
            );
            let (gw, n) = (8usize, 32 * 24);
            let t = &s.targets;
            let k = t.centre.iter().position(|&c| c == 1.0).expect("a centre");
            let (cx, cy) = (
                ((k % gw) as f32 + t.offset[k]) * 4.0,
                ((k / gw) as f32 + t.offset[48 + k]) * 4.0,
            );
            // The brightest pixel of the crop is at the labelled centre.
            let (px, py) = (cx.floor() as usize, cy.floor() as usize);
            assert!(s.input[py * 32 + px] > 0.5, "no aircraft at ({cx}, {cy})");
            assert!(s.input[..n].iter().filter(|&&v| v > 0.5).count() == 12);
        }
    }
}
