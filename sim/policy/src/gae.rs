//! Generalised advantage estimation (Schulman et al. 2016), CleanRL's form: `dones[t]` says the episode ended
//! before observation `t`, so `1 − dones[t+1]` cuts the bootstrap at episode ends. Buffers are `[t * envs + e]`.

/// Advantages and returns (`A + V`) of a rollout of `steps x envs`.
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[f32],
    next_value: &[f32],
    next_done: &[f32],
    envs: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let steps = rewards.len() / envs;
    let mut adv = vec![0.0f32; rewards.len()];
    for e in 0..envs {
        let mut last = 0.0f32;
        for t in (0..steps).rev() {
            let (nonterminal, next_v) = if t + 1 == steps {
                (1.0 - next_done[e], next_value[e])
            } else {
                (1.0 - dones[(t + 1) * envs + e], values[(t + 1) * envs + e])
            };
            let i = t * envs + e;
            let delta = rewards[i] + gamma * next_v * nonterminal - values[i];
            last = delta + gamma * lambda * nonterminal * last;
            adv[i] = last;
        }
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_case() {
        // One env, 3 steps, an episode end before step 2; γ = 0.5, λ = 0.5.
        let r = [1.0, 2.0, 3.0];
        let v = [0.5, 1.0, 2.0];
        let d = [0.0, 0.0, 1.0];
        let (adv, ret) = gae(&r, &v, &d, &[4.0], &[0.0], 1, 0.5, 0.5);
        // t = 2: δ = 3 + 0.5·4 − 2 = 3; A = 3.
        // t = 1: next obs starts a new episode: δ = 2 − 1 = 1; A = 1.
        // t = 0: δ = 1 + 0.5·1 − 0.5 = 1; A = 1 + 0.25·1 = 1.25.
        let expect = [1.25, 1.0, 3.0];
        for k in 0..3 {
            assert!((adv[k] - expect[k]).abs() < 1e-6, "{adv:?}");
            assert!((ret[k] - (expect[k] + v[k])).abs() < 1e-6);
        }
        // Two envs interleaved give each env's own answer.
        let r2 = [1.0, 0.0, 2.0, 0.0, 3.0, 0.0];
        let v2 = [0.5, 0.0, 1.0, 0.0, 2.0, 0.0];
        let d2 = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let (adv2, _) = gae(&r2, &v2, &d2, &[4.0, 0.0], &[0.0, 0.0], 2, 0.5, 0.5);
        assert_eq!([adv2[0], adv2[2], adv2[4]], [adv[0], adv[1], adv[2]]);
        assert_eq!([adv2[1], adv2[3], adv2[5]], [0.0, 0.0, 0.0]);
    }
}
