//! Every constant of the swarm model (`shared/design/swarm-model.md`), with the paper's Table 1 values as
//! defaults. Serde + TOML; `deny_unknown_fields` so a typo names the field; [`SimConfig::validate`] names the field
//! and the allowed range. Lengths and speeds are in the paper's units times `units.length_scale` (metres when a
//! metric site is loaded).

use serde::{Deserialize, Serialize};

mod autopilot;
mod avoidance;
mod channel;
mod disturbance;
mod fission;
mod flocking;
mod metrics;
mod reward;
mod time;
mod world;

pub use autopilot::*;
pub use avoidance::*;
pub use channel::*;
pub use disturbance::*;
pub use fission::*;
pub use flocking::*;
pub use metrics::*;
pub use reward::*;
pub use time::*;
pub use world::*;

use crate::error::{Ranges, SimError};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Seed of every random draw of a run (start positions, disturbances, channel fading, sensor noise).
    pub seed: u64,
    pub time: TimeConfig,
    pub units: UnitsConfig,
    pub world: WorldConfig,
    pub autopilot: AutopilotConfig,
    /// Collision avoidance between swarm steps, at the autopilot's rate (off: the model as written).
    pub avoidance: AvoidanceConfig,
    pub swarm: SwarmConfig,
    pub disturbance: DisturbanceConfig,
    pub fission: FissionConfig,
    pub channel: ChannelConfig,
    pub metrics: MetricsConfig,
    pub reward: RewardConfig,
    pub perception: crate::perception::PerceptionConfig,
    /// The model that flies the UAVs: the paper's autopilot (default) or a rigid-body quadrotor.
    pub vehicle: crate::vehicle::VehicleConfig,
}

