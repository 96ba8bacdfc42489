//! The fission–fusion algorithm (§6, the paper's Algorithm 1): detect threats near the parent swarm, group them,
//! split off the closest UAVs as a sub-swarm per group, confront (lure/trap), disengage, and fuse back.

use serde::Serialize;

use crate::config::FissionConfig;
use crate::controller::{V3, norm, sub};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Confront,
    Fuse,
    Done,
}

#[derive(Debug, Clone)]
pub struct Subswarm {
    /// 1-based group id (0 is the parent swarm).
    pub id: usize,
    pub members: Vec<usize>,
    pub disturbances: Vec<usize>,
    pub phase: Phase,
    pub t_fission: f64,
    pub t_disengage: Option<f64>,
    pub t_fusion: Option<f64>,
    /// Path length of the sub-swarm centroid since fission (the PPO cost term).
    pub centroid_path: f64,
    pub last_centroid: Option<V3>,
    /// The parent's mean velocity at fission: the reference heading of a lateral lure (kept fixed so the lure
    /// does not chase the parent's own evasive turns).
    pub parent_velocity_at_fission: V3,
}

#[derive(Debug, Clone, Serialize)]
pub struct Event {
    pub t: f64,
    pub kind: &'static str,
    pub group: usize,
    pub members: Vec<usize>,
    pub disturbances: Vec<usize>,
    /// A fission's: whether no disturbance was within `R_c + detect_margin` (+ R_c / 4 for the estimate's error) of
    /// the parent centroid when it happened (for the metrics only; the swarm cannot know).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub false_alarm: Option<bool>,
}

/// Single-linkage grouping of points within `radius`; groups are returned as index lists, each sorted.
pub fn single_linkage(points: &[V3], radius: f64) -> Vec<Vec<usize>> {
    crate::grid::connected_components(points, radius)
}

/// Agglomerative clustering of `points` into `k` groups (at least one point each; fewer points, fewer
/// groups): from singletons, the two groups with the closest centroids merge until `k` remain (ties by the lower
/// indices). Groups are returned as sorted index lists in order of their first index.
pub fn agglomerate(points: &[V3], k: usize) -> Vec<Vec<usize>> {
    let mut groups: Vec<Vec<usize>> = (0..points.len()).map(|i| vec![i]).collect();
    let centroid = |g: &[usize]| -> V3 {
        let mut c = [0.0; 3];
        for &i in g {
            for a in 0..3 {
                c[a] += points[i][a] / g.len() as f64;
            }
        }
        c
    };
    while groups.len() > k.max(1) {
        let mut best = (f64::INFINITY, 0, 1);
        for a in 0..groups.len() {
            for b in a + 1..groups.len() {
                let d = norm(sub(centroid(&groups[a]), centroid(&groups[b])));
                if d < best.0 {
                    best = (d, a, b);
                }
            }
        }
        let merged = groups.remove(best.2);
        groups[best.1].extend(merged);
        groups[best.1].sort_unstable();
    }
    groups.sort();
    groups
}

/// The `n` candidates closest to `point` (ties by index).
pub fn closest(candidates: &[(usize, V3)], point: V3, n: usize) -> Vec<usize> {
    let mut v: Vec<(f64, usize)> = candidates
        .iter()
        .map(|(i, p)| (norm(sub(*p, point)), *i))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    v.into_iter().take(n).map(|e| e.1).collect()
}

/// Whether a confronting sub-swarm may disengage: every disturbance is at least `R_c + margin` from the parent
/// centroid with no parent UAV within `R_p`, or the confrontation has lasted `t_confront_max`.
pub fn may_disengage(
    cfg: &FissionConfig,
    r_c: f64,
    elapsed: f64,
    dist_to_parent: &[f64],
    parent_uav_within_rp: &[bool],
    sub_uav_within_rp: &[bool],
) -> bool {
    let far = dist_to_parent
        .iter()
        .all(|&d| d >= r_c + cfg.disengage_margin);
    let parent_clear = parent_uav_within_rp.iter().all(|&b| !b);
    let sub_clear = !cfg.disengage_requires_sub_clear || sub_uav_within_rp.iter().all(|&b| !b);
    elapsed >= cfg.t_confront_max || (far && parent_clear && sub_clear)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grouping_and_selection() {
        let pts = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [20.0, 0.0, 0.0],
            [8.5, 0.0, 0.0],
        ];
        assert_eq!(single_linkage(&pts, 5.0), vec![vec![0, 1, 3], vec![2]]);
        let cands = [
            (7, [1.0, 0.0, 0.0]),
            (3, [1.0, 0.0, 0.0]),
            (5, [0.5, 0.0, 0.0]),
            (9, [9.0, 0.0, 0.0]),
        ];
        assert_eq!(closest(&cands, [0.0; 3], 3), vec![5, 3, 7]);
    }

    #[test]
    fn agglomerate_merges_the_closest_centroids() {
        let pts = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [30.0, 0.0, 0.0],
        ];
        assert_eq!(agglomerate(&pts, 2), vec![vec![0, 1, 2], vec![3]]);
        assert_eq!(agglomerate(&pts, 3), vec![vec![0, 2], vec![1], vec![3]]);
        assert_eq!(agglomerate(&pts, 9).len(), 4);
        assert_eq!(agglomerate(&pts, 1), vec![vec![0, 1, 2, 3]]);
        assert!(agglomerate(&[], 2).is_empty());
    }

    #[test]
    fn disengage_rule() {
        let c = FissionConfig::default();
        let f = [false, false];
        assert!(!may_disengage(&c, 10.0, 5.0, &[16.0, 14.0], &f, &f));
        assert!(may_disengage(
            &c,
            10.0,
            5.0,
            &[16.0, 15.0],
            &f,
            &[true, true]
        ));
        assert!(!may_disengage(
            &c,
            10.0,
            5.0,
            &[16.0, 15.0],
            &[false, true],
            &f
        ));
        assert!(may_disengage(&c, 10.0, 60.0, &[1.0], &[true], &[true]));
        let strict = FissionConfig {
            disengage_requires_sub_clear: true,
            ..c
        };
        assert!(!may_disengage(
            &strict,
            10.0,
            5.0,
            &[16.0, 15.0],
            &f,
            &[false, true]
        ));
        assert!(may_disengage(&strict, 10.0, 5.0, &[16.0, 15.0], &f, &f));
    }
}
