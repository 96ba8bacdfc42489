//! The world's state: UAVs (autopilot model), homing disturbances, the threat picture the swarm acts on, the
//! sub-swarms of the fission–fusion logic, and the site's obstacles. One step is `crate::step` (sense → plan →
//! communicate → control → act → account). Synchronous update: every controller output is computed from the
//! state at step k, then every UAV integrates `dt_swarm / dt_autopilot` autopilot steps. Each UAV and disturbance
//! owns a ChaCha stream derived from the run seed and its id, so results do not depend on the thread count.

use std::collections::BTreeSet;
use std::sync::Arc;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use site::Obstacles;

use crate::autopilot::{AirState, Autopilot};
use crate::config::SimConfig;
use crate::controller::{V3, add, norm, scale};
use crate::disturbance::{Disturbance, DisturbanceModel};
use crate::fission::{Event, Phase, Subswarm};
use crate::grid::dist2;
use crate::guidance::{GuidanceView, SubswarmGuidance};
use crate::links::UavLinks;
use crate::news::News;
use crate::perception::{CameraPerception, Sensor};
use crate::picture::ThreatPicture;
use crate::rng::stream;
use crate::threats::{Threat, ThreatSource};

#[derive(Debug, Clone)]
pub struct Uav {
    pub id: usize,
    pub s: AirState,
    /// 0: parent swarm; g > 0: sub-swarm g.
    pub group: usize,
    pub rng: ChaCha8Rng,
    pub path: f64,
    pub energy: f64,
    /// Control energy of the last step (‖u‖² Δt).
    pub step_energy: f64,
    /// Channel quality of this UAV's link from its receiver (linear SINR) at the last step.
    pub sinr: f64,
    /// Neighbours heard at the last step (communication in the loop).
    pub heard: u32,
    /// The last news of each neighbour it heard over a working link, kept `swarm.neighbour_memory_s` (with the
    /// channel in the loop): a neighbour whose link fails is still kept apart from where it should be.
    pub neighbour_news: Vec<(u32, crate::news::Heard)>,
}

/// Per-group centroid, mean velocity and size.
#[derive(Debug, Clone, Copy, Default)]
pub struct GroupStats {
    pub centroid: V3,
    pub velocity: V3,
    pub count: usize,
}

pub struct World {
    pub cfg: SimConfig,
    pub t: f64,
    pub steps: u64,
    pub uavs: Vec<Uav>,
    pub disturbances: Vec<Disturbance>,
    /// What the swarm knows of the threats (ground truth, or fused camera detections): the fission–fusion logic
    /// and the controllers read only this.
    pub threats: Vec<Threat>,
    pub subswarms: Vec<Subswarm>,
    pub events: Vec<Event>,
    pub obstacles: Arc<dyn Obstacles>,
    pub guidance: Arc<dyn SubswarmGuidance>,
    /// Extra navigation per sub-swarm id (a [`crate::ConfrontPolicy`]'s action, §7: added to the sub-swarm's
    /// `u_nav`), set before a step and cleared by it.
    pub policy_actions: Vec<(usize, V3)>,
    /// Extra velocity per UAV id (scene units), added to that UAV's controller output in the next step and cleared
    /// by it: the per-agent action of the multi-agent environment ([`crate::agents`]). None: the controller alone.
    pub uav_actions: Vec<(usize, V3)>,
    /// What each UAV (by id) heard at the last step (empty before the first step).
    pub links: Vec<UavLinks>,
    pub(crate) autopilot: Autopilot,
    pub(crate) dmodel: DisturbanceModel,
    pub(crate) contacts: BTreeSet<(usize, usize)>,
    pub(crate) hits_now: BTreeSet<(usize, usize)>,
    pub(crate) site_contact: Vec<bool>,
    pub uav_collisions: u64,
    pub site_collisions: u64,
    pub hits: u64,
    /// Energy of the last step (sum over UAVs of ‖u‖² Δt).
    pub step_energy: f64,
    /// Camera perception, when the threat picture comes from a sensor ([`World::attach_sensor`]).
    pub camera: Option<CameraPerception>,
    /// The tracks behind `threats`, whatever the perception.
    pub picture: ThreatPicture,
    /// What the UAVs know of each other over the links (kept from the first camera tick on).
    pub news: Option<News>,
    /// Per step, the disturbances and the live threats within perception range of the swarm: the sequence the
    /// tracking metrics score ([`crate::track_metrics`]).
    pub track_log: Vec<crate::track_metrics::Frame>,
    /// The rigid bodies flying the UAVs when `vehicle.model = "quadrotor"` (index = UAV id); `None`: the autopilot.
    pub fleet: Option<quadrotor::Fleet>,
}

