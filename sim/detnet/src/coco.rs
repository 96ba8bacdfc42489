//! COCO's bounding-box average precision, as pycocotools' `COCOeval` computes it (the field's reference; the
//! package's tests hold this to it): per image, detections by score (at most `max_dets`) matched greedily to the
//! unmatched ground truth of highest IoU at or above each threshold, ground truth outside the evaluated range
//! ignored (a detection matched to one is neither a hit nor a false alarm), unmatched detections outside the range
//! ignored; then over all images, precision made monotone and read at 101 recall points. A range here is any
//! predicate: COCO's box areas, or a band of distance (a detection's distance is the depth under its centre).

/// One ground-truth box of an image, as the evaluation sees it.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    /// COCO `[x, y, w, h]` (pixels).
    pub bbox: [f32; 4],
    /// Outside the range evaluated (COCO's `_ignore`).
    pub ignore: bool,
}

/// One detection of an image.
#[derive(Debug, Clone, Copy)]
pub struct Found {
    pub bbox: [f32; 4],
    pub score: f32,
    /// Outside the range evaluated: ignored if it matches nothing.
    pub outside: bool,
}

/// One image's boxes.
#[derive(Debug, Clone, Default)]
pub struct ImageBoxes {
    pub truths: Vec<Truth>,
    pub found: Vec<Found>,
}

/// The IoU thresholds of COCO's mAP@[.5:.95].
pub fn iou_thresholds() -> Vec<f64> {
    (0..10).map(|i| 0.5 + 0.05 * i as f64).collect()
}

/// COCO's 101 recall points.
pub fn recall_points() -> Vec<f64> {
    (0..=100).map(|i| i as f64 / 100.0).collect()
}

/// pycocotools' box IoU (no crowd): intersection over union of `[x, y, w, h]` boxes.
pub fn iou(a: [f32; 4], b: [f32; 4]) -> f64 {
    let (a, b) = (a.map(|v| v as f64), b.map(|v| v as f64));
    let w = (a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0]);
    let h = (a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1]);
    if w <= 0.0 || h <= 0.0 {
        return 0.0;
    }
    let i = w * h;
    let u = a[2] * a[3] + b[2] * b[3] - i;
    if u <= 0.0 { 0.0 } else { i / u }
}

/// The result for one range.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Ap {
    /// AP at each threshold of [`iou_thresholds`]; `None` when the range holds no ground truth (COCO's −1).
    pub per_threshold: Vec<Option<f64>>,
    /// Precision at the 101 recall points, IoU 0.5 (for the PR curve).
    pub precision_at_50: Vec<f64>,
    /// Largest recall reached at IoU 0.5.
    pub recall_at_50: f64,
    /// Ground truth that counts.
    pub truths: usize,
}

impl Ap {
    /// mAP@0.5.
    pub fn ap50(&self) -> Option<f64> {
        self.per_threshold[0]
    }

