//! Standard multi-object tracking metrics of a run's threat picture against the disturbances' true positions, as
//! TrackEval (Luiten et al.) defines them, so that a camera run's tracking is scored the way the field scores
//! trackers: HOTA with DetA and AssA (Luiten et al., IJCV 2021; the mean over the localisation thresholds
//! α = 0.05, 0.10, …, 0.95), CLEAR MOT (MOTA, MOTP, ID switches, fragmentations, mostly tracked / lost; Bernardin &
//! Stiefelhagen 2008) and the identity metrics (IDF1; Ristani et al. 2016), the last two at a similarity of 0.5.
//!
//! Points, not boxes: the similarity of a true position and an estimate `d` apart is `max(0, 1 − d / d_max)`
//! (`d_max` = `match_distance`), so CLEAR and IDF1 match within `d_max / 2`. Each frame is one swarm step: the
//! disturbances within `range` of the nearest UAV are the ground truth, the picture's live threats the tracker's
//! output (their ids are the threat entries, so a lost threat found again under a new track is no ID switch: the
//! swarm's decisions follow the entry). Optimal assignments are scipy's (the `lsap` crate is its port), so the
//! figures equal TrackEval's on the same sequence (a test checks them to 1e-6).

use serde::{Deserialize, Serialize};

use crate::vec3::{V3, norm, sub};

/// One frame: the true objects and the tracker's estimates, each `(id, position)`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    pub t: f64,
    pub gt: Vec<(usize, V3)>,
    pub tracks: Vec<(usize, V3)>,
}

/// A whole sequence as `swarmtwin eval-tracks` reads it and camera runs write it (`tracks.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Sequence {
    /// `d_max` of the similarity (metres).
    pub match_distance_m: f64,
    pub frames: Vec<Frame>,
}

/// The scores of one sequence (TrackEval's field names in the comments).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TrackingScores {
    /// `HOTA`, `DetA`, `AssA`, `LocA`: means over the 19 α thresholds.
    pub hota: f64,
    pub deta: f64,
    pub assa: f64,
    pub loca: f64,
    /// `MOTA`, `MOTP` (mean similarity of the matches), `IDSW`, `Frag`, `MT`, `ML`, `CLR_TP`/`FN`/`FP`.
    pub mota: f64,
    pub motp: f64,
    pub id_switches: u64,
    pub fragmentations: u64,
    pub mostly_tracked: u64,
    pub mostly_lost: u64,
    pub true_positives: u64,
    pub false_negatives: u64,
    pub false_positives: u64,
    /// `IDF1`, `IDTP`, `IDFN`, `IDFP`.
    pub idf1: f64,
    pub idtp: u64,
    pub idfn: u64,
    pub idfp: u64,
    pub frames: usize,
    pub gt_ids: usize,
    pub tracker_ids: usize,
}

const EPS: f64 = f64::EPSILON;

/// A frame with ids relabelled `0..n` and the similarity matrix `gt × tracks`, row-major.
struct Dense {
    gt: Vec<usize>,
    tr: Vec<usize>,
    sim: Vec<f64>,
}

impl Dense {
    fn at(&self, i: usize, j: usize) -> f64 {
        self.sim[i * self.tr.len() + j]
    }
}

/// Ids in order of their value, relabelled `0..n` (TrackEval's `np.unique` relabelling).
fn relabel<'a>(ids: impl Iterator<Item = &'a usize>) -> std::collections::BTreeMap<usize, usize> {
    let set: std::collections::BTreeSet<usize> = ids.copied().collect();
    set.into_iter().enumerate().map(|(k, id)| (id, k)).collect()
}

/// Optimal assignment maximising (or minimising) `cost` (`nr × nc`, row-major): the matched (row, column) pairs.
fn assign(nr: usize, nc: usize, cost: &[f64], maximize: bool) -> Vec<(usize, usize)> {
    if nr == 0 || nc == 0 {
        return Vec::new();
    }
    let (rows, cols) = lsap::solve(nr, nc, &cost.to_vec(), maximize).expect("finite costs");
    rows.into_iter().zip(cols).collect()
}

/// Score a sequence.
pub fn score(seq: &Sequence) -> TrackingScores {
    score_frames(seq.match_distance_m, &seq.frames)
}

