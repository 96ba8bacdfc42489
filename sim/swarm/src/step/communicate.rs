//! Communicate: per UAV, the neighbours of its own (sub)swarm it hears this step. Candidates are its `k` nearest
//! group members (topological) or those within `r_neighbour` (metric); a candidate is dropped at random with
//! `1 − p_keep`, and, with the channel in the loop, when the link from it does not deliver under the jamming this
//! UAV suffers ([`crate::channel::Channel`]: paper or realistic SINR, threshold or packet-error curve). Also the
//! UAV's downlink SINR from its receiver (parent centroid or nearest neighbour), the channel-quality metric.

use rand::Rng;
use rayon::prelude::*;
use site::Obstacles;

use crate::avoidance::Avoider;
use crate::channel::Channel;
use crate::config::{Neighbourhood, Receiver, SimConfig};
use crate::controller::{norm, sub};
use crate::grid::Grid;
use crate::links::UavLinks;
use crate::step::plan::Plan;
use crate::step::sense::Sensed;
use crate::world::Uav;

/// Per UAV (by id) what it hears; sets each UAV's `heard` count and downlink `sinr`.
pub fn communicate(
    cfg: &SimConfig,
    obstacles: &dyn Obstacles,
    uavs: &mut [Uav],
    sensed: &Sensed,
    plan: &Plan,
) -> Vec<UavLinks> {
    let sc = &cfg.swarm;
    let channel = Channel::new(&cfg.channel, obstacles);
    let jam_radius = sc.r_c.max(cfg.channel.paper.jam_range);
    let jammer_grid = Grid::new(sensed.jammers.clone(), sc.r_c.max(1e-3));
    let receiver_parent = plan.stats[0].centroid;
    // With avoidance on, every UAV also listens to the others within its reach (any group).
    let reach = Avoider::reach(cfg);
    let everyone = cfg
        .avoidance
        .enabled
        .then(|| Grid::new(sensed.positions.clone(), reach.max(1e-3)));
    uavs.par_iter_mut()
        .map_with(
            (Vec::new(), Vec::new(), Vec::new()),
            |(candidates, near, jammers), u| {
                let p = sensed.positions[u.id];
                let g = u.group;
                jammer_grid.within(&p, jam_radius, None, near);
                near.sort_unstable();
                jammers.clear();
                jammers.extend(near.iter().map(|&o| sensed.jammers[o]));
                let jamming = channel.jamming(p, jammers, &mut u.rng);
                neighbour_candidates(cfg, &plan.grids[g], &plan.members[g], u.id, p, candidates);
                let mut heard = Vec::with_capacity(candidates.len());
                let mut stale = Vec::new();
                let t = sensed.t;
                let memory = sc.neighbour_memory_s;
                if cfg.channel.in_the_loop {
                    u.neighbour_news.retain(|(_, h)| t - h.t <= memory);
                }
                for &(_, i) in candidates.iter() {
                    if sc.p_keep < 1.0 && u.rng.random::<f64>() >= sc.p_keep {
                        continue;
                    }
                    let j = plan.members[g][i];
                    if cfg.channel.in_the_loop {
                        let sinr = channel.sinr(sensed.positions[j], p, jamming, &mut u.rng);
                        let news = u.neighbour_news.iter().position(|(k, _)| *k == j as u32);
                        if !channel.delivers(sinr, &mut u.rng) {
                            // Lost this step: kept apart from where its last news says it is.
                            if let Some(k) = news {
                                let f =
                                    u.neighbour_news[k]
                                        .1
                                        .predict(t, 0.0, sc.neighbour_sigma_per_s);
                                stale.push((f.position, u.neighbour_news[k].1.velocity, f.sigma));
                            }
                            continue;
                        }
                        let h = crate::news::Heard {
                            position: sensed.positions[j],
                            velocity: sensed.velocities[j],
                            t,
                        };
                        match news {
                            Some(k) => u.neighbour_news[k].1 = h,
                            None => u.neighbour_news.push((j as u32, h)),
                        }
                    }
                    heard.push(j as u32);
                }
                u.heard = heard.len() as u32;
                let mut others = Vec::new();
                if let Some(grid) = &everyone {
                    grid.within(&p, reach, Some(u.id), near);
                    near.sort_unstable();
                    let group = &plan.members[g];
                    for &j in near.iter() {
                        let neighbourhood = candidates.iter().any(|&(_, i)| group[i] == j);
                        if neighbourhood {
                            continue;
                        }
                        if cfg.channel.in_the_loop {
                            let sinr = channel.sinr(sensed.positions[j], p, jamming, &mut u.rng);
                            if !channel.delivers(sinr, &mut u.rng) {
                                continue;
                            }
                        }
                        others.push(j as u32);
                    }
                }
                let nearest = candidates.first().map(|&(_, i)| plan.members[g][i] as u32);
                let rx = match cfg.channel.receiver {
                    Receiver::ParentCentroid => receiver_parent,
                    Receiver::NearestNeighbour => nearest
                        .map(|j| sensed.positions[j as usize])
                        .unwrap_or(receiver_parent),
                };
                u.sinr = channel.sinr(rx, p, jamming, &mut u.rng);
                UavLinks {
                    heard,
                    nearest,
                    jamming,
                    stale,
                    others,
                }
            },
        )
        .collect()
}

