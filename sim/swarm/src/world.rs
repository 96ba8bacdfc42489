//! The world: UAVs (autopilot model) under the swarm controller, homing disturbances, the fission–fusion logic,
//! the radio channel, and the site's obstacles. Synchronous update: every controller output is computed from the
//! state at step k, then every UAV integrates `dt_swarm / dt_autopilot` autopilot steps. Each UAV and disturbance
//! owns a ChaCha stream derived from the run seed and its id, so results do not depend on the thread count.

use std::collections::BTreeSet;
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use site::Obstacles;

use crate::autopilot::{AirState, Autopilot, command_from_velocity};
use crate::config::{ChannelMode, NavKind, Receiver, SimConfig};
use crate::controller::{Inputs, V3, add, desired_velocity, norm, scale, sub, unit};
use crate::disturbance::{Disturbance, DisturbanceModel};
use crate::fission::{Event, Phase, Subswarm};
use crate::grid::{Grid, dist2};
use crate::guidance::{GuidanceView, SubswarmGuidance};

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
    pub subswarms: Vec<Subswarm>,
    pub events: Vec<Event>,
    pub obstacles: Arc<dyn Obstacles>,
    pub guidance: Box<dyn SubswarmGuidance>,
    /// Extra navigation per sub-swarm id (a [`crate::ConfrontPolicy`]'s action, §7: added to the sub-swarm's
    /// `u_nav`), set before a step and cleared by it.
    pub policy_actions: Vec<(usize, V3)>,
    autopilot: Autopilot,
    dmodel: DisturbanceModel,
    contacts: BTreeSet<(usize, usize)>,
    hits_now: BTreeSet<(usize, usize)>,
    site_contact: Vec<bool>,
    pub uav_collisions: u64,
    pub site_collisions: u64,
    pub hits: u64,
    /// Energy of the last step (sum over UAVs of ‖u‖² Δt).
    pub step_energy: f64,
}