/// Score `frames` at similarity `d_max` = `match_distance` (a run's log, without copying it into a [`Sequence`]).
pub fn score_frames(match_distance: f64, frames: &[Frame]) -> TrackingScores {
    let d_max = match_distance.max(1e-9);
    let gmap = relabel(frames.iter().flat_map(|f| f.gt.iter().map(|(i, _)| i)));
    let tmap = relabel(frames.iter().flat_map(|f| f.tracks.iter().map(|(i, _)| i)));
    let frames: Vec<Dense> = frames
        .iter()
        .map(|f| Dense {
            gt: f.gt.iter().map(|(i, _)| gmap[i]).collect(),
            tr: f.tracks.iter().map(|(i, _)| tmap[i]).collect(),
            sim: f
                .gt
                .iter()
                .flat_map(|(_, g)| {
                    f.tracks
                        .iter()
                        .map(move |(_, p)| (1.0 - norm(sub(*g, *p)) / d_max).max(0.0))
                })
                .collect(),
        })
        .collect();
    let mut c = Counts {
        ng: gmap.len(),
        nt: tmap.len(),
        n_gt: frames.iter().map(|f| f.gt.len()).sum(),
        n_tr: frames.iter().map(|f| f.tr.len()).sum(),
        gt_count: vec![0.0; gmap.len()],
        tr_count: vec![0.0; tmap.len()],
    };
    for f in &frames {
        for &g in &f.gt {
            c.gt_count[g] += 1.0;
        }
        for &t in &f.tr {
            c.tr_count[t] += 1.0;
        }
    }
    let mut out = TrackingScores {
        frames: frames.len(),
        gt_ids: c.ng,
        tracker_ids: c.nt,
        ..Default::default()
    };
    hota(&frames, &c, &mut out);
    clear(&frames, &c, &mut out);
    identity(&frames, &c, &mut out);
    out
}

/// The sequence's sizes: ids, detections, and detections per id.
struct Counts {
    ng: usize,
    nt: usize,
    n_gt: usize,
    n_tr: usize,
    gt_count: Vec<f64>,
    tr_count: Vec<f64>,
}

fn hota(frames: &[Dense], c: &Counts, out: &mut TrackingScores) {
    let (ng, nt, gt_count, tr_count) = (c.ng, c.nt, &c.gt_count, &c.tr_count);
    let (n_gt, n_tr) = (c.n_gt, c.n_tr);
    let alphas: Vec<f64> = (1..=19).map(|k| 0.05 * k as f64).collect();
    let na = alphas.len();
    let (mut tp, mut fn_, mut fp, mut loca) =
        (vec![0.0; na], vec![0.0; na], vec![0.0; na], vec![0.0; na]);
    let mut ass = vec![0.0; na];
    if n_tr == 0 || n_gt == 0 {
        // TrackEval: everything missed (or everything false), LocA 1, AssA 0.
        out.loca = 1.0;
        return;
    }
    let mut potential = vec![0.0; ng * nt];
    for f in frames {
        let (r, c) = (f.gt.len(), f.tr.len());
        let row: Vec<f64> = (0..r).map(|i| (0..c).map(|j| f.at(i, j)).sum()).collect();
        let col: Vec<f64> = (0..c).map(|j| (0..r).map(|i| f.at(i, j)).sum()).collect();
        for i in 0..r {
            for j in 0..c {
                let s = f.at(i, j);
                let denom = col[j] + row[i] - s;
                if denom > EPS {
                    potential[f.gt[i] * nt + f.tr[j]] += s / denom;
                }
            }
        }
    }
    let align: Vec<f64> = (0..ng * nt)
        .map(|k| potential[k] / (gt_count[k / nt] + tr_count[k % nt] - potential[k]))
        .collect();
    let mut matches = vec![vec![0.0; ng * nt]; na];
    for f in frames {
        let (r, c) = (f.gt.len(), f.tr.len());
        if r == 0 || c == 0 {
            for a in 0..na {
                fp[a] += c as f64;
                fn_[a] += r as f64;
            }
            continue;
        }
        let score: Vec<f64> = (0..r * c)
            .map(|k| align[f.gt[k / c] * nt + f.tr[k % c]] * f.sim[k])
            .collect();
        let m = assign(r, c, &score, true);
        for (a, &alpha) in alphas.iter().enumerate() {
            let ok: Vec<&(usize, usize)> = m
                .iter()
                .filter(|(i, j)| f.at(*i, *j) >= alpha - EPS)
                .collect();
            tp[a] += ok.len() as f64;
            fn_[a] += (r - ok.len()) as f64;
            fp[a] += (c - ok.len()) as f64;
            for &&(i, j) in &ok {
                loca[a] += f.at(i, j);
                matches[a][f.gt[i] * nt + f.tr[j]] += 1.0;
            }
        }
    }
    let (mut h, mut d, mut aa, mut l) = (0.0, 0.0, 0.0, 0.0);
    for a in 0..na {
        let mc = &matches[a];
        let s: f64 = (0..ng * nt)
            .map(|k| {
                let denom = (gt_count[k / nt] + tr_count[k % nt] - mc[k]).max(1.0);
                mc[k] * (mc[k] / denom)
            })
            .sum();
        ass[a] = s / tp[a].max(1.0);
        let det = tp[a] / (tp[a] + fn_[a] + fp[a]).max(1.0);
        h += (det * ass[a]).sqrt();
        d += det;
        aa += ass[a];
        l += loca[a].max(1e-10) / tp[a].max(1e-10);
    }
    let n = na as f64;
    out.hota = h / n;
    out.deta = d / n;
    out.assa = aa / n;
    out.loca = l / n;
}

