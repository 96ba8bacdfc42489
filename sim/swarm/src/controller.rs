//! The kinematic swarm controller (§3 of the design note): velocity synergy, position synergy, invader
//! elasticity, navigation, inertia, random disturbance and the input control ratio.
//! `v_d = w v_i + K ⊙ [c_p u_p + c_v u_v + u_nav + u_e] + η`, then `‖v_d,xy‖ ≤ v_max`.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::config::{ControlRatio, Decay, Elasticity, NoiseKind, Potential, SwarmConfig};

pub use crate::vec3::{V3, add, norm, scale, sub, unit};

/// What one UAV's controller sees this step.
pub struct Inputs<'a> {
    pub p: V3,
    pub v: V3,
    /// Centroid of the UAV's own (sub)swarm.
    pub centroid: V3,
    /// Positions and velocities of the neighbours it hears.
    pub neighbours: &'a [(V3, V3)],
    /// Disturbances within R_c it reacts to (its own sub-swarm's targets excluded).
    pub invaders: &'a [V3],
    pub nav: V3,
    /// Extra term (trap ring spring, policy action), added inside the bracket.
    pub extra: V3,
    /// Time since the start of the run (for `decay = "time"`).
    pub t: f64,
}

/// Olfati-Saber σ-norm.
pub fn sigma_norm(z: f64, eps: f64) -> f64 {
    ((1.0 + eps * z * z).sqrt() - 1.0) / eps
}

/// Olfati-Saber bump function ρ_h.
pub fn bump(z: f64, h: f64) -> f64 {
    if z < h {
        1.0
    } else if z <= 1.0 {
        0.5 * (1.0 + (std::f64::consts::PI * (z - h) / (1.0 - h)).cos())
    } else {
        0.0
    }
}

/// Olfati-Saber action function φ(z) = ½[(a+b)σ1(z+c) + (a−b)].
pub fn phi(z: f64, a: f64, b: f64) -> f64 {
    let c = (a - b).abs() / (4.0 * a * b).sqrt();
    let s1 = |x: f64| x / (1.0 + x * x).sqrt();
    0.5 * ((a + b) * s1(z + c) + (a - b))
}

/// Position-synergy term `u_p` (mean over neighbours).
pub fn position_synergy(c: &SwarmConfig, p: V3, neighbours: &[(V3, V3)], t: f64) -> V3 {
    if neighbours.is_empty() {
        return [0.0; 3];
    }
    let mut u = [0.0; 3];
    for (pj, _) in neighbours {
        let pij = sub(*pj, p);
        let r = norm(pij).max(1e-9);
        let mag = match c.potential {
            Potential::Synergy => {
                let decay = match c.decay {
                    Decay::Distance => (-c.lambda * r).exp(),
                    Decay::Time => (-c.lambda * t).exp(),
                    Decay::Gaussian => (-c.lambda * r * r).exp(),
                };
                (r - c.d0) * decay
            }
            Potential::OlfatiSaber => {
                let d_a = sigma_norm(c.d0, c.os_eps);
                let r_a = sigma_norm(1.2 * c.d0, c.os_eps);
                let z = sigma_norm(r, c.os_eps);
                bump(z / r_a, c.os_h) * phi(z - d_a, c.os_a, c.os_b)
            }
        };
        u = add(u, scale(pij, mag / r));
    }
    scale(u, 1.0 / neighbours.len() as f64)
}

/// Velocity-synergy (alignment) term `u_v`.
pub fn velocity_synergy(v: V3, neighbours: &[(V3, V3)]) -> V3 {
    if neighbours.is_empty() {
        return [0.0; 3];
    }
    let mut u = [0.0; 3];
    for (_, vj) in neighbours {
        u = add(u, sub(*vj, v));
    }
    scale(u, 1.0 / neighbours.len() as f64)
}

/// Short-range separation `u_s = k_s Σ_{r < r_s} (r_s − r)/r · (p_i − p_j)` (model choice, see config).
pub fn separation(c: &SwarmConfig, p: V3, v: V3, neighbours: &[(V3, V3)]) -> V3 {
    let mut u = [0.0; 3];
    if c.separation_gain == 0.0 {
        return u;
    }
    for (pj, vj) in neighbours {
        // The offset now and, looking ahead, where the pair would be in `separation_lookahead` seconds.
        for d in [
            sub(p, *pj),
            add(sub(p, *pj), scale(sub(v, *vj), c.separation_lookahead)),
        ] {
            let r = norm(d).max(1e-9);
            if r < c.separation_radius {
                u = add(
                    u,
                    scale(d, c.separation_gain * (c.separation_radius - r) / r),
                );
            }
        }
    }
    u
}

/// Invader elasticity `u_e = k_e Σ (R_c − r)(p_i − p_o)/r` over invaders closer than R_c.
/// With `elasticity = "group"`, the push points away from the invader as seen from the group centroid
/// (`centroid`), so a group evades as one body instead of parting around the invader.
pub fn invader_elasticity(c: &SwarmConfig, p: V3, centroid: V3, invaders: &[V3]) -> V3 {
    let mut u = [0.0; 3];
    for po in invaders {
        let d = sub(p, *po);
        let r = norm(d).max(1e-9);
        if r < c.r_c {
            let dir = match c.elasticity {
                Elasticity::Individual => scale(d, 1.0 / r),
                Elasticity::Group => unit(sub(centroid, *po)),
            };
            u = add(u, scale(dir, c.k_e * (c.r_c - r)));
        }
    }
    u
}

