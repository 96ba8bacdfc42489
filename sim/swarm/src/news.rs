//! What the UAVs know of each other over the links: each UAV's last news of every other (the position and
//! velocity it broadcast, and when), relayed hop by hop: at each broadcast round a UAV hears the UAVs whose links
//! deliver to it directly, and takes from each of them the news they held before the round where it is newer than
//! its own (one hop per round). News ages: [`Heard::predict`] carries a position forward by its velocity and grows
//! its standard deviation with the age, the one formula for friend-or-foe and for keeping apart from a neighbour
//! whose link failed.

use crate::vec3::{V3, add, scale};

/// A friend as the swarm knows it: the position last heard from it over the links, carried forward by its broadcast
/// velocity to now, with the standard deviation per axis that the age of the news allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friend {
    pub position: V3,
    pub sigma: f64,
}

/// One piece of news of a UAV: its broadcast state and the time it was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heard {
    pub position: V3,
    pub velocity: V3,
    pub t: f64,
}

impl Heard {
    /// Where the UAV is expected at `t`, and the standard deviation per axis: `sigma + sigma_per_s · age`.
    pub fn predict(&self, t: f64, sigma: f64, sigma_per_s: f64) -> Friend {
        let age = (t - self.t).max(0.0);
        Friend {
            position: add(self.position, scale(self.velocity, age)),
            sigma: sigma + sigma_per_s * age,
        }
    }
}

/// Every UAV's news of every other (`n × n`, for the small swarms that fly with cameras).
#[derive(Debug, Clone, Default)]
pub struct News {
    table: Vec<Vec<Option<Heard>>>,
}

impl News {
    pub fn new(n: usize) -> Self {
        Self {
            table: vec![vec![None; n]; n],
        }
    }

    /// One broadcast round at `t`: `links[i]` are the UAVs whose broadcasts reach UAV `i` now.
    pub fn exchange(&mut self, t: f64, links: &[Vec<u32>], positions: &[V3], velocities: &[V3]) {
        let before = self.table.clone();
        for (i, heard) in links.iter().enumerate() {
            for &j in heard {
                let j = j as usize;
                self.table[i][j] = Some(Heard {
                    position: positions[j],
                    velocity: velocities[j],
                    t,
                });
                for (k, news) in before[j].iter().enumerate() {
                    if let Some(n) = news
                        && k != i
                        && self.table[i][k].is_none_or(|own| own.t < n.t)
                    {
                        self.table[i][k] = Some(*n);
                    }
                }
            }
        }
    }

    /// UAV `i`'s news of `j`.
    pub fn get(&self, i: usize, j: usize) -> Option<&Heard> {
        self.table.get(i)?.get(j)?.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn news_is_relayed_one_hop_per_round_and_ages() {
        let pos = [[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [9.0, 0.0, 0.0]];
        let vel = [[0.0; 3], [0.0; 3], [1.0, 0.0, 0.0], [0.0; 3]];
        // 0 hears 1, 1 hears 2; 3 hears nobody and nobody hears 3.
        let links = vec![vec![1], vec![2], vec![], vec![]];
        let mut n = News::new(4);
        n.exchange(0.0, &links, &pos, &vel);
        assert!(n.get(0, 1).is_some());
        assert!(n.get(0, 2).is_none(), "one hop per round");
        n.exchange(1.0, &links, &pos, &vel);
        let relayed = n.get(0, 2).expect("through 1");
        assert_eq!(relayed.t, 0.0, "the news 1 had before the round");
        assert!(n.get(3, 0).is_none() && n.get(0, 3).is_none());
        let f = relayed.predict(2.0, 0.1, 0.5);
        assert_eq!(
            f.position,
            [4.0, 0.0, 0.0],
            "carried forward by its velocity"
        );
        assert!((f.sigma - 1.1).abs() < 1e-12);
    }
}