/// A per-entity RNG stream: same seed and id -> same stream, whatever the thread count.
pub fn stream(seed: u64, kind: u64, id: usize) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(kind << 40 | id as u64);
    r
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
                armed: true,
            })
            .collect();
        let n = uavs.len();
        Self {
            cfg,
            t: 0.0,
            steps: 0,
            uavs,
            disturbances,
            subswarms: Vec::new(),
            events: Vec::new(),
            obstacles,
            guidance,
            policy_actions: Vec::new(),
            autopilot,
            dmodel,
            contacts: BTreeSet::new(),
            hits_now: BTreeSet::new(),
            site_contact: vec![false; n],
            uav_collisions: 0,
            site_collisions: 0,
            hits: 0,
            step_energy: 0.0,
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
                .map(|&o| self.disturbances[o].position())
                .collect(),
            t_since_fission: self.t - s.t_fission,
            nav_magnitude: norm(sc.f_nav),
            r_p: self.cfg.disturbance.r_p,
        }
    }

    /// One swarm step (Δt_swarm): controller, autopilot integration, disturbances, contacts.
    pub fn step(&mut self) {
        let dt = self.cfg.time.dt_swarm;
        let mut stats = self.group_stats();
        if self.cfg.fission.enabled && !self.disturbances.is_empty() {
            self.update_fission(&stats);
            stats = self.group_stats();
        }
        let n_groups = stats.len();
        // Neighbour grids per group, over a snapshot of the state at step k.
        let snapshot: Vec<(V3, V3, usize)> = self
            .uavs
            .iter()
            .map(|u| (u.s.position(), u.s.velocity(), u.group))
            .collect();
        let cell = (2.0 * self.cfg.swarm.d0).max(1e-3);
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); n_groups];
        for (i, s) in snapshot.iter().enumerate() {
            members[s.2].push(i);
        }
        let grids: Vec<Grid> = members
            .iter()
            .map(|m| Grid::new(m.iter().map(|&i| snapshot[i].0).collect(), cell))
            .collect();
        let dist_pos: Vec<V3> = self.disturbances.iter().map(|d| d.position()).collect();
        // A disturbance's group while its members ignore it in u_e: while confronting, and while fusing unless
        // `fission.avoid_own_threats_when_fusing`.
        let avoid = self.cfg.fission.avoid_own_threats_when_fusing;
        let confronting_groups: Vec<usize> = self
            .active_subswarms()
            .filter(|s| s.phase == Phase::Confront || !avoid)
            .map(|s| s.id)
            .collect();
        let dist_group: Vec<Option<usize>> = self
            .disturbances
            .iter()
            .map(|d| d.group.filter(|g| confronting_groups.contains(g)))
            .collect();
        let dist_grid = Grid::new(dist_pos.clone(), self.cfg.swarm.r_c.max(1e-3));
        // Navigation per group.
        let sc = &self.cfg.swarm;
        let fusing = self.active_subswarms().any(|s| s.phase == Phase::Fuse);
        let confronting = self.active_subswarms().any(|s| s.phase == Phase::Confront);
        let mut nav: Vec<V3> = vec![[0.0; 3]; n_groups];
        let base = match sc.nav {
            NavKind::Constant => sc.f_nav,
            NavKind::Normalised => unit(sc.f_nav),
            NavKind::Goal => {
                // Horizontal: toward the goal's (x, y) at the current altitude.
                let to = sub(sc.goal, stats[0].centroid);
                scale(unit([to[0], to[1], 0.0]), norm(sc.f_nav))
            }
        };
        let fc = &self.cfg.fission;
        // Waiting for a returning sub-swarm stops when its former threats come within R_c: then the parent flies
        // on (`fission.parent_flies_on_when_threatened`), out-running them (v_o < v_max) while the sub catches up.
        let threatened = fc.parent_flies_on_when_threatened
            && self
                .active_subswarms()
                .filter(|s| s.phase == Phase::Fuse)
                .any(|s| {
                    s.disturbances.iter().any(|&o| {
                        norm(sub(self.disturbances[o].position(), stats[0].centroid)) < sc.r_c
                    })
                });
        let parent_scale = if fusing && threatened {
            1.0
        } else if fusing {
            fc.parent_nav_scale_fuse
        } else if confronting {
            fc.parent_nav_scale_split
        } else {
            1.0
        };
        nav[0] = scale(base, parent_scale);
        if fusing && fc.parent_fuse == crate::config::ParentFuse::Meet {
            // Meet the nearest returning sub-swarm.
            let c0 = stats[0].centroid;
            let target = self
                .active_subswarms()
                .filter(|s| s.phase == Phase::Fuse)
                .map(|s| stats[s.id].centroid)
                .min_by(|a, b| norm(sub(*a, c0)).total_cmp(&norm(sub(*b, c0))));
            if let Some(t) = target {
                nav[0] = scale(unit(sub(t, c0)), norm(sc.f_nav) * fc.parent_nav_scale_fuse);
            }
        }
        let mut trap: Vec<bool> = vec![false; n_groups];
        for s in self.active_subswarms() {
            nav[s.id] = match s.phase {
                Phase::Confront => {
                    trap[s.id] = self.guidance.traps();
                    self.guidance.confront_nav(&self.guidance_view(s, &stats))
                }
                _ => add(
                    scale(
                        unit(sub(stats[0].centroid, stats[s.id].centroid)),
                        norm(sc.f_nav),
                    ),
                    stats[0].velocity,
                ),
            };
        }
        for (g, a) in self.policy_actions.drain(..) {
            if g < n_groups {
                nav[g] = add(nav[g], a);
            }
        }
        let cfg = &self.cfg;
        let ap = &self.autopilot;
        let substeps = cfg.substeps();
        let obstacles = &self.obstacles;
        let receiver_parent = stats[0].centroid;
        let t = self.t;
        let energy: f64 = self
            .uavs
            .par_iter_mut()
            .map_with(
                (Vec::new(), Vec::new(), Vec::new()),
                |(knn, heard, near), u| {
                    let (p, v, g) = (u.s.position(), u.s.velocity(), u.group);
                    let sc = &cfg.swarm;
                    // Jammers near this UAV, and the invaders it reacts to.
                    dist_grid.within(&p, sc.r_c.max(cfg.channel.paper.jam_range), None, near);
                    near.sort_unstable();
                    let jam: f64 = near
                        .iter()
                        .map(|&o| norm(sub(dist_pos[o], p)))
                        .filter(|&d| d < cfg.channel.paper.jam_range)
                        .map(|d| {
                            cfg.channel.paper.pi
                                * cfg.channel.paper.beta0
                                * d.max(cfg.channel.paper.d_floor)
                                    .powf(-cfg.channel.paper.alpha)
                        })
                        .sum();
                    let invaders: Vec<V3> = near
                        .iter()
                        .filter(|&&o| {
                            !(g > 0 && dist_group[o] == Some(g))
                                && norm(sub(dist_pos[o], p)) < sc.r_c
                        })
                        .map(|&o| dist_pos[o])
                        .collect();
                    // Neighbours of the same (sub)swarm, heard over working links.
                    let grid = &grids[g];
                    let me = members[g].binary_search(&u.id).ok();
                    match sc.neighbourhood {
                        crate::config::Neighbourhood::Topological => {
                            grid.knn(&p, sc.k, 4.0 * sc.r_c, me, knn)
                        }
                        crate::config::Neighbourhood::Metric => {
                            let mut w = Vec::new();
                            grid.within(&p, sc.r_neighbour, me, &mut w);
                            knn.clear();
                            knn.extend(w.into_iter().map(|i| (norm(sub(*grid.point(i), p)), i)));
                            knn.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                        }
                    }
                    heard.clear();
                    let pc = &cfg.channel.paper;
                    let thr = 10f64.powf(cfg.channel.link_threshold_db / 10.0);
                    for &(r, i) in knn.iter() {
                        if sc.p_keep < 1.0 && u.rng.random::<f64>() >= sc.p_keep {
                            continue;
                        }
                        if cfg.channel.in_the_loop {
                            let sinr = pc.pt * pc.beta0 * r.max(pc.d_floor).powf(-pc.alpha)
                                / (pc.pn + jam);
                            if sinr < thr {
                                continue;
                            }
                        }
                        let j = members[g][i];
                        heard.push((snapshot[j].0, snapshot[j].1));
                    }
                    u.heard = heard.len() as u32;
                    // Trap ring spring around the own group's disturbances.
                    let mut extra = [0.0; 3];
                    if trap[g] {
                        for (o, dp) in dist_pos.iter().enumerate() {
                            if dist_group[o] == Some(g) {
                                let d = sub(*dp, p);
                                let r = norm(d).max(1e-9);
                                let radial = scale(d, sc.k_e * (r - cfg.fission.r_trap) / r);
                                let tangent = scale(unit([-d[1], d[0], 0.0]), sc.k_e);
                                extra = add(extra, add(radial, tangent));
                            }
                        }
                    }
                    let x = Inputs {
                        p,
                        v,
                        centroid: stats[g].centroid,
                        neighbours: heard,
                        invaders: &invaders,
                        nav: nav[g],
                        extra,
                        t,
                    };
                    let (vd, ctl) = desired_velocity(sc, cfg.autopilot.v_max, &x, &mut u.rng);
                    // Channel: downlink from the receiver (parent centroid or nearest neighbour) to this UAV.
                    let rx = match cfg.channel.receiver {
                        Receiver::ParentCentroid => receiver_parent,
                        Receiver::NearestNeighbour => knn
                            .first()
                            .map(|&(_, i)| *grid.point(i))
                            .unwrap_or(receiver_parent),
                    };
                    u.sinr = match cfg.channel.mode {
                        ChannelMode::Paper => {
                            pc.pt * pc.beta0 * norm(sub(rx, p)).max(pc.d_floor).powf(-pc.alpha)
                                / (pc.pn + jam)
                        }
                        ChannelMode::Realistic => {
                            let ch = &cfg.channel.realistic;
                            let los = |a: V3, b: V3| {
                                Some(obstacles.line_of_sight(
                                    glam::Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32),
                                    glam::Vec3::new(b[0] as f32, b[1] as f32, b[2] as f32),
                                ))
                            };
                            let sig = ch.rx_power_dbm(rx, p, los(rx, p), &mut u.rng);
                            let jams: Vec<f64> = near
                                .iter()
                                .map(|&o| {
                                    let q = dist_pos[o];
                                    ch.rx_power_dbm(q, p, los(q, p), &mut u.rng) - ch.tx_power_dbm
                                        + cfg.channel.jammer_power_dbm
                                })
                                .collect();
                            10f64.powf(ch.sinr_db(sig, jams) / 10.0)
                        }
                    };
                    let cmd = command_from_velocity(&cfg.autopilot, &u.s, vd, cfg.time.dt_swarm);
                    u.path += ap.run(&mut u.s, &cmd, substeps);
                    let e =
                        (ctl[0] * ctl[0] + ctl[1] * ctl[1] + ctl[2] * ctl[2]) * cfg.time.dt_swarm;
                    u.energy += e;
                    u.step_energy = e;
                    e
                },
            )
            .sum();
        self.step_energy = energy;
        // Disturbances home on the nearest UAV within R_p (else the parent centroid).
        // A coarse grid (cells of R_p / 2): a nearest-UAV query then visits at most 5 x 5 cells.
        let r_p = self.cfg.disturbance.r_p;
        let all = Grid::new(self.positions(), (r_p / 2.0).max(cell));
        let mut nn = Vec::new();
        for d in self.disturbances.iter_mut() {
            all.knn(&d.position(), 1, r_p, None, &mut nn);
            let nearest = nn.first().map(|&(_, i)| *all.point(i));
            let target = self.dmodel.target(d, nearest, stats[0].centroid);
            self.dmodel.step(d, target);
        }
        self.t += dt;
        self.steps += 1;
        self.update_contacts(&snapshot);
        let stats = self.group_stats();
        for d in self.disturbances.iter_mut() {
            d.min_parent_distance = d
                .min_parent_distance
                .min(norm(sub(d.position(), stats[0].centroid)));
        }
        for s in self.subswarms.iter_mut().filter(|s| s.phase != Phase::Done) {
            let c = stats[s.id].centroid;
            if let Some(l) = s.last_centroid {
                s.centroid_path += norm(sub(c, l));
            }
            s.last_centroid = Some(c);
        }
    }

    /// UAV–UAV contacts (< r_coll), UAV–site contacts and UAV–disturbance hits; counts new contacts as events.
    fn update_contacts(&mut self, before: &[(V3, V3, usize)]) {
        let r_coll = self.cfg.metrics.r_coll;
        let pos = self.positions();
        let grid = Grid::new(pos.clone(), r_coll.max(1e-3) * 2.0);
        let mut now = BTreeSet::new();
        let mut w = Vec::new();
        for (i, p) in pos.iter().enumerate() {
            grid.within(p, r_coll, Some(i), &mut w);
            for &j in &w {
                if j > i {
                    now.insert((i, j));
                }
            }
        }
        self.uav_collisions += now.difference(&self.contacts).count() as u64;
        self.contacts = now;
        let radius = self.cfg.world.uav_radius as f32;
        let f = |v: V3| glam::Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        for (i, p) in pos.iter().enumerate() {
            let hit = self.obstacles.sweep_hits(f(before[i].0), f(*p), radius);
            if hit && !self.site_contact[i] {
                self.site_collisions += 1;
            }
            self.site_contact[i] = hit;
        }
        let r_hit = self.cfg.disturbance.r_hit;
        let mut hits = BTreeSet::new();
        for d in &self.disturbances {
            grid.within(&d.position(), r_hit, None, &mut w);
            for &i in &w {
                hits.insert((d.id, i));
            }
        }
        self.hits += hits.difference(&self.hits_now).count() as u64;
        self.hits_now = hits;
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