impl World {
    /// A world with UAVs at `positions` (scene ENU), heading `psi0` at speed `v0`, and disturbances at `threats`.
    pub fn new(
        cfg: SimConfig,
        positions: Vec<V3>,
        psi0: f64,
        v0: f64,
        threats: Vec<V3>,
        obstacles: Arc<dyn Obstacles>,
        guidance: Box<dyn SubswarmGuidance>,
    ) -> Self {
        let substeps = cfg.substeps();
        let autopilot = Autopilot::new(&cfg.autopilot, cfg.time.dt_autopilot);
        let dmodel = DisturbanceModel::new(
            &cfg.disturbance,
            &cfg.autopilot,
            cfg.time.dt_autopilot,
            substeps,
        );
        let uavs = positions
            .iter()
            .enumerate()
            .map(|(id, p)| Uav {
                id,
                s: AirState {
                    x: p[0],
                    y: p[1],
                    h: p[2],
                    v: v0,
                    psi: psi0,
                    hdot: 0.0,
                },
                group: 0,
                rng: stream(cfg.seed, 1, id),
                path: 0.0,
                energy: 0.0,
                step_energy: 0.0,
                sinr: 0.0,
                heard: 0,
                neighbour_news: Vec::new(),
            })
            .collect::<Vec<_>>();
        let disturbances = threats
            .iter()
            .enumerate()
            .map(|(id, p)| Disturbance {
                id,
                state: AirState {
                    x: p[0],
                    y: p[1],
                    h: p[2],
                    v: 0.0,
                    psi: 0.0,
                    hdot: 0.0,
                },
                rng: stream(cfg.seed, 2, id),
                group: None,
                min_parent_distance: f64::INFINITY,
                ever_assigned: false,
                target: *p,
                held_s: 0.0,
                neutralised_at: None,
                rc_entered_at: None,
                tracked_at: None,
            })
            .collect::<Vec<Disturbance>>();
        let n = uavs.len();
        let starts: Vec<AirState> = uavs.iter().map(|u| u.s).collect();
        let fleet = crate::flight::fleet(&cfg, &starts, |id| stream(cfg.seed, 7, id));
        let picture = ThreatPicture::new(&cfg.perception.tracker, cfg.time.dt_swarm);
        Self {
            cfg,
            t: 0.0,
            steps: 0,
            uavs,
            disturbances,
            threats: Vec::new(),
            subswarms: Vec::new(),
            events: Vec::new(),
            obstacles,
            guidance: Arc::from(guidance),
            policy_actions: Vec::new(),
            uav_actions: Vec::new(),
            links: Vec::new(),
            autopilot,
            dmodel,
            contacts: BTreeSet::new(),
            hits_now: BTreeSet::new(),
            site_contact: vec![false; n],
            uav_collisions: 0,
            site_collisions: 0,
            hits: 0,
            step_energy: 0.0,
            camera: None,
            picture,
            news: None,
            track_log: Vec::new(),
            fleet,
        }
    }

