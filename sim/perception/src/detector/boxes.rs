//! Boxes in image pixels, non-maximum suppression, and the one conversion of a box into a [`Blob`] (centroid: the
//! box centre; range: from the depth buffer inside the box), so that box detectors feed the same sightings, noise
//! and friend-or-foe as pixel detectors.

use super::Blob;

/// An axis-aligned box in image pixels (`x` right, `y` down, pixel `i` covering `[i, i + 1)`), with a score and a
/// class index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelBox {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
    pub score: f32,
    pub class: usize,
}

impl PixelBox {
    pub fn area(&self) -> f32 {
        (self.x1 - self.x0).max(0.0) * (self.y1 - self.y0).max(0.0)
    }

    /// Intersection over union (0 when either is empty).
    pub fn iou(&self, o: &PixelBox) -> f32 {
        let w = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0.0);
        let h = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0.0);
        let inter = w * h;
        let union = self.area() + o.area() - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// Why a box is malformed (non-finite, or x1 < x0 / y1 < y0), if it is.
    pub fn problem(&self) -> Option<String> {
        let v = [self.x0, self.y0, self.x1, self.y1, self.score];
        if v.iter().any(|x| !x.is_finite()) {
            return Some(format!("a coordinate or score is not finite: {v:?}"));
        }
        if self.x1 < self.x0 || self.y1 < self.y0 {
            return Some(format!(
                "x1 < x0 or y1 < y0 in [x0, y0, x1, y1] = [{}, {}, {}, {}]",
                self.x0, self.y0, self.x1, self.y1
            ));
        }
        None
    }

    /// Clipped to a `width x height` image; `None` when nothing of it is inside.
    pub fn clipped(&self, width: u32, height: u32) -> Option<PixelBox> {
        let b = PixelBox {
            x0: self.x0.clamp(0.0, width as f32),
            y0: self.y0.clamp(0.0, height as f32),
            x1: self.x1.clamp(0.0, width as f32),
            y1: self.y1.clamp(0.0, height as f32),
            ..*self
        };
        (b.x1 > b.x0 && b.y1 > b.y0).then_some(b)
    }
}

/// Greedy non-maximum suppression per class: best score first (ties: earlier first), a box is dropped when it
/// overlaps a kept box of its class by more than `iou`. Kept boxes in score order.
pub fn nms(mut boxes: Vec<PixelBox>, iou: f32) -> Vec<PixelBox> {
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&a, &b| boxes[b].score.total_cmp(&boxes[a].score).then(a.cmp(&b)));
    let mut kept: Vec<PixelBox> = Vec::new();
    for i in order {
        let b = boxes[i];
        if kept.iter().all(|k| k.class != b.class || k.iou(&b) <= iou) {
            kept.push(b);
        }
    }
    boxes.clear();
    kept
}

/// A box as a blob: its pixel area (clipped to the image), its centre, and as range the 25th percentile of the
/// positive distances inside it (an aircraft is nearer than what is behind it, and covers only part of its box);
/// `None` when the box is outside the image.
pub fn blob_of_box(b: &PixelBox, width: u32, height: u32, distance: &[f32]) -> Option<Blob> {
    let c = b.clipped(width, height)?;
    let (i0, i1) = (
        c.x0.floor() as usize,
        (c.x1.ceil() as usize).min(width as usize),
    );
    let (j0, j1) = (
        c.y0.floor() as usize,
        (c.y1.ceil() as usize).min(height as usize),
    );
    let mut ds: Vec<f32> = (j0..j1)
        .flat_map(|j| (i0..i1).map(move |i| j * width as usize + i))
        .map(|k| distance[k])
        .filter(|d| *d > 0.0)
        .collect();
    ds.sort_by(f32::total_cmp);
    Some(Blob {
        pixels: (c.area().round() as usize).max(1),
        centroid: (0.5 * (c.x0 + c.x1), 0.5 * (c.y0 + c.y1)),
        range: ds.get(ds.len() / 4).copied().unwrap_or(0.0),
        bbox: [c.x0, c.y0, c.x1, c.y1],
    })
}

/// Every frame's boxes as blobs ([`blob_of_box`]), frame by frame.
pub fn blobs_of_boxes(
    frames: &[super::FrameInput<'_>],
    boxes: Vec<Vec<PixelBox>>,
) -> Vec<Vec<Blob>> {
    frames
        .iter()
        .zip(boxes)
        .map(|(f, bs)| {
            bs.iter()
                .filter_map(|b| blob_of_box(b, f.camera.width, f.camera.height, f.distance))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bx(x0: f32, y0: f32, x1: f32, y1: f32, score: f32, class: usize) -> PixelBox {
        PixelBox {
            x0,
            y0,
            x1,
            y1,
            score,
            class,
        }
    }

    #[test]
    fn iou_of_known_boxes() {
        let a = bx(0.0, 0.0, 2.0, 2.0, 1.0, 0);
        let b = bx(1.0, 0.0, 3.0, 2.0, 1.0, 0);
        assert!((a.iou(&b) - 2.0 / 6.0).abs() < 1e-6);
        assert_eq!(a.iou(&bx(5.0, 5.0, 6.0, 6.0, 1.0, 0)), 0.0);
        assert!((a.iou(&a) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn nms_keeps_the_best_of_overlapping_boxes_per_class() {
        let boxes = vec![
            bx(0.0, 0.0, 10.0, 10.0, 0.6, 0),
            bx(1.0, 1.0, 11.0, 11.0, 0.9, 0), // IoU 0.68 with the first: the first goes
            bx(1.0, 1.0, 11.0, 11.0, 0.5, 1), // another class: kept
            bx(20.0, 0.0, 30.0, 10.0, 0.3, 0),
        ];
        let kept = nms(boxes, 0.45);
        let scores: Vec<f32> = kept.iter().map(|b| b.score).collect();
        assert_eq!(scores, vec![0.9, 0.5, 0.3]);
        assert_eq!(
            nms(
                vec![
                    bx(0.0, 0.0, 10.0, 10.0, 0.6, 0),
                    bx(1.0, 1.0, 11.0, 11.0, 0.9, 0)
                ],
                0.7
            )
            .len(),
            2
        );
    }

    #[test]
    fn a_box_becomes_a_blob_at_its_centre_with_the_near_range() {
        // 4 x 4 image; the box covers columns 1..3, rows 1..3: distances 5 (the body) and 50 (behind).
        let mut dist = vec![50.0f32; 16];
        dist[5] = 5.0;
        dist[6] = 5.0;
        let b = blob_of_box(&bx(1.0, 1.0, 3.0, 3.0, 0.9, 0), 4, 4, &dist).expect("inside");
        assert_eq!(b.pixels, 4);
        assert_eq!(b.centroid, (2.0, 2.0));
        assert_eq!(b.range, 5.0);
        assert!(blob_of_box(&bx(10.0, 10.0, 12.0, 12.0, 0.9, 0), 4, 4, &dist).is_none());
        assert!(bx(1.0, 0.0, 0.0, 1.0, 0.5, 0).problem().is_some());
        assert!(bx(0.0, 0.0, f32::NAN, 1.0, 0.5, 0).problem().is_some());
    }
}