    /// mAP@[.5:.95] (the mean over thresholds that have ground truth).
    pub fn ap(&self) -> Option<f64> {
        let v: Vec<f64> = self.per_threshold.iter().flatten().copied().collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// Per image and threshold: each kept detection's score, whether it matched, whether it is ignored.
struct Matched {
    scores: Vec<f32>,
    hit: Vec<Vec<bool>>,
    ignored: Vec<Vec<bool>>,
    counted_truths: usize,
}

fn match_image(im: &ImageBoxes, thresholds: &[f64], max_dets: usize) -> Option<Matched> {
    if im.truths.is_empty() && im.found.is_empty() {
        return None;
    }
    // Ground truth that counts first (stable), detections by score (stable), at most max_dets.
    let mut g: Vec<&Truth> = im.truths.iter().collect();
    g.sort_by_key(|t| t.ignore);
    let mut d: Vec<&Found> = im.found.iter().collect();
    d.sort_by(|a, b| b.score.total_cmp(&a.score));
    d.truncate(max_dets);
    let ious: Vec<Vec<f64>> = d
        .iter()
        .map(|f| g.iter().map(|t| iou(f.bbox, t.bbox)).collect())
        .collect();
    let mut hit = vec![vec![false; d.len()]; thresholds.len()];
    let mut ignored = vec![vec![false; d.len()]; thresholds.len()];
    for (ti, &thr) in thresholds.iter().enumerate() {
        let mut taken = vec![false; g.len()];
        for (di, f) in d.iter().enumerate() {
            let mut best = thr.min(1.0 - 1e-10);
            let mut m: Option<usize> = None;
            for gi in 0..g.len() {
                if taken[gi] {
                    continue;
                }
                if let Some(mi) = m
                    && !g[mi].ignore
                    && g[gi].ignore
                {
                    break;
                }
                if ious[di][gi] < best {
                    continue;
                }
                best = ious[di][gi];
                m = Some(gi);
            }
            match m {
                Some(gi) => {
                    taken[gi] = true;
                    hit[ti][di] = true;
                    ignored[ti][di] = g[gi].ignore;
                }
                None => ignored[ti][di] = f.outside,
            }
        }
    }
    Some(Matched {
        scores: d.iter().map(|f| f.score).collect(),
        hit,
        ignored,
        counted_truths: g.iter().filter(|t| !t.ignore).count(),
    })
}

/// COCO's accumulate for one class, one range and `max_dets` detections per image.
pub fn average_precision(images: &[ImageBoxes], max_dets: usize) -> Ap {
    let thresholds = iou_thresholds();
    let recalls = recall_points();
    let matched: Vec<Matched> = images
        .iter()
        .filter_map(|im| match_image(im, &thresholds, max_dets))
        .collect();
    let npig: usize = matched.iter().map(|m| m.counted_truths).sum();
    // Every image's detections in one list, by score (stable: image order breaks ties, as numpy's mergesort).
    let mut order: Vec<(usize, usize)> = matched
        .iter()
        .enumerate()
        .flat_map(|(i, m)| (0..m.scores.len()).map(move |k| (i, k)))
        .collect();
    order.sort_by(|a, b| matched[b.0].scores[b.1].total_cmp(&matched[a.0].scores[a.1]));
    let mut per_threshold = Vec::new();
    let mut precision_at_50 = vec![0.0; recalls.len()];
    let mut recall_at_50 = 0.0;
    for ti in 0..thresholds.len() {
        if npig == 0 {
            per_threshold.push(None);
            continue;
        }
        let (mut tp, mut fp) = (0usize, 0usize);
        let mut rc = Vec::with_capacity(order.len());
        let mut pr = Vec::with_capacity(order.len());
        for &(i, k) in &order {
            let m = &matched[i];
            if m.ignored[ti][k] {
                // Neither a hit nor a false alarm, but still a point on the curve (COCO keeps it).
            } else if m.hit[ti][k] {
                tp += 1;
            } else {
                fp += 1;
            }
            rc.push(tp as f64 / npig as f64);
            // pycocotools: tp / (tp + fp + eps), so 0 while nothing counts yet.
            pr.push(if tp + fp == 0 {
                0.0
            } else {
                tp as f64 / (tp + fp) as f64
            });
        }
        for j in (1..pr.len()).rev() {
            if pr[j] > pr[j - 1] {
                pr[j - 1] = pr[j];
            }
        }
        let mut q = vec![0.0; recalls.len()];
        for (ri, &r) in recalls.iter().enumerate() {
            // numpy.searchsorted(rc, r, side="left").
            let pi = rc.partition_point(|&x| x < r);
            if pi < pr.len() {
                q[ri] = pr[pi];
            } else {
                break;
            }
        }
        if ti == 0 {
            precision_at_50 = q.clone();
            recall_at_50 = rc.last().copied().unwrap_or(0.0);
        }
        per_threshold.push(Some(q.iter().sum::<f64>() / q.len() as f64));
    }
    Ap {
        per_threshold,
        precision_at_50,
        recall_at_50,
        truths: npig,
    }
}

/// Precision and recall at IoU 0.5 of every detection given (all of them, however many per image): `None` when
/// nothing counts (no ground truth in range).
pub fn precision_recall_at_50(images: &[ImageBoxes]) -> Option<(f64, f64)> {
    let (mut tp, mut fp, mut npig) = (0usize, 0usize, 0usize);
    for m in images
        .iter()
        .filter_map(|im| match_image(im, &[0.5], usize::MAX))
    {
        npig += m.counted_truths;
        for k in 0..m.scores.len() {
            if m.ignored[0][k] {
                continue;
            }
            if m.hit[0][k] {
                tp += 1;
            } else {
                fp += 1;
            }
        }
    }
    (npig > 0).then(|| {
        let p = if tp + fp == 0 {
            1.0
        } else {
            tp as f64 / (tp + fp) as f64
        };
        (p, tp as f64 / npig as f64)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(b: [f32; 4]) -> Truth {
        Truth {
            bbox: b,
            ignore: false,
        }
    }
    fn f(b: [f32; 4], score: f32) -> Found {
        Found {
            bbox: b,
            score,
            outside: false,
        }
    }

    #[test]
    fn perfect_detections_score_one_and_a_miss_halves_recall() {
        let images = vec![
            ImageBoxes {
                truths: vec![t([0.0, 0.0, 10.0, 10.0])],
                found: vec![f([0.0, 0.0, 10.0, 10.0], 0.9)],
            },
            ImageBoxes {
                truths: vec![t([5.0, 5.0, 4.0, 4.0])],
                found: vec![f([5.0, 5.0, 4.0, 4.0], 0.8)],
            },
        ];
        let ap = average_precision(&images, 100);
        assert_eq!(ap.ap50(), Some(1.0));
        assert_eq!(ap.ap(), Some(1.0));
        let mut missed = images.clone();
        missed[1].found.clear();
        let ap = average_precision(&missed, 100);
        // Precision 1 up to recall 0.5 (51 of 101 points), 0 after.
        assert!((ap.ap50().unwrap() - 51.0 / 101.0).abs() < 1e-12);
        assert_eq!(ap.recall_at_50, 0.5);
    }

    #[test]
    fn a_higher_scored_false_alarm_costs_precision_and_ignored_truth_costs_nothing() {
        let images = vec![ImageBoxes {
            truths: vec![
                t([0.0, 0.0, 10.0, 10.0]),
                Truth {
                    bbox: [50.0, 50.0, 2.0, 2.0],
                    ignore: true,
                },
            ],
            found: vec![
                f([30.0, 30.0, 10.0, 10.0], 0.95),
                f([0.0, 0.0, 10.0, 10.0], 0.9),
                f([50.0, 50.0, 2.0, 2.0], 0.99),
            ],
        }];
        let ap = average_precision(&images, 100);
        // The detection on the ignored box is neither; the false alarm first: precision 0.5 at recall 1.
        assert!((ap.ap50().unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(ap.truths, 1);
        // IoU of a box shifted by a quarter of its width: 0.75 / 1.25 = 0.6.
        assert!((iou([0.0, 0.0, 4.0, 4.0], [1.0, 0.0, 4.0, 4.0]) - 0.6).abs() < 1e-12);
    }
}