    /// A copy of this world as it is now, to fly on from the same state (the confrontation environment stores
    /// the world at fission and starts episodes from the copy instead of re-flying the approach). The copy flies
    /// exactly as the original would: every UAV's and disturbance's RNG stream is copied with its position in the
    /// stream; guidance and obstacles are shared (they hold no per-run state). `None` for a world with a camera
    /// attached (its sensor holds a renderer, which is not copied).
    pub fn snapshot(&self) -> Option<World> {
        if self.camera.is_some() {
            return None;
        }
        Some(World {
            cfg: self.cfg.clone(),
            t: self.t,
            steps: self.steps,
            uavs: self.uavs.clone(),
            disturbances: self.disturbances.clone(),
            threats: self.threats.clone(),
            subswarms: self.subswarms.clone(),
            events: self.events.clone(),
            obstacles: self.obstacles.clone(),
            guidance: self.guidance.clone(),
            policy_actions: self.policy_actions.clone(),
            uav_actions: self.uav_actions.clone(),
            links: self.links.clone(),
            autopilot: self.autopilot,
            dmodel: self.dmodel.clone(),
            contacts: self.contacts.clone(),
            hits_now: self.hits_now.clone(),
            site_contact: self.site_contact.clone(),
            uav_collisions: self.uav_collisions,
            site_collisions: self.site_collisions,
            hits: self.hits,
            step_energy: self.step_energy,
            camera: None,
            picture: self.picture.clone(),
            news: self.news.clone(),
            track_log: self.track_log.clone(),
            fleet: self.fleet.clone(),
        })
    }

    /// Where the threat picture comes from: a sensor once one is attached, else the disturbances' true states.
    pub fn threat_source(&self) -> ThreatSource {
        if self.camera.is_some() {
            ThreatSource::Camera
        } else {
            ThreatSource::GroundTruth
        }
    }

    /// Perceive threats through `sensor` (camera perception) instead of reading the disturbances: the threat
    /// picture starts empty and is built from fused detections (`perception` in the config: rate, tracker).
    pub fn attach_sensor(&mut self, sensor: Box<dyn Sensor>) {
        let tick_s = (1.0 / self.cfg.perception.rate_hz).max(self.cfg.time.dt_swarm);
        self.camera = Some(CameraPerception::new(sensor));
        self.picture = ThreatPicture::new(&self.cfg.perception.tracker, tick_s);
        self.threats.clear();
        for d in self.disturbances.iter_mut() {
            d.group = None;
            d.ever_assigned = false;
        }
    }

    /// The run's tracking sequence so far ([`World::track_log`] with its match distance,
    /// `metrics.track_match_m`).
    pub fn track_sequence(&self) -> crate::track_metrics::Sequence {
        crate::track_metrics::Sequence {
            match_distance_m: self.cfg.metrics.track_match_m,
            frames: self.track_log.clone(),
        }
    }

    pub fn positions(&self) -> Vec<V3> {
        self.uavs.iter().map(|u| u.s.position()).collect()
    }

    /// Stats per group id (index 0 = parent, g = sub-swarm g); sub-swarms that are done have count 0.
    pub fn group_stats(&self) -> Vec<GroupStats> {
        let mut g = vec![GroupStats::default(); self.subswarms.len() + 1];
        for u in &self.uavs {
            let e = &mut g[u.group];
            e.centroid = add(e.centroid, u.s.position());
            e.velocity = add(e.velocity, u.s.velocity());
            e.count += 1;
        }
        for e in &mut g {
            if e.count > 0 {
                e.centroid = scale(e.centroid, 1.0 / e.count as f64);
                e.velocity = scale(e.velocity, 1.0 / e.count as f64);
            }
        }
        g
    }

    pub fn active_subswarms(&self) -> impl Iterator<Item = &Subswarm> {
        self.subswarms.iter().filter(|s| s.phase != Phase::Done)
    }