fn clear(frames: &[Dense], c: &Counts, out: &mut TrackingScores) {
    let (ng, n_gt, n_tr) = (c.ng, c.n_gt, c.n_tr);
    const THRESHOLD: f64 = 0.5;
    if n_tr == 0 {
        out.false_negatives = n_gt as u64;
        out.mostly_lost = ng as u64;
        return;
    }
    if n_gt == 0 {
        // TrackEval returns before its final fields: MOTA stays 0.
        out.false_positives = n_tr as u64;
        return;
    }
    let mut gt_count = vec![0u64; ng];
    let mut matched_count = vec![0u64; ng];
    let mut frag = vec![0u64; ng];
    let mut prev: Vec<Option<usize>> = vec![None; ng];
    let mut prev_step: Vec<Option<usize>> = vec![None; ng];
    let (mut tp, mut fn_, mut fp, mut idsw, mut motp) = (0u64, 0u64, 0u64, 0u64, 0.0);
    for f in frames {
        let (r, c) = (f.gt.len(), f.tr.len());
        if r == 0 {
            fp += c as u64;
            continue;
        }
        if c == 0 {
            fn_ += r as u64;
            for &g in &f.gt {
                gt_count[g] += 1;
            }
            continue;
        }
        let score: Vec<f64> = (0..r * c)
            .map(|k| {
                let (i, j) = (k / c, k % c);
                let s = f.sim[k];
                if s < THRESHOLD - EPS {
                    0.0
                } else {
                    1000.0 * (prev_step[f.gt[i]] == Some(f.tr[j])) as u8 as f64 + s
                }
            })
            .collect();
        let m: Vec<(usize, usize)> = assign(r, c, &score, true)
            .into_iter()
            .filter(|&(i, j)| score[i * c + j] > EPS)
            .collect();
        for &(i, j) in &m {
            let (g, t) = (f.gt[i], f.tr[j]);
            if prev[g].is_some_and(|p| p != t) {
                idsw += 1;
            }
        }
        for &g in &f.gt {
            gt_count[g] += 1;
        }
        let was: Vec<bool> = prev_step.iter().map(Option::is_none).collect();
        prev_step.iter_mut().for_each(|p| *p = None);
        for &(i, j) in &m {
            let (g, t) = (f.gt[i], f.tr[j]);
            matched_count[g] += 1;
            prev[g] = Some(t);
            prev_step[g] = Some(t);
        }
        for g in 0..ng {
            if was[g] && prev_step[g].is_some() {
                frag[g] += 1;
            }
        }
        tp += m.len() as u64;
        fn_ += (r - m.len()) as u64;
        fp += (c - m.len()) as u64;
        motp += m.iter().map(|&(i, j)| f.at(i, j)).sum::<f64>();
    }
    let ratios: Vec<f64> = (0..ng)
        .filter(|&g| gt_count[g] > 0)
        .map(|g| matched_count[g] as f64 / gt_count[g] as f64)
        .collect();
    let mt = ratios.iter().filter(|&&x| x > 0.8).count() as u64;
    let pt = ratios.iter().filter(|&&x| x >= 0.2).count() as u64 - mt;
    out.mostly_tracked = mt;
    out.mostly_lost = ng as u64 - mt - pt;
    out.fragmentations = frag.iter().filter(|&&k| k > 0).map(|k| k - 1).sum();
    out.id_switches = idsw;
    out.true_positives = tp;
    out.false_negatives = fn_;
    out.false_positives = fp;
    out.motp = motp / (tp as f64).max(1.0);
    out.mota = (tp as f64 - fp as f64 - idsw as f64) / ((tp + fn_) as f64).max(1.0);
}

