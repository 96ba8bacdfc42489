//! Per-step metrics (§8) and the run summary. Every value is computed from the world state; nothing is sampled.

use serde::Serialize;

use crate::config::{CounterpointKind, Differentiation};
use crate::controller::{V3, add, norm, scale, sub};
use crate::fission::Phase;
use crate::grid::Grid;
use crate::world::World;

/// Polarization `P = (1/N)‖Σ v̂_i‖` over the given velocities (zero vectors count as absent).
pub fn polarization(vs: &[V3]) -> f64 {
    let units: Vec<V3> = vs
        .iter()
        .filter(|v| norm(**v) > 1e-12)
        .map(|v| scale(*v, 1.0 / norm(*v)))
        .collect();
    if units.is_empty() {
        return 0.0;
    }
    norm(units.iter().fold([0.0; 3], |a, u| add(a, *u))) / units.len() as f64
}

/// Group angular momentum `m = (1/N)‖Σ r_ic × v̂_i‖` (milling indicator; r normalised by the group radius).
pub fn angular_momentum(ps: &[V3], vs: &[V3]) -> f64 {
    if ps.is_empty() {
        return 0.0;
    }
    let c = scale(
        ps.iter().fold([0.0; 3], |a, p| add(a, *p)),
        1.0 / ps.len() as f64,
    );
    let mut m = [0.0; 3];
    for (p, v) in ps.iter().zip(vs) {
        let r = sub(*p, c);
        let rn = norm(r).max(1e-12);
        let vn = norm(*v).max(1e-12);
        let (r, v) = (scale(r, 1.0 / rn), scale(*v, 1.0 / vn));
        m = add(
            m,
            [
                r[1] * v[2] - r[2] * v[1],
                r[2] * v[0] - r[0] * v[2],
                r[0] * v[1] - r[1] * v[0],
            ],
        );
    }
    norm(m) / ps.len() as f64
}

/// Clusters: connected components of the graph with edges of at most `r`.
pub fn clusters(ps: &[V3], r: f64) -> Vec<Vec<usize>> {
    crate::grid::connected_components(ps, r)
}

/// Mean pairwise `v̂_i · v̂_j` inside clusters (Vásárhelyi et al.), via `Σ_{i≠j} v̂_i·v̂_j = ‖Σ v̂‖² − n`.
pub fn velocity_correlation(vs: &[V3], clusters: &[Vec<usize>]) -> f64 {
    let (mut sum, mut pairs) = (0.0, 0.0);
    for c in clusters.iter().filter(|c| c.len() >= 2) {
        let s = c.iter().fold([0.0; 3], |a, &i| {
            let n = norm(vs[i]);
            if n > 1e-12 {
                add(a, scale(vs[i], 1.0 / n))
            } else {
                a
            }
        });
        let n = c.len() as f64;
        sum += norm(s).powi(2) - n;
        pairs += n * (n - 1.0);
    }
    if pairs > 0.0 { sum / pairs } else { 0.0 }
}

/// Smallest pairwise distance (searched within `horizon`; `horizon` when no pair is closer).
pub fn min_separation(ps: &[V3], horizon: f64) -> f64 {
    let grid = Grid::new(ps.to_vec(), horizon.max(1e-3) / 4.0);
    let mut out = Vec::new();
    let mut best = horizon;
    for (i, p) in ps.iter().enumerate() {
        grid.knn(p, 1, best, Some(i), &mut out);
        if let Some(&(d, _)) = out.first() {
            best = best.min(d);
        }
    }
    best
}