    pub fn guidance_view(&self, s: &Subswarm, stats: &[GroupStats]) -> GuidanceView {
        let sc = &self.cfg.swarm;
        GuidanceView {
            group: s.id,
            c_sub: stats[s.id].centroid,
            v_sub: stats[s.id].velocity,
            c_parent: stats[0].centroid,
            v_parent: stats[0].velocity,
            heading_ref: s.parent_velocity_at_fission,
            disturbances: s
                .disturbances
                .iter()
                .map(|&o| self.threats[o].position)
                .collect(),
            t_since_fission: self.t - s.t_fission,
            nav_magnitude: norm(sc.f_nav),
            r_p: self.cfg.disturbance.r_p,
        }
    }

    /// Mean linear SINR of the parent swarm's UAVs at the last step (0 when the parent is empty).
    pub fn mean_parent_sinr(&self) -> f64 {
        let (sum, n) = self
            .uavs
            .iter()
            .filter(|u| u.group == 0)
            .fold((0.0, 0usize), |(s, n), u| (s + u.sinr, n + 1));
        if n == 0 { 0.0 } else { sum / n as f64 }
    }

    /// Each parent UAV's downlink SINR at the last step in dB (10·log10 of the linear value); UAVs whose link has
    /// not been measured yet (SINR 0 before the first communicate stage) are left out.
    pub fn parent_sinr_db(&self) -> Vec<f64> {
        self.uavs
            .iter()
            .filter(|u| u.group == 0 && u.sinr > 0.0)
            .map(|u| radio::ratio_to_db(u.sinr))
            .collect()
    }

    /// The closest any disturbance has come to the parent's centroid so far (infinite without disturbances).
    pub fn min_parent_distance(&self) -> f64 {
        self.disturbances
            .iter()
            .map(|d| d.min_parent_distance)
            .fold(f64::INFINITY, f64::min)
    }

    /// UAV–UAV pairs in contact now, as a fraction of all pairs.
    pub fn contact_ratio(&self) -> f64 {
        let n = self.uavs.len() as f64;
        if n < 2.0 {
            0.0
        } else {
            self.contacts.len() as f64 / (n * (n - 1.0) / 2.0)
        }
    }
}

/// Random initial positions: uniform in a square of side `side` centred at `centre`, at least `min_sep` apart.
pub fn random_positions(
    rng: &mut ChaCha8Rng,
    n: usize,
    centre: V3,
    side: f64,
    min_sep: f64,
) -> Vec<V3> {
    let mut out: Vec<V3> = Vec::with_capacity(n);
    let mut tries = 0;
    while out.len() < n {
        let p = [
            centre[0] + (rng.random::<f64>() - 0.5) * side,
            centre[1] + (rng.random::<f64>() - 0.5) * side,
            centre[2],
        ];
        tries += 1;
        if tries > 1000 * n || out.iter().all(|q| dist2(q, &p) >= min_sep * min_sep) {
            out.push(p);
        }
    }
    out
}

/// The height `agl` above the highest ground (the site's top surface, or the ground plane) within `radius` of
/// `(x, y)` (sampled on a 9 x 9 grid), scene z: a group placed there clears roofs and trees under all its members.
pub fn above_ground(obstacles: &dyn Obstacles, x: f64, y: f64, radius: f64, agl: f64) -> f64 {
    let top = (0..81)
        .map(|k| {
            let (i, j) = ((k % 9) as f64 / 4.0 - 1.0, (k / 9) as f64 / 4.0 - 1.0);
            obstacles.ground_z((x + i * radius) as f32, (y + j * radius) as f32)
        })
        .fold(f32::NEG_INFINITY, f32::max);
    top as f64 + agl
}

/// Grid formation: `cols` per row at `spacing`, centred at `centre`.
pub fn grid_positions(n: usize, cols: usize, spacing: f64, centre: V3) -> Vec<V3> {
    let rows = n.div_ceil(cols);
    (0..n)
        .map(|i| {
            let (r, c) = ((i / cols) as f64, (i % cols) as f64);
            [
                centre[0] + (c - (cols as f64 - 1.0) / 2.0) * spacing,
                centre[1] + (r - (rows as f64 - 1.0) / 2.0) * spacing,
                centre[2],
            ]
        })
        .collect()
}
