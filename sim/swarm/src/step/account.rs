//! Account: the step's bookkeeping after the world moved: control energy, time, UAV–UAV contacts, UAV–site
//! contacts (swept against the obstacles), disturbance hits, the disturbances a sub-swarm has held long enough to
//! neutralise (`disturbance.neutralise_after_s`), each disturbance's closest approach to the parent,
//! the sub-swarms' centroid paths, and for the outputs the disturbances' labels from the threat picture (which
//! sub-swarm confronts each, when a confirmed track first stood for it after it came within R_c).

use std::collections::BTreeSet;

use crate::controller::{norm, sub};
use crate::fission::{Event, Phase};
use crate::grid::Grid;
use crate::step::control::Control;
use crate::step::sense::Sensed;
use crate::world::{GroupStats, World};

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
    neutralise(w, &stats);
    for d in w.disturbances.iter_mut().filter(|d| d.active()) {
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

/// `disturbance.neutralise_after_s`: a disturbance held within R_c of a sub-swarm's centroid (any sub-swarm still
/// confronting or returning: whichever threat it was sent against) that long in a row is neutralised, logged as a
/// `neutralised` event of that sub-swarm.
pub fn neutralise(w: &mut World, stats: &[GroupStats]) {
    let Some(after) = w.cfg.disturbance.neutralise_after_s else {
        return;
    };
    let (r_c, dt, t) = (w.cfg.swarm.r_c, w.cfg.time.dt_swarm, w.t);
    for d in w.disturbances.iter_mut().filter(|d| d.active()) {
        let p = d.position();
        let holder = w
            .subswarms
            .iter()
            .filter(|s| s.phase != Phase::Done && stats[s.id].count > 0)
            .map(|s| (norm(sub(stats[s.id].centroid, p)), s))
            .filter(|&(r, _)| r < r_c)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, s)| s);
        match holder {
            Some(_) => d.held_s += dt,
            None => d.held_s = 0.0,
        }
        if let Some(s) = holder.filter(|_| d.held_s + 1e-9 >= after) {
            d.neutralised_at = Some(t);
            w.events.push(Event {
                t,
                kind: "neutralised",
                group: s.id,
                members: s.members.clone(),
                disturbances: vec![d.id],
                false_alarm: None,
            });
        }
    }
}

/// For the outputs only (trajectory colours, the counterpoint and decision metrics; the swarm never reads this):
/// a disturbance takes the group of the nearest live threat within `R_c / 4` of it, and once it has come within
/// R_c of the parent centroid, the first time such a threat stands for it is its `tracked_at`.
pub fn label_disturbances(w: &mut World, c_parent: [f64; 3]) {
    let gate = w.cfg.swarm.r_c / 4.0;
    let r_c = w.cfg.swarm.r_c;
    let t = w.t;
    for d in w.disturbances.iter_mut() {
        if !d.active() {
            d.group = None;
            continue;
        }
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
    for d in w.disturbances.iter().filter(|d| d.active()) {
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

    /// Held within R_c of its sub-swarm for `neutralise_after_s`, a disturbance is neutralised once: an event, and
    /// from then on it neither moves nor reaches the ground-truth picture; without the setting it never is.
    #[test]
    fn a_disturbance_held_by_a_sub_swarm_is_neutralised() {
        let mut w = world(8, 1);
        w.cfg.disturbance.neutralise_after_s = Some(3.0);
        let mut at = None;
        for _ in 0..30 {
            w.step();
            if let Some(t) = w.disturbances[0].neutralised_at {
                at.get_or_insert(t);
            }
        }
        let at = at.expect("neutralised within 30 s");
        let fission = w
            .events
            .iter()
            .find(|e| e.kind == "fission")
            .expect("a fission")
            .t;
        assert!(
            at >= fission + 3.0 - 1e-9,
            "held 3 s after the fission at {fission}: {at}"
        );
        let events: Vec<_> = w
            .events
            .iter()
            .filter(|e| e.kind == "neutralised")
            .collect();
        assert_eq!(events.len(), 1);
        assert_eq!((events[0].t, &events[0].disturbances), (at, &vec![0]));
        assert!(!w.disturbances[0].active());
        let p = w.disturbances[0].position();
        for _ in 0..5 {
            w.step();
        }
        assert_eq!(w.disturbances[0].position(), p, "it no longer flies");
        assert!(
            w.threats.iter().all(|t| !t.alive),
            "nor is it sensed: its track is dropped"
        );

        let mut w = world(8, 1);
        for _ in 0..30 {
            w.step();
        }
        assert!(
            w.disturbances[0].active(),
            "neutralise_after_s = None: never"
        );
    }
}