/// One row of `timeline.csv`.
#[derive(Debug, Clone, Serialize)]
pub struct StepMetrics {
    pub t: f64,
    pub parent_size: usize,
    pub subswarm_uavs: usize,
    pub active_subswarms: usize,
    pub polarization_all: f64,
    pub polarization_parent: f64,
    pub polarization_sub: f64,
    pub angular_momentum: f64,
    pub differentiation: f64,
    pub counterpoint_accuracy: f64,
    pub min_disturbance_parent_distance: f64,
    pub mean_parent_sinr: f64,
    /// Mean over the parent's UAVs of their downlink SINR in dB (NaN when no parent link was measured).
    pub mean_parent_sinr_db: f64,
    /// The risk to the parent: Σ over disturbances of `risk(distance to the parent centroid, reward.y_max)`.
    pub parent_risk: f64,
    /// Each parent UAV's downlink SINR in dB at this step (links not yet measured left out); not in the CSV.
    #[serde(skip)]
    pub parent_sinr_db: Vec<f64>,
    pub energy: f64,
    pub path_length: f64,
    pub collisions: u64,
    pub contact_ratio: f64,
    pub site_collisions: u64,
    pub hits: u64,
    pub disconnected: usize,
    pub clusters: usize,
    pub min_cluster: usize,
    pub max_cluster: usize,
    pub velocity_correlation: f64,
    pub mean_speed: f64,
    pub mean_heard: f64,
    /// Smallest UAV–UAV distance.
    pub min_separation: f64,
    /// Lowest UAV height above the ground (the site's top surface, or the ground plane).
    pub min_height_above_ground: f64,
}

impl StepMetrics {
    pub const HEADER: &'static str = "t,parent_size,subswarm_uavs,active_subswarms,polarization_all,polarization_parent,polarization_sub,angular_momentum,differentiation,counterpoint_accuracy,min_disturbance_parent_distance,mean_parent_sinr,mean_parent_sinr_db,parent_risk,energy,path_length,collisions,contact_ratio,site_collisions,hits,disconnected,clusters,min_cluster,max_cluster,velocity_correlation,mean_speed,mean_heard,min_separation,min_height_above_ground";

    pub fn csv_row(&self) -> String {
        format!(
            "{:.3},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.3},{:.6},{:.6},{:.6},{},{:.6},{},{},{},{},{},{},{:.6},{:.6},{:.3},{:.6},{:.3}",
            self.t,
            self.parent_size,
            self.subswarm_uavs,
            self.active_subswarms,
            self.polarization_all,
            self.polarization_parent,
            self.polarization_sub,
            self.angular_momentum,
            self.differentiation,
            self.counterpoint_accuracy,
            self.min_disturbance_parent_distance,
            self.mean_parent_sinr,
            self.mean_parent_sinr_db,
            self.parent_risk,
            self.energy,
            self.path_length,
            self.collisions,
            self.contact_ratio,
            self.site_collisions,
            self.hits,
            self.disconnected,
            self.clusters,
            self.min_cluster,
            self.max_cluster,
            self.velocity_correlation,
            self.mean_speed,
            self.mean_heard,
            self.min_separation,
            self.min_height_above_ground
        )
    }