/// Neighbour candidates of UAV `id` at `p` in its group's grid, as (distance, index into the group), nearest first.
pub fn neighbour_candidates(
    cfg: &SimConfig,
    grid: &Grid,
    members: &[usize],
    id: usize,
    p: [f64; 3],
    out: &mut Vec<(f64, usize)>,
) {
    let sc = &cfg.swarm;
    let me = members.binary_search(&id).ok();
    match sc.neighbourhood {
        Neighbourhood::Topological => grid.knn(&p, sc.k, 4.0 * sc.r_c, me, out),
        Neighbourhood::Metric => {
            let mut w = Vec::new();
            grid.within(&p, sc.r_neighbour, me, &mut w);
            out.clear();
            out.extend(w.into_iter().map(|i| (norm(sub(*grid.point(i), p)), i)));
            out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ChannelMode;
    use crate::step::plan::plan;
    use crate::step::sense::sense;
    use crate::step::tests::world;

    fn links(w: &mut crate::World) -> Vec<UavLinks> {
        let s = sense(w);
        let p = plan(w, &s);
        communicate(&w.cfg, w.obstacles.as_ref(), &mut w.uavs, &s, &p)
    }

    #[test]
    fn hears_its_k_nearest_when_links_are_good() {
        let mut w = world(16, 0);
        w.cfg.swarm.k = 3;
        let l = links(&mut w);
        for (i, u) in l.iter().enumerate() {
            assert_eq!(u.heard.len(), 3, "UAV {i}");
            assert_eq!(u.nearest, Some(u.heard[0]));
            assert!(!u.heard.contains(&(i as u32)));
            assert_eq!(w.uavs[i].heard, 3);
        }
    }

    #[test]
    fn a_jammer_cuts_the_links_near_it_and_only_there() {
        let mut w = world(16, 1);
        // The grid is 4 x 4 at d0 spacing around (0, 0, 10): put the jammer on the first UAV.
        let p0 = w.uavs[0].s.position();
        w.disturbances[0].state.x = p0[0];
        w.disturbances[0].state.y = p0[1];
        w.disturbances[0].state.h = p0[2];
        w.cfg.channel.paper.pi = 1e6;
        w.cfg.channel.paper.jam_range = 1.5 * w.cfg.swarm.d0;
        let l = links(&mut w);
        assert!(l[0].heard.is_empty(), "{:?}", l[0].heard);
        assert!(l[0].jamming.0 > 0.0);
        let far = l.iter().enumerate().max_by(|a, b| {
            let d = |i: usize| norm(sub(w.uavs[i].s.position(), p0));
            d(a.0).total_cmp(&d(b.0))
        });
        let (far_id, far_links) = far.expect("UAVs");
        assert!(!far_links.heard.is_empty(), "UAV {far_id} is out of range");
        assert_eq!(far_links.jamming.0, 0.0);
        assert!(w.uavs[0].sinr < w.uavs[far_id].sinr);
    }

    #[test]
    fn realistic_channel_decides_the_links() {
        let mut w = world(16, 0);
        w.cfg.channel.mode = ChannelMode::Realistic;
        w.cfg.channel.realistic.fading = false;
        // An impossible link budget: nothing gets through.
        w.cfg.channel.realistic.tx_power_dbm = -200.0;
        let l = links(&mut w);
        assert!(l.iter().all(|u| u.heard.is_empty()));
        w.cfg.channel.in_the_loop = false;
        let l = links(&mut w);
        assert!(l.iter().all(|u| u.heard.len() == w.cfg.swarm.k.min(15)));
    }
}
