//! Account: the step's bookkeeping after the world moved: control energy, time, UAV–UAV contacts, UAV–site
//! contacts (swept against the obstacles), disturbance hits, each disturbance's closest approach to the parent,
//! the sub-swarms' centroid paths, and for the outputs the disturbances' labels from the threat picture (which
//! sub-swarm confronts each, when a confirmed track first stood for it after it came within R_c).

use std::collections::BTreeSet;

use crate::controller::{norm, sub};
use crate::fission::Phase;
use crate::grid::Grid;
use crate::step::control::Control;
use crate::step::sense::Sensed;
use crate::world::World;

pub fn account(w: &mut World, sensed: &Sensed, controls: &[Control]) {
    let dt = w.cfg.time.dt_swarm;
    let mut energy = 0.0;
    for (u, c) in w.uavs.iter_mut().zip(controls) {
        let e = (c.u[0] * c.u[0] + c.u[1] * c.u[1] + c.u[2] * c.u[2]) * dt;
        u.energy += e;
        u.step_energy = e;
        energy += e;
    }
    w.step_energy = energy;
    w.t += dt;
    w.steps += 1;
    contacts(w, sensed);
    let stats = w.group_stats();
    for d in w.disturbances.iter_mut() {
        d.min_parent_distance = d
            .min_parent_distance
            .min(norm(sub(d.position(), stats[0].centroid)));
    }
    for s in w.subswarms.iter_mut().filter(|s| s.phase != Phase::Done) {
        let c = stats[s.id].centroid;
        if let Some(l) = s.last_centroid {
            s.centroid_path += norm(sub(c, l));
        }
        s.last_centroid = Some(c);
    }
    label_disturbances(w, stats[0].centroid);
}

/// For the outputs only (trajectory colours, the counterpoint and decision metrics; the swarm never reads this):
/// a disturbance takes the group of the nearest live threat within `R_c / 4` of it, and once it has come within
/// R_c of the parent centroid, the first time such a threat stands for it is its `tracked_at`.
pub fn label_disturbances(w: &mut World, c_parent: [f64; 3]) {
    let gate = w.cfg.swarm.r_c / 4.0;
    let r_c = w.cfg.swarm.r_c;
    let t = w.t;
    for d in w.disturbances.iter_mut() {
        let p = d.position();
        let nearest = w
            .threats
            .iter()
            .filter(|t| t.alive)
            .map(|t| (norm(sub(t.position, p)), t.group))
            .filter(|&(r, _)| r <= gate)
            .min_by(|a, b| a.0.total_cmp(&b.0));
        d.group = nearest.and_then(|(_, g)| g);
        d.ever_assigned |= d.group.is_some();
        if d.rc_entered_at.is_none() && norm(sub(p, c_parent)) < r_c {
            d.rc_entered_at = Some(t);
        }
        if d.rc_entered_at.is_some() && d.tracked_at.is_none() && nearest.is_some() {
            d.tracked_at = Some(t);
        }
    }
}

/// UAV–UAV contacts (< r_coll), UAV–site contacts and UAV–disturbance hits; new contacts count as events.
pub fn contacts(w: &mut World, before: &Sensed) {
    let r_coll = w.cfg.metrics.r_coll;
    let pos = w.positions();
    let grid = Grid::new(pos.clone(), r_coll.max(1e-3) * 2.0);
    let mut now = BTreeSet::new();
    let mut near = Vec::new();
    for (i, p) in pos.iter().enumerate() {
        grid.within(p, r_coll, Some(i), &mut near);
        for &j in &near {
            if j > i {
                now.insert((i, j));
            }
        }
    }
    w.uav_collisions += now.difference(&w.contacts).count() as u64;
    w.contacts = now;
    let radius = w.cfg.world.uav_radius as f32;
    let f = |v: [f64; 3]| glam::Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
    for (i, p) in pos.iter().enumerate() {
        let hit = w
            .obstacles
            .sweep_hits(f(before.positions[i]), f(*p), radius);
        if hit && !w.site_contact[i] {
            w.site_collisions += 1;
        }
        w.site_contact[i] = hit;
    }
    let r_hit = w.cfg.disturbance.r_hit;
    let mut hits = BTreeSet::new();
    for d in &w.disturbances {
        grid.within(&d.position(), r_hit, None, &mut near);
        for &i in &near {
            hits.insert((d.id, i));
        }
    }
    w.hits += hits.difference(&w.hits_now).count() as u64;
    w.hits_now = hits;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::step::sense::sense;
    use crate::step::tests::world;

    #[test]
    fn energy_time_and_new_contacts_are_counted_once() {
        let mut w = world(2, 0);
        w.cfg.metrics.r_coll = 10.0; // every pair is in contact
        let s = sense(&mut w);
        let c = Control {
            velocity: [0.0; 3],
            u: [1.0, 2.0, 2.0],
        };
        account(&mut w, &s, &[c, c]);
        let dt = w.cfg.time.dt_swarm;
        assert!((w.step_energy - 2.0 * 9.0 * dt).abs() < 1e-12);
        assert_eq!(w.uav_collisions, 1);
        account(&mut w, &s, &[c, c]);
        assert_eq!(w.uav_collisions, 1, "a lasting contact is one collision");
        assert_eq!(w.steps, 2);
        assert!((w.t - 2.0 * dt).abs() < 1e-12);
        assert!((w.uavs[0].energy - 2.0 * 9.0 * dt).abs() < 1e-12);
    }
}