    pub fn compute(w: &World) -> Self {
        let cfg = &w.cfg;
        let stats = w.group_stats();
        let ps: Vec<V3> = w.uavs.iter().map(|u| u.s.position()).collect();
        let vs: Vec<V3> = w.uavs.iter().map(|u| u.s.velocity()).collect();
        let of = |g: &dyn Fn(usize) -> bool| -> Vec<V3> {
            w.uavs
                .iter()
                .filter(|u| g(u.group))
                .map(|u| u.s.velocity())
                .collect()
        };
        let n = w.uavs.len() as f64;
        let parent_sinr_db = w.parent_sinr_db();
        let subs_active: Vec<usize> = w.active_subswarms().map(|s| s.id).collect();
        let pol_sub = if subs_active.is_empty() {
            f64::NAN
        } else {
            subs_active
                .iter()
                .map(|&g| polarization(&of(&|x| x == g)))
                .sum::<f64>()
                / subs_active.len() as f64
        };
        let c_all = scale(
            ps.iter().fold([0.0; 3], |a, p| add(a, *p)),
            1.0 / n.max(1.0),
        );
        let differentiation = match cfg.metrics.differentiation {
            Differentiation::Distance => {
                stats
                    .iter()
                    .filter(|g| g.count > 0)
                    .map(|g| g.count as f64 * norm(sub(g.centroid, c_all)))
                    .sum::<f64>()
                    / (n.max(1.0) * cfg.swarm.r_c)
            }
            Differentiation::Fraction => (n - stats[0].count as f64) / n.max(1.0),
            Differentiation::Components => {
                let m = clusters(&ps, cfg.metrics.r_cluster).len() as f64;
                (m - 1.0) / (w.disturbances.len().max(1) as f64)
            }
            Differentiation::Depolarization => 1.0 - polarization(&vs),
        };
        let m_total = w.disturbances.len();
        let counterpoint_accuracy = if m_total == 0 {
            1.0
        } else {
            match cfg.metrics.counterpoint {
                CounterpointKind::Safe => {
                    w.disturbances
                        .iter()
                        .filter(|d| d.ever_assigned && d.min_parent_distance >= cfg.metrics.r_safe)
                        .count() as f64
                        / m_total as f64
                }
                CounterpointKind::SizeMatch => {
                    let required = (w.subswarms.len() * cfg.fission.n_sub) as f64;
                    let assigned =
                        w.subswarms.iter().map(|s| s.members.len()).sum::<usize>() as f64;
                    if required == 0.0 {
                        0.0
                    } else {
                        1.0 - (assigned - required).abs() / required
                    }
                }
            }
        };
        let cl = clusters(&ps, cfg.metrics.r_cluster);
        let sizes: Vec<usize> = cl.iter().map(|c| c.len()).collect();
        StepMetrics {
            t: w.t,
            parent_size: stats[0].count,
            subswarm_uavs: w.uavs.len() - stats[0].count,
            active_subswarms: subs_active.len(),
            polarization_all: polarization(&vs),
            polarization_parent: polarization(&of(&|g| g == 0)),
            polarization_sub: pol_sub,
            angular_momentum: angular_momentum(&ps, &vs),
            differentiation,
            counterpoint_accuracy,
            min_disturbance_parent_distance: w
                .disturbances
                .iter()
                .filter(|d| d.active())
                .map(|d| norm(sub(d.position(), stats[0].centroid)))
                .fold(f64::INFINITY, f64::min),
            mean_parent_sinr: w.mean_parent_sinr(),
            mean_parent_sinr_db: crate::stats::mean(&parent_sinr_db),
            parent_sinr_db,
            parent_risk: w
                .disturbances
                .iter()
                .filter(|d| d.active())
                .map(|d| {
                    crate::scenario::risk(
                        norm(sub(d.position(), stats[0].centroid)),
                        cfg.reward.y_max,
                    )
                })
                .sum(),
            energy: w.uavs.iter().map(|u| u.energy).sum(),
            path_length: w.uavs.iter().map(|u| u.path).sum::<f64>() / n.max(1.0),
            collisions: w.uav_collisions + w.site_collisions,
            contact_ratio: w.contact_ratio(),
            site_collisions: w.site_collisions,
            hits: w.hits,
            disconnected: sizes.iter().filter(|&&s| s < 2).sum(),
            clusters: cl.len(),
            min_cluster: sizes.iter().copied().min().unwrap_or(0),
            max_cluster: sizes.iter().copied().max().unwrap_or(0),
            velocity_correlation: velocity_correlation(&vs, &cl),
            mean_speed: vs.iter().map(|v| norm(*v)).sum::<f64>() / n.max(1.0),
            mean_heard: w.uavs.iter().map(|u| u.heard as f64).sum::<f64>() / n.max(1.0),
            min_separation: min_separation(&ps, cfg.swarm.r_c),
            min_height_above_ground: ps
                .iter()
                .map(|p| {
                    w.obstacles.height_above_ground(glam::Vec3::new(
                        p[0] as f32,
                        p[1] as f32,
                        p[2] as f32,
                    )) as f64
                })
                .fold(f64::INFINITY, f64::min),
        }
    }
}