/// The whole update; returns `(v_d, u)` where `u = v_d − w v` is the control effort (for energy).
pub fn desired_velocity<R: Rng + ?Sized>(
    c: &SwarmConfig,
    v_max: f64,
    x: &Inputs,
    rng: &mut R,
) -> (V3, V3) {
    let up = position_synergy(c, x.p, x.neighbours, x.t);
    let uv = velocity_synergy(x.v, x.neighbours);
    let ue = invader_elasticity(c, x.p, x.centroid, x.invaders);
    let bracket: V3 = match c.control_ratio_kind {
        ControlRatio::PerAxis => {
            let b = add(
                add(add(scale(up, c.c_p), scale(uv, c.c_v)), add(x.nav, ue)),
                x.extra,
            );
            [
                b[0] * c.control_ratio[0],
                b[1] * c.control_ratio[1],
                b[2] * c.control_ratio[2],
            ]
        }
        ControlRatio::PerBehaviour => {
            let [kp, kv, kn] = c.control_ratio;
            add(
                add(
                    add(scale(up, kp), scale(uv, kv)),
                    scale(add(x.nav, x.extra), kn),
                ),
                scale(ue, kp),
            )
        }
    };
    let eta: V3 = match c.noise_kind {
        NoiseKind::Uniform => std::array::from_fn(|_| {
            if c.noise > 0.0 {
                rng.random_range(-c.noise..=c.noise)
            } else {
                0.0
            }
        }),
        NoiseKind::Gaussian => {
            let n = Normal::new(0.0, c.noise.max(1e-300)).expect("sigma >= 0");
            std::array::from_fn(|_| if c.noise > 0.0 { n.sample(rng) } else { 0.0 })
        }
    };
    let clip = |mut vd: V3| {
        let sxy = (vd[0] * vd[0] + vd[1] * vd[1]).sqrt();
        if sxy > v_max {
            vd[0] *= v_max / sxy;
            vd[1] *= v_max / sxy;
        }
        vd
    };
    // Separation acts after the speed clip, so cruising at v_max does not mask it (a trailing UAV brakes).
    let vd = clip(add(
        clip(add(add(scale(x.v, c.inertia), bracket), eta)),
        separation(c, x.p, x.v, x.neighbours),
    ));
    (vd, sub(vd, scale(x.v, c.inertia)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn olfati_saber_oracles() {
        // a = b gives c = 0 and φ(z) = a σ1(z).
        for z in [-2.0, -0.5, 0.0, 0.7, 3.0] {
            assert!((phi(z, 5.0, 5.0) - 5.0 * z / (1.0f64 + z * z).sqrt()).abs() < 1e-12);
        }
        assert_eq!(bump(0.1, 0.2), 1.0);
        assert!((bump(0.6, 0.2) - 0.5).abs() < 1e-12);
        assert_eq!(bump(1.5, 0.2), 0.0);
        assert!((sigma_norm(1.0, 0.1) - ((1.1f64).sqrt() - 1.0) / 0.1).abs() < 1e-12);
    }

    #[test]
    fn cohesion_attracts_beyond_d0_and_repels_inside() {
        let c = SwarmConfig::default();
        let far = position_synergy(&c, [0.0; 3], &[([1.0, 0.0, 0.0], [0.0; 3])], 0.0);
        assert!(far[0] > 0.0);
        let near = position_synergy(&c, [0.0; 3], &[([0.1, 0.0, 0.0], [0.0; 3])], 0.0);
        assert!(near[0] < 0.0);
        let at = position_synergy(&c, [0.0; 3], &[([0.3, 0.0, 0.0], [0.0; 3])], 0.0);
        assert!(at[0].abs() < 1e-12);
    }

    #[test]
    fn invaders_push_away_inside_range_only() {
        let c = SwarmConfig::default();
        let u = invader_elasticity(&c, [0.0; 3], [0.0; 3], &[[5.0, 0.0, 0.0]]);
        assert!((u[0] - -0.2 * 5.0).abs() < 1e-12);
        assert_eq!(
            invader_elasticity(&c, [0.0; 3], [0.0; 3], &[[11.0, 0.0, 0.0]]),
            [0.0; 3]
        );
    }

    #[test]
    fn steady_state_speed_is_clipped() {
        use rand::SeedableRng;
        let c = SwarmConfig {
            noise: 0.0,
            ..Default::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut v = [0.0; 3];
        for _ in 0..100 {
            let x = Inputs {
                p: [0.0; 3],
                v,
                centroid: [0.0; 3],
                neighbours: &[],
                invaders: &[],
                nav: c.f_nav,
                extra: [0.0; 3],
                t: 0.0,
            };
            v = desired_velocity(&c, 0.86, &x, &mut rng).0;
        }
        assert!(((v[0] * v[0] + v[1] * v[1]).sqrt() - 0.86).abs() < 1e-9);
        assert!((v[0] - v[1]).abs() < 1e-12); // along f_nav = (1, 1, 0)
    }
}