impl SimConfig {
    /// Check every field against its allowed range; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.validate_into(&mut Ranges::default())
    }

    /// The allowed range of every field [`validate`](Self::validate) checks (on the defaults, where every check is
    /// made), as its checks state it: the text an out-of-range error prints is the text the config reference
    /// shows. Fields as dotted paths (`time.dt_swarm`; a list's entries as the list), in check order; a field
    /// with several checks has several entries.
    pub fn allowed_ranges() -> Vec<(String, String)> {
        let mut ranges = Ranges::default();
        SimConfig::default()
            .validate_into(&mut ranges)
            .expect("the default config is valid");
        ranges.0.into_vec()
    }

    fn validate_into(&self, ck: &mut Ranges) -> Result<(), SimError> {
        let t = &self.time;
        self.vehicle.validate(t.dt_swarm, t.dt_autopilot)?;
        ck.check(
            "time.dt_swarm",
            t.dt_swarm,
            t.dt_swarm > 0.0 && t.dt_swarm <= 10.0,
            "0 < dt_swarm <= 10 s",
        )?;
        ck.check(
            "time.dt_autopilot",
            t.dt_autopilot,
            t.dt_autopilot > 0.0,
            "> 0 s",
        )?;
        let ratio = t.dt_swarm / t.dt_autopilot;
        ck.check(
            "time.dt_autopilot",
            t.dt_autopilot,
            (ratio - ratio.round()).abs() < 1e-6 && ratio >= 1.0,
            "an integer divisor of time.dt_swarm",
        )?;
        ck.check(
            "time.duration",
            t.duration,
            t.duration > 0.0 && t.duration <= 1e6,
            "0 < duration <= 1e6 s",
        )?;
        ck.check(
            "units.length_scale",
            self.units.length_scale,
            self.units.length_scale > 0.0,
            "> 0",
        )?;
        let av = &self.avoidance;
        ck.check("avoidance.r_safe", av.r_safe, av.r_safe > 0.0, "> 0")?;
        ck.check(
            "avoidance.horizon_s",
            av.horizon_s,
            av.horizon_s > 0.0 && av.horizon_s <= 10.0,
            "0 < horizon_s <= 10 s",
        )?;
        let per = av.every_s / t.dt_autopilot;
        ck.check(
            "avoidance.every_s",
            av.every_s,
            av.every_s <= t.dt_swarm + 1e-9
                && per >= 1.0 - 1e-9
                && (per - per.round()).abs() < 1e-6,
            "a multiple of time.dt_autopilot, at most time.dt_swarm",
        )?;
        ck.check("avoidance.dz", av.dz, av.dz >= 0.0, ">= 0")?;
        ck.check(
            "avoidance.deviation_cost",
            av.deviation_cost,
            av.deviation_cost >= 0.0,
            ">= 0",
        )?;
        let w = &self.world;
        ck.check(
            "world.n_uavs",
            w.n_uavs as f64,
            w.n_uavs >= 1 && w.n_uavs <= 10_000_000,
            "1..=10000000",
        )?;
        ck.check(
            "world.grid_cols",
            w.grid_cols as f64,
            w.grid_cols >= 1,
            ">= 1",
        )?;
        ck.check("world.spread", w.spread, w.spread > 0.0, "> 0")?;
        ck.check(
            "world.altitude_jitter",
            w.altitude_jitter,
            w.altitude_jitter >= 0.0 && w.altitude_jitter < w.altitude,
            "0 <= altitude_jitter < altitude",
        )?;
        ck.check(
            "world.uav_radius",
            w.uav_radius,
            w.uav_radius >= 0.0,
            ">= 0",
        )?;
        let a = &self.autopilot;
        ck.check("autopilot.v_max", a.v_max, a.v_max > 0.0, "> 0")?;
        ck.check(
            "autopilot.v_min",
            a.v_min,
            a.v_min >= 0.0 && a.v_min <= a.v_max,
            "0 <= v_min <= v_max",
        )?;
        ck.check("autopilot.n_max", a.n_max, a.n_max > 0.0, "> 0")?;
        ck.check("autopilot.g", a.g, a.g > 0.0, "> 0")?;
        ck.check("autopilot.v_eps", a.v_eps, a.v_eps > 0.0, "> 0")?;
        ck.check("autopilot.climb_max", a.climb_max, a.climb_max > 0.0, "> 0")?;
        ck.check("autopilot.sink_max", a.sink_max, a.sink_max > 0.0, "> 0")?;
        for (i, p) in a.params.iter().enumerate() {
            ck.check(
                &format!("autopilot.params[{i}]"),
                *p,
                *p > 0.0,
                "> 0 (time constants or gains)",
            )?;
        }
        let s = &self.swarm;
        ck.check("swarm.k", s.k as f64, s.k >= 1, ">= 1")?;
        ck.check(
            "swarm.p_keep",
            s.p_keep,
            s.p_keep > 0.0 && s.p_keep <= 1.0,
            "0 < p_keep <= 1",
        )?;
        ck.check(
            "swarm.r_neighbour",
            s.r_neighbour,
            s.r_neighbour > 0.0,
            "> 0",
        )?;
        ck.check("swarm.d0", s.d0, s.d0 > 0.0, "> 0")?;
        ck.check("swarm.lambda", s.lambda, s.lambda >= 0.0, ">= 0")?;
        ck.check("swarm.r_c", s.r_c, s.r_c > 0.0, "> 0")?;
        ck.check("swarm.k_e", s.k_e, s.k_e >= 0.0, ">= 0")?;
        ck.check(
            "swarm.separation_gain",
            s.separation_gain,
            s.separation_gain >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "swarm.separation_radius",
            s.separation_radius,
            s.separation_radius >= 0.0,
            ">= 0",
        )?;
        ck.check("swarm.noise", s.noise, s.noise >= 0.0, ">= 0")?;
        ck.check(
            "swarm.inertia",
            s.inertia,
            (0.0..1.0).contains(&s.inertia),
            "0 <= inertia < 1",
        )?;
        for (i, v) in s.control_ratio.iter().enumerate() {
            ck.check(&format!("swarm.control_ratio[{i}]"), *v, *v >= 0.0, ">= 0")?;
        }
        for (i, v) in s.f_nav.iter().enumerate() {
            ck.check(&format!("swarm.f_nav[{i}]"), *v, true, "finite")?;
        }
        for (i, v) in s.goal.iter().enumerate() {
            ck.check(&format!("swarm.goal[{i}]"), *v, true, "finite")?;
        }
        let d = &self.disturbance;
        ck.check("disturbance.r_p", d.r_p, d.r_p > 0.0, "> 0")?;
        ck.check("disturbance.speed", d.speed, d.speed >= 0.0, ">= 0")?;
        ck.check("disturbance.r_hit", d.r_hit, d.r_hit >= 0.0, ">= 0")?;
        // Left out is fine; the range is stated either way.
        let s = d.neutralise_after_s.unwrap_or(1.0);
        ck.check(
            "disturbance.neutralise_after_s",
            s,
            s > 0.0,
            "> 0 (or left out: never)",
        )?;
        ck.check(
            "disturbance.fw_v_min",
            d.fw_v_min,
            d.fw_v_min > 0.0 && d.fw_v_min <= d.fw_v_max,
            "0 < fw_v_min <= fw_v_max",
        )?;
        let f = &self.fission;
        ck.check(
            "fission.n_sub",
            f.n_sub as f64,
            f.n_sub >= 1 && f.n_sub < w.n_uavs.max(2),
            "1 <= n_sub < world.n_uavs",
        )?;
        ck.check(
            "fission.n_min",
            f.n_min as f64,
            f.n_min >= 1 && f.n_min <= f.n_max,
            "1 <= n_min <= n_max",
        )?;
        ck.check(
            "fission.group_radius",
            f.group_radius,
            f.group_radius >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "fission.lure_distance",
            f.lure_distance,
            f.lure_distance >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "fission.lure_rearward",
            f.lure_rearward,
            (-2.0..=2.0).contains(&f.lure_rearward),
            "-2..=2 (negative tilts the lure forward)",
        )?;
        ck.check(
            "fission.t_confront_max",
            f.t_confront_max,
            f.t_confront_max > 0.0,
            "> 0 s",
        )?;
        ck.check("fission.d_join", f.d_join, f.d_join > 0.0, "> 0")?;
        let t = f.rearm_after_s.unwrap_or(0.0);
        ck.check(
            "fission.rearm_after_s",
            t,
            t >= 0.0,
            ">= 0 (or leave it out)",
        )?;
        ck.check(
            "fission.detect_margin",
            f.detect_margin,
            f.detect_margin >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "fission.parent_nav_scale_fuse",
            f.parent_nav_scale_fuse,
            (0.0..=1.0).contains(&f.parent_nav_scale_fuse),
            "0..=1",
        )?;
        ck.check(
            "fission.parent_nav_scale_split",
            f.parent_nav_scale_split,
            (0.0..=1.0).contains(&f.parent_nav_scale_split),
            "0..=1",
        )?;
        let m = &self.metrics;
        ck.check("metrics.r_safe", m.r_safe, m.r_safe >= 0.0, ">= 0")?;
        ck.check("metrics.r_cluster", m.r_cluster, m.r_cluster > 0.0, "> 0")?;
        ck.check("metrics.r_coll", m.r_coll, m.r_coll >= 0.0, ">= 0")?;
        ck.check(
            "metrics.trajectory_every",
            m.trajectory_every as f64,
            m.trajectory_every >= 1,
            ">= 1",
        )?;
        let c = &self.channel;
        ck.check("channel.paper.pn", c.paper.pn, c.paper.pn > 0.0, "> 0")?;
        ck.check(
            "channel.paper.alpha",
            c.paper.alpha,
            c.paper.alpha > 0.0,
            "> 0",
        )?;
        ck.check(
            "channel.link_threshold_db",
            c.link_threshold_db,
            c.link_threshold_db.is_finite(),
            "a finite number of dB",
        )?;
        ck.check(
            "channel.link_width_db",
            c.link_width_db,
            c.link_width_db > 0.0 && c.link_width_db.is_finite(),
            "> 0 dB",
        )?;
        let r = &self.reward;
        for (name, w) in [
            ("reward.w_sinr", r.w_sinr),
            ("reward.w_energy", r.w_energy),
            ("reward.w_comm", r.w_comm),
            ("reward.w_risk", r.w_risk),
            ("reward.w_cost", r.w_cost),
        ] {
            ck.check(name, w, w.is_finite(), "a finite number")?;
        }
        let p = &self.perception;
        ck.check(
            "perception.rate_hz",
            p.rate_hz,
            p.rate_hz > 0.0 && p.rate_hz.is_finite(),
            "> 0 (at most one tick happens per swarm step)",
        )?;
        let cam = &p.camera;
        ck.check(
            "perception.camera.width",
            cam.width as f64,
            (8..=4096).contains(&cam.width),
            "8..=4096 pixels",
        )?;
        ck.check(
            "perception.camera.height",
            cam.height as f64,
            (8..=4096).contains(&cam.height),
            "8..=4096 pixels",
        )?;
        ck.check(
            "perception.camera.hfov_deg",
            cam.hfov_deg,
            cam.hfov_deg > 1.0 && cam.hfov_deg < 170.0,
            "1 < hfov_deg < 170",
        )?;
        ck.check(
            "perception.camera.tilt_down_deg",
            cam.tilt_down_deg,
            (-89.0..=89.0).contains(&cam.tilt_down_deg),
            "-89..=89 degrees",
        )?;
        let d = &p.detection;
        ck.check(
            "perception.detection.colour_threshold",
            d.colour_threshold as f64,
            d.colour_threshold > 0.0 && d.colour_threshold < 1.0,
            "0 < threshold < 1",
        )?;
        ck.check(
            "perception.detection.max_range_m",
            d.max_range_m,
            d.max_range_m > 0.0,
            "> 0",
        )?;
        if let Err(e) = d.detector.parse::<crate::perception::DetectorSpec>() {
            return Err(SimError::OutOfRange {
                field: "perception.detection.detector".into(),
                value: format!("{:?}", d.detector),
                allowed: e,
            });
        }
        let (em, ox) = (&d.egomotion, &d.onnx);
        ck.check(
            "perception.detection.egomotion.colour_threshold",
            em.colour_threshold as f64,
            em.colour_threshold > 0.0 && em.colour_threshold < 1.0,
            "0 < threshold < 1",
        )?;
        ck.check(
            "perception.detection.egomotion.occlusion_tolerance",
            em.occlusion_tolerance as f64,
            em.occlusion_tolerance > 0.0 && em.occlusion_tolerance < 1.0,
            "0 < tolerance < 1",
        )?;
        if let Some(c) = ox.confidence {
            ck.check(
                "perception.detection.onnx.confidence",
                c as f64,
                (0.0..1.0).contains(&c),
                "0 <= confidence < 1",
            )?;
        }
        ck.check(
            "perception.detection.onnx.iou",
            ox.iou as f64,
            ox.iou > 0.0 && ox.iou <= 1.0,
            "0 < iou <= 1",
        )?;
        ck.check(
            "perception.detection.onnx.pixel_scale",
            ox.pixel_scale as f64,
            ox.pixel_scale.is_finite() && ox.pixel_scale > 0.0,
            "> 0 (1 for inputs in 0..1, 255 for 0..255)",
        )?;
        for (k, s) in ox.std.iter().enumerate() {
            ck.check(
                &format!("perception.detection.onnx.std[{k}]"),
                *s as f64,
                s.is_finite() && *s > 0.0,
                "> 0",
            )?;
        }
        ck.check(
            "perception.detection.egomotion.grow_tolerance",
            em.grow_tolerance as f64,
            (0.0..1.0).contains(&em.grow_tolerance),
            "0 <= tolerance < 1 (0: no growing)",
        )?;
        ck.check(
            "perception.detection.egomotion.min_seed_fraction",
            em.min_seed_fraction as f64,
            (0.0..=1.0).contains(&em.min_seed_fraction),
            "0..=1",
        )?;
        let c = &p.conditions;
        ck.check(
            "perception.conditions.fog_beta",
            c.fog_beta as f64,
            c.fog_beta >= 0.0 && c.fog_beta.is_finite(),
            ">= 0 per metre",
        )?;
        ck.check(
            "perception.conditions.brightness",
            c.brightness as f64,
            c.brightness > 0.0 && c.brightness <= 4.0,
            "0 < brightness <= 4",
        )?;
        ck.check(
            "perception.conditions.noise_sigma",
            c.noise_sigma as f64,
            (0.0..=0.5).contains(&c.noise_sigma),
            "0..=0.5",
        )?;
        let t = &p.tracker;
        ck.check("perception.tracker.q", t.q, t.q > 0.0, "> 0")?;
        ck.check(
            "perception.tracker.gate_chi2",
            t.gate_chi2,
            t.gate_chi2 > 0.0,
            "> 0",
        )?;
        ck.check(
            "perception.tracker.max_coast_s",
            t.max_coast_s,
            t.max_coast_s > 0.0,
            "> 0",
        )?;
        ck.check(
            "perception.tracker.confirm_n",
            t.confirm_n as f64,
            (1..=32).contains(&t.confirm_n),
            "1..=32 ticks",
        )?;
        ck.check(
            "perception.tracker.confirm_m",
            t.confirm_m as f64,
            t.confirm_m >= 1 && t.confirm_m <= t.confirm_n,
            "1..=confirm_n (M of N)",
        )?;
        ck.check(
            "perception.tracker.friend_fraction",
            t.friend_fraction,
            t.friend_fraction > 0.0 && t.friend_fraction <= 1.0,
            "0 < fraction <= 1",
        )?;
        ck.check(
            "perception.tracker.extent",
            t.extent,
            t.extent >= 0.0,
            ">= 0",
        )?;
        let sw = &self.swarm;
        ck.check(
            "swarm.neighbour_memory_s",
            sw.neighbour_memory_s,
            sw.neighbour_memory_s >= 0.0,
            ">= 0 s",
        )?;
        ck.check(
            "swarm.neighbour_sigma_per_s",
            sw.neighbour_sigma_per_s,
            sw.neighbour_sigma_per_s >= 0.0,
            ">= 0",
        )?;
        let ri = &t.reid;
        ck.check(
            "perception.tracker.reid.memory_s",
            ri.memory_s,
            ri.memory_s >= 0.0,
            ">= 0 s",
        )?;
        ck.check(
            "perception.tracker.reid.max_speed",
            ri.max_speed,
            ri.max_speed >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "perception.tracker.reid.gate",
            ri.gate,
            ri.gate >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "perception.ground_truth_sigma",
            p.ground_truth_sigma,
            p.ground_truth_sigma >= 0.0,
            ">= 0",
        )?;
        let d = &p.detection;
        ck.check(
            "perception.detection.friend_gate_chi2",
            d.friend_gate_chi2,
            d.friend_gate_chi2 > 0.0,
            "> 0",
        )?;
        ck.check(
            "perception.detection.friend_sigma",
            d.friend_sigma,
            d.friend_sigma >= 0.0,
            ">= 0",
        )?;
        ck.check(
            "perception.detection.friend_sigma_per_s",
            d.friend_sigma_per_s,
            d.friend_sigma_per_s >= 0.0,
            ">= 0",
        )?;
        let g = &d.degrade;
        ck.check(
            "perception.detection.degrade.miss_rate",
            g.miss_rate,
            (0.0..=1.0).contains(&g.miss_rate),
            "0..=1",
        )?;
        ck.check(
            "perception.detection.degrade.false_alarms_per_frame",
            g.false_alarms_per_frame,
            g.false_alarms_per_frame >= 0.0 && g.false_alarms_per_frame <= 100.0,
            "0..=100",
        )?;
        ck.check("reward.y_max", r.y_max, r.y_max > 0.0, "> 0")?;
        ck.check("reward.x_max", r.x_max, r.x_max > 0.0, "> 0")?;
        Ok(())
    }

    /// The config with every length and speed multiplied by `units.length_scale` (what the world runs with).
    pub fn scaled(&self) -> SimConfig {
        let s = self.units.length_scale;
        let mut c = self.clone();
        let a = &mut c.autopilot;
        for v in [
            &mut a.v_min,
            &mut a.v_max,
            &mut a.v_eps,
            &mut a.climb_max,
            &mut a.sink_max,
            &mut a.g,
        ] {
            *v *= s;
        }
        c.avoidance.r_safe *= s;
        c.avoidance.dz *= s;
        c.avoidance.deviation_cost *= s;
        let w = &mut c.swarm;
        for v in [
            &mut w.r_neighbour,
            &mut w.d0,
            &mut w.r_c,
            &mut w.noise,
            &mut w.separation_radius,
            &mut w.neighbour_sigma_per_s,
        ] {
            *v *= s;
        }
        w.lambda /= s;
        w.f_nav = w.f_nav.map(|v| v * s);
        w.goal = w.goal.map(|v| v * s);
        let d = &mut c.disturbance;
        for v in [
            &mut d.r_p,
            &mut d.speed,
            &mut d.noise,
            &mut d.fw_v_min,
            &mut d.fw_v_max,
            &mut d.r_hit,
        ] {
            *v *= s;
        }
        let f = &mut c.fission;
        for v in [
            &mut f.group_radius,
            &mut f.r_trap,
            &mut f.detect_margin,
            &mut f.disengage_margin,
            &mut f.d_join,
        ] {
            *v *= s;
        }
        let wo = &mut c.world;
        for v in [
            &mut wo.spread,
            &mut wo.altitude,
            &mut wo.altitude_jitter,
            &mut wo.uav_radius,
        ] {
            *v *= s;
        }
        let m = &mut c.metrics;
        for v in [
            &mut m.r_safe,
            &mut m.r_cluster,
            &mut m.r_coll,
            &mut m.track_match_m,
        ] {
            *v *= s;
        }
        c.channel.paper.d_floor *= s;
        c.channel.paper.jam_range *= s;
        c.reward.y_max *= s;
        c.reward.x_max *= s;
        let b = &mut c.perception.bodies;
        for v in [&mut b.uav_span, &mut b.disturbance_span] {
            *v *= s;
        }
        let d = &mut c.perception.detection;
        d.friend_sigma *= s;
        d.friend_sigma_per_s *= s;
        let r = &mut c.perception.tracker.reid;
        r.max_speed *= s;
        r.gate *= s;
        c.perception.tracker.extent *= s;
        c.perception.ground_truth_sigma *= s;
        c
    }

    /// Number of autopilot steps per swarm step.
    pub fn substeps(&self) -> usize {
        (self.time.dt_swarm / self.time.dt_autopilot).round() as usize
    }
}