/// The run summary (`metrics.json`; serde_json writes struct fields in declaration order, sorted here by name).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub collisions: u64,
    pub counterpoint_accuracy: f64,
    pub disturbance_hits: u64,
    pub duration_s: f64,
    pub energy: f64,
    /// The decision metrics. Fissions with no disturbance within `R_c + detect_margin` of the parent centroid.
    pub false_fissions: u64,
    /// Disturbances that came within R_c of the parent and had no confirmed track within
    /// `metrics.late_detection_s` of it (missed or late).
    pub missed_detections: u64,
    /// The longest time from a disturbance entering R_c of the parent to a confirmed track standing for it (0 when
    /// it was tracked before; unset when none came within R_c, or one never was tracked).
    pub detection_latency_s: Option<f64>,
    /// Tracking metrics of the threat picture against the disturbances ([`crate::track_metrics`], TrackEval's
    /// definitions): HOTA with DetA and AssA, MOTA, IDF1, ID switches and fragmentations.
    pub hota: f64,
    pub deta: f64,
    pub assa: f64,
    pub mota: f64,
    pub idf1: f64,
    pub id_switches: u64,
    pub fragmentations: u64,
    /// Every tracking count (`metrics.json` → `tracking`, written by the run beside the summary).
    #[serde(skip)]
    pub tracking: crate::track_metrics::TrackingScores,
    pub final_polarization: f64,
    pub fission_time_s: Option<f64>,
    pub fusion_time_s: Option<f64>,
    /// Linear SINR averaged over steps and parent UAVs: dominated by the nearest links, so not comparable
    /// between channel models; see the dB figures.
    pub mean_parent_sinr: f64,
    /// Mean of every parent downlink's SINR in dB over the run (each UAV at each step one sample).
    pub mean_parent_sinr_db: f64,
    /// The 5th percentile of the same samples (dB): the weak links.
    pub p5_parent_sinr_db: f64,
    /// The risk to the parent averaged over the steps flown (Σ over disturbances of `max(0, 1 − y/y_max)`, `y`
    /// the distance to the parent centroid): the confrontation policy's risk term.
    pub parent_risk: f64,
    /// Lowest height of any UAV above the ground (the site's top surface) over the run.
    pub min_height_above_ground_m: f64,
    pub min_parent_distance_m: f64,
    /// The smallest thrust margin of any UAV over the run, 1 − demanded / maximum collective thrust (0: a UAV
    /// asked for all its rotors give). Only with `vehicle.model = "quadrotor"`.
    pub min_thrust_margin: Option<f64>,
    pub parent_size: usize,
    pub path_length_m: f64,
    pub polarization_before_fission: Option<f64>,
    pub protected_radius_m: f64,
    pub site_collisions: u64,
    pub subswarm_sizes: Vec<usize>,
    /// How many sub-swarms split off over the run.
    pub n_subswarms: usize,
    pub uav_collisions: u64,
}