fn identity(frames: &[Dense], c: &Counts, out: &mut TrackingScores) {
    let (ng, nt, gt_count, tr_count) = (c.ng, c.nt, &c.gt_count, &c.tr_count);
    let (n_gt, n_tr) = (c.n_gt, c.n_tr);
    const THRESHOLD: f64 = 0.5;
    let (idtp, idfn, idfp) = if n_tr == 0 {
        (0, n_gt as u64, 0)
    } else if n_gt == 0 {
        (0, 0, n_tr as u64)
    } else {
        let mut potential = vec![0.0; ng * nt];
        for f in frames {
            for (i, &g) in f.gt.iter().enumerate() {
                for (j, &t) in f.tr.iter().enumerate() {
                    if f.at(i, j) >= THRESHOLD {
                        potential[g * nt + t] += 1.0;
                    }
                }
            }
        }
        // The (gt + dummy) × (tracker + dummy) cost of TrackEval's Identity metric.
        let n = ng + nt;
        let (mut fp_mat, mut fn_mat) = (vec![0.0; n * n], vec![0.0; n * n]);
        for r in ng..n {
            for c in 0..nt {
                fp_mat[r * n + c] = 1e10;
            }
        }
        for r in 0..ng {
            for c in nt..n {
                fn_mat[r * n + c] = 1e10;
            }
        }
        for g in 0..ng {
            for c in 0..nt {
                fn_mat[g * n + c] = gt_count[g];
            }
            fn_mat[g * n + nt + g] = gt_count[g];
        }
        for t in 0..nt {
            for r in 0..ng {
                fp_mat[r * n + t] = tr_count[t];
            }
            fp_mat[(t + ng) * n + t] = tr_count[t];
        }
        for g in 0..ng {
            for t in 0..nt {
                fn_mat[g * n + t] -= potential[g * nt + t];
                fp_mat[g * n + t] -= potential[g * nt + t];
            }
        }
        let cost: Vec<f64> = fn_mat.iter().zip(&fp_mat).map(|(a, b)| a + b).collect();
        let m = assign(n, n, &cost, false);
        let idfn: f64 = m.iter().map(|&(r, c)| fn_mat[r * n + c]).sum();
        let idfp: f64 = m.iter().map(|&(r, c)| fp_mat[r * n + c]).sum();
        let total: f64 = gt_count.iter().sum();
        ((total - idfn) as u64, idfn as u64, idfp as u64)
    };
    out.idtp = idtp;
    out.idfn = idfn;
    out.idfp = idfp;
    out.idf1 = idtp as f64 / (idtp as f64 + 0.5 * idfp as f64 + 0.5 * idfn as f64).max(1.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64, gt: &[(usize, f64)], tracks: &[(usize, f64)]) -> Frame {
        Frame {
            t,
            gt: gt.iter().map(|&(i, x)| (i, [x, 0.0, 0.0])).collect(),
            tracks: tracks.iter().map(|&(i, x)| (i, [x, 0.0, 0.0])).collect(),
        }
    }

    #[test]
    fn a_perfect_tracker_scores_one() {
        let seq = Sequence {
            match_distance_m: 2.0,
            frames: (0..10)
                .map(|k| frame(k as f64, &[(3, 0.0), (7, 10.0)], &[(0, 0.0), (1, 10.0)]))
                .collect(),
        };
        let s = score(&seq);
        assert!((s.hota - 1.0).abs() < 1e-12, "{s:?}");
        assert!((s.mota - 1.0).abs() < 1e-12 && (s.idf1 - 1.0).abs() < 1e-12);
        assert_eq!(
            (s.id_switches, s.fragmentations, s.mostly_tracked),
            (0, 0, 2)
        );
    }

    #[test]
    fn a_switch_a_gap_and_a_false_track_are_counted() {
        // Object 0 tracked by 5, then by 6 (an ID switch); object 1 missed at frame 2 (a fragmentation); a false
        // track 9 far from both at frame 3.
        let seq = Sequence {
            match_distance_m: 2.0,
            frames: vec![
                frame(0.0, &[(0, 0.0), (1, 10.0)], &[(5, 0.1), (8, 10.0)]),
                frame(1.0, &[(0, 0.0), (1, 10.0)], &[(5, 0.1), (8, 10.0)]),
                frame(2.0, &[(0, 0.0), (1, 10.0)], &[(6, 0.1)]),
                frame(
                    3.0,
                    &[(0, 0.0), (1, 10.0)],
                    &[(6, 0.1), (8, 10.0), (9, 50.0)],
                ),
            ],
        };
        let s = score(&seq);
        assert_eq!(s.id_switches, 1);
        assert_eq!(s.fragmentations, 1);
        assert_eq!(
            (s.true_positives, s.false_negatives, s.false_positives),
            (7, 1, 1)
        );
        assert!((s.mota - (7.0 - 1.0 - 1.0) / 8.0).abs() < 1e-12);
        // IDF1: 0<->5 (2 frames) or 0<->6 (2), 1<->8 (3): IDTP 5 of 8 true and 8 tracker detections.
        assert_eq!(s.idtp, 5);
        assert!((s.idf1 - 5.0 / 8.0).abs() < 1e-12);
        assert!(s.hota > 0.0 && s.hota < 1.0);
    }

    #[test]
    fn empty_sequences() {
        let s = score(&Sequence {
            match_distance_m: 1.0,
            frames: vec![frame(0.0, &[(0, 0.0)], &[])],
        });
        assert_eq!(
            (s.hota, s.mota, s.idf1, s.false_negatives),
            (0.0, 0.0, 0.0, 1)
        );
    }
}
