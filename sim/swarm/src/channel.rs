//! The radio channel as the world uses it: per receiver the jamming it suffers this step, per link its SINR, and
//! whether a packet gets through (threshold or packet-error curve). The formulas are `radio`'s ([`radio::PaperSinr`],
//! [`radio::RealisticChannel`]); this module picks the mode and supplies line of sight from the site (ray cast) when
//! the realistic channel asks for it. SINRs are linear.

use rand::Rng;
use site::Obstacles;

use crate::config::{ChannelConfig, ChannelMode, LinkModel};
use crate::controller::{V3, norm, sub};

/// The jamming at one receiver in one step, in the mode's units (paper: linear interference power; realistic:
/// summed interference in mW, fading drawn once per step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jamming(pub f64);

pub struct Channel<'a> {
    pub cfg: &'a ChannelConfig,
    pub obstacles: &'a dyn Obstacles,
    /// `link_threshold_db` as a linear SINR.
    threshold: f64,
}

fn vec3(a: V3) -> glam::Vec3 {
    glam::Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

impl<'a> Channel<'a> {
    pub fn new(cfg: &'a ChannelConfig, obstacles: &'a dyn Obstacles) -> Self {
        Self {
            cfg,
            obstacles,
            threshold: 10f64.powf(cfg.link_threshold_db / 10.0),
        }
    }

    /// Line of sight between two points: asked of the site only when the realistic channel uses ray casts.
    fn los(&self, a: V3, b: V3) -> Option<bool> {
        (self.cfg.realistic.los == radio::LosMode::Raycast)
            .then(|| self.obstacles.line_of_sight(vec3(a), vec3(b)))
    }

    /// The jamming at receiver `rx` from jammers at `jammers` (the caller passes those within range).
    pub fn jamming<R: Rng + ?Sized>(&self, rx: V3, jammers: &[V3], rng: &mut R) -> Jamming {
        match self.cfg.mode {
            ChannelMode::Paper => Jamming(
                self.cfg
                    .paper
                    .interference(jammers.iter().map(|&q| norm(sub(q, rx)))),
            ),
            ChannelMode::Realistic => {
                let ch = &self.cfg.realistic;
                Jamming(
                    jammers
                        .iter()
                        .map(|&q| {
                            radio::dbm_to_mw(
                                ch.rx_power_dbm(q, rx, self.los(q, rx), rng) - ch.tx_power_dbm
                                    + self.cfg.jammer_power_dbm,
                            )
                        })
                        .sum(),
                )
            }
        }
    }

    /// Linear SINR of the link `tx → rx` at a receiver that suffers `jam`.
    pub fn sinr<R: Rng + ?Sized>(&self, tx: V3, rx: V3, jam: Jamming, rng: &mut R) -> f64 {
        match self.cfg.mode {
            ChannelMode::Paper => self.cfg.paper.sinr_with(norm(sub(tx, rx)), jam.0),
            ChannelMode::Realistic => {
                let ch = &self.cfg.realistic;
                let signal = ch.rx_power_dbm(tx, rx, self.los(tx, rx), rng);
                10f64.powf(ch.sinr_db_with(signal, jam.0) / 10.0)
            }
        }
    }

    /// Whether a packet over a link of linear SINR `sinr` gets through.
    pub fn delivers<R: Rng + ?Sized>(&self, sinr: f64, rng: &mut R) -> bool {
        let thr_db = self.cfg.link_threshold_db;
        match self.cfg.link {
            LinkModel::Threshold => sinr >= self.threshold,
            LinkModel::Logistic => {
                let db = 10.0 * sinr.max(1e-30).log10();
                let p = 1.0 / (1.0 + (-(db - thr_db) / self.cfg.link_width_db).exp());
                rng.random::<f64>() < p
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rng() -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(3)
    }

    #[test]
    fn paper_mode_is_radios_formula() {
        let cfg = ChannelConfig::default();
        let ground = site::GroundPlane::default();
        let ch = Channel::new(&cfg, &ground);
        let mut r = rng();
        let jam = ch.jamming([0.0; 3], &[[2.0, 0.0, 0.0], [50.0, 0.0, 0.0]], &mut r);
        let direct = cfg.paper.sinr(1.5, [2.0, 50.0]);
        assert_eq!(ch.sinr([1.5, 0.0, 0.0], [0.0; 3], jam, &mut r), direct);
    }

    #[test]
    fn threshold_and_packet_error_curve() {
        let mut cfg = ChannelConfig::default();
        let ground = site::GroundPlane::default();
        let thr = 10f64.powf(cfg.link_threshold_db / 10.0);
        let mut r = rng();
        {
            let ch = Channel::new(&cfg, &ground);
            assert!(ch.delivers(thr, &mut r));
            assert!(!ch.delivers(thr * 0.99, &mut r));
        }
        cfg.link = LinkModel::Logistic;
        let ch = Channel::new(&cfg, &ground);
        let rate = |db_above: f64, r: &mut rand_chacha::ChaCha8Rng| {
            let s = 10f64.powf((cfg.link_threshold_db + db_above) / 10.0);
            (0..4000).filter(|_| ch.delivers(s, r)).count() as f64 / 4000.0
        };
        assert!((rate(0.0, &mut r) - 0.5).abs() < 0.04);
        assert!(rate(10.0, &mut r) > 0.98);
        assert!(rate(-10.0, &mut r) < 0.02);
    }

    #[test]
    fn realistic_links_behind_a_wall_are_weaker() {
        let mut cfg = ChannelConfig {
            mode: ChannelMode::Realistic,
            ..Default::default()
        };
        cfg.realistic.fading = false;
        cfg.realistic.los = radio::LosMode::Raycast;
        let wall = site::SiteMesh::from_triangles(
            vec![
                glam::Vec3::new(5.0, -50.0, -10.0),
                glam::Vec3::new(5.0, 50.0, -10.0),
                glam::Vec3::new(5.0, 0.0, 100.0),
            ],
            vec![[0, 1, 2]],
            "wall",
        )
        .expect("a valid triangle");
        let open = site::GroundPlane::default();
        let mut r = rng();
        let blocked = Channel::new(&cfg, &wall).sinr(
            [0.0, 0.0, 10.0],
            [10.0, 0.0, 10.0],
            Jamming(0.0),
            &mut r,
        );
        let clear = Channel::new(&cfg, &open).sinr(
            [0.0, 0.0, 10.0],
            [10.0, 0.0, 10.0],
            Jamming(0.0),
            &mut r,
        );
        assert!(
            10.0 * (clear / blocked).log10() > 10.0,
            "{clear} vs {blocked}"
        );
    }
}