impl Summary {
    pub fn from_run(w: &World, timeline: &[StepMetrics]) -> Self {
        let fission = w.events.iter().find(|e| e.kind == "fission").map(|e| e.t);
        let fusion = w
            .events
            .iter()
            .filter(|e| e.kind == "fusion")
            .map(|e| e.t)
            .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.max(t))));
        let all_fused = w.subswarms.iter().all(|s| s.phase == Phase::Done);
        // The parent's size right after the first fission (sub-swarms split off at that time); later fissions,
        // possibly of UAVs that had fused back, do not count.
        let parent_size = w.subswarms.first().map_or(w.uavs.len(), |first| {
            w.uavs.len().saturating_sub(
                w.subswarms
                    .iter()
                    .filter(|s| s.t_fission == first.t_fission)
                    .map(|s| s.members.len())
                    .sum::<usize>(),
            )
        });
        let last = timeline.last();
        let sinr_db: Vec<f64> = timeline
            .iter()
            .flat_map(|m| m.parent_sinr_db.iter().copied())
            .collect();
        let polarization_before_fission = fission.and_then(|tf| {
            timeline
                .iter()
                .filter(|m| m.t < tf && m.t >= tf - 5.0)
                .map(|m| m.polarization_all)
                .reduce(f64::min)
        });
        let entered: Vec<_> = w
            .disturbances
            .iter()
            .filter_map(|d| d.rc_entered_at.map(|t0| d.tracked_at.map(|t1| t1 - t0)))
            .collect();
        let late = w.cfg.metrics.late_detection_s;
        let tracking =
            crate::track_metrics::score_frames(w.cfg.metrics.track_match_m, &w.track_log);
        Summary {
            hota: tracking.hota,
            deta: tracking.deta,
            assa: tracking.assa,
            mota: tracking.mota,
            idf1: tracking.idf1,
            id_switches: tracking.id_switches,
            fragmentations: tracking.fragmentations,
            tracking,
            false_fissions: w
                .events
                .iter()
                .filter(|e| e.false_alarm == Some(true))
                .count() as u64,
            missed_detections: entered
                .iter()
                .filter(|l| l.is_none_or(|l| l > late))
                .count() as u64,
            detection_latency_s: entered
                .iter()
                .copied()
                .try_fold(None, |m: Option<f64>, l| {
                    l.map(|l| Some(m.map_or(l, |m| m.max(l))))
                })
                .flatten(),
            collisions: w.uav_collisions + w.site_collisions,
            counterpoint_accuracy: last.map_or(0.0, |m| m.counterpoint_accuracy),
            disturbance_hits: w.hits,
            duration_s: w.t,
            energy: last.map_or(0.0, |m| m.energy),
            final_polarization: last.map_or(0.0, |m| m.polarization_all),
            fission_time_s: fission,
            fusion_time_s: if all_fused { fusion } else { None },
            mean_parent_sinr: if timeline.is_empty() {
                0.0
            } else {
                timeline.iter().map(|m| m.mean_parent_sinr).sum::<f64>() / timeline.len() as f64
            },
            mean_parent_sinr_db: crate::stats::mean(&sinr_db),
            p5_parent_sinr_db: crate::stats::percentile(&sinr_db, 5.0),
            // Over the steps flown (the timeline's first row is the initial state).
            parent_risk: timeline.iter().skip(1).map(|m| m.parent_risk).sum::<f64>()
                / timeline.len().saturating_sub(1).max(1) as f64,
            min_height_above_ground_m: timeline
                .iter()
                .map(|m| m.min_height_above_ground)
                .fold(f64::INFINITY, f64::min),
            min_parent_distance_m: w.min_parent_distance(),
            min_thrust_margin: w
                .fleet
                .as_ref()
                .map(|f| f.min_margin.iter().copied().fold(f64::INFINITY, f64::min)),
            parent_size,
            path_length_m: last.map_or(0.0, |m| m.path_length),
            polarization_before_fission,
            protected_radius_m: w.cfg.metrics.r_safe,
            site_collisions: w.site_collisions,
            subswarm_sizes: w.subswarms.iter().map(|s| s.members.len()).collect(),
            n_subswarms: w.subswarms.len(),
            uav_collisions: w.uav_collisions,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polarization_edge_cases() {
        assert!((polarization(&[[1.0, 0.0, 0.0]; 5]) - 1.0).abs() < 1e-12);
        assert!(polarization(&[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]).abs() < 1e-12);
        assert_eq!(polarization(&[]), 0.0);
    }

    #[test]
    fn correlation_and_clusters() {
        let ps = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [100.0, 0.0, 0.0]];
        let cl = clusters(&ps, 5.0);
        assert_eq!(cl, vec![vec![0, 1], vec![2]]);
        let vs = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
        assert!(velocity_correlation(&vs, &cl).abs() < 1e-12);
        let vs = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        assert!((velocity_correlation(&vs, &cl) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn milling_has_angular_momentum() {
        let ps = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ];
        let vs = [
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        assert!((angular_momentum(&ps, &vs) - 1.0).abs() < 1e-12);
        assert!(polarization(&vs) < 1e-12);
    }
}
