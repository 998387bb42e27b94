//! Generalised advantage estimation with time limits handled correctly.
//!
//! Streams are indexed `[t][k]` (step, parallel stream: one per limb row, or one per
//! environment for joint advantages). `reset[t][k]` means the episode ended at step t, so
//! the next stored step belongs to a new episode and the recursion is cut there. A
//! termination has no future; a time-limit truncation does: the collector folds
//! `γ·V(final observation)` into its reward before calling [`gae`] (treating a time limit
//! as terminal is the classic PPO bug).

/// Advantages and returns of one rollout.
#[derive(Debug, Clone, PartialEq)]
pub struct Advantages {
    /// `A[t][k]`, flattened `t·streams + k`.
    pub advantages: Vec<f32>,
    /// `A + V`, the value targets, same layout.
    pub returns: Vec<f32>,
}

/// Computes GAE(γ, λ) over `steps × streams` values. `last_values[k]` is the value of the
/// observation after the last step; `reset[t][k]` is true when step t ended an episode
/// (terminated or truncated).
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    reset: &[bool],
    last_values: &[f32],
    gamma: f64,
    lambda: f64,
) -> Advantages {
    let k = last_values.len();
    let steps = rewards.len() / k;
    let mut adv = vec![0.0f32; rewards.len()];
    let mut next_adv = vec![0.0f64; k];
    for t in (0..steps).rev() {
        for s in 0..k {
            let i = t * k + s;
            let next_value = if t + 1 < steps {
                values[i + k] as f64
            } else {
                last_values[s] as f64
            };
            // After a reset the next stored value is another episode's: no bootstrap through it.
            let cont = if reset[i] { 0.0 } else { 1.0 };
            let delta = rewards[i] as f64 + gamma * next_value * cont - values[i] as f64;
            next_adv[s] = delta + gamma * lambda * cont * next_adv[s];
            adv[i] = next_adv[s] as f32;
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    Advantages {
        advantages: adv,
        returns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_two_steps_no_reset() {
        // r = [1, 2], V = [0.5, 1.0], V_last = 2, γ = 0.9, λ = 0.8.
        let a = gae(&[1.0, 2.0], &[0.5, 1.0], &[false, false], &[2.0], 0.9, 0.8);
        let d1 = 2.0 + 0.9 * 2.0 - 1.0; // 2.8
        let d0 = 1.0 + 0.9 * 1.0 - 0.5; // 1.4
        let a0 = d0 + 0.9 * 0.8 * d1;
        assert!((a.advantages[1] - d1 as f32).abs() < 1e-6);
        assert!((a.advantages[0] - a0 as f32).abs() < 1e-6);
        assert!((a.returns[0] - (a0 + 0.5) as f32).abs() < 1e-6);
    }

    #[test]
    fn truncation_bootstraps_from_the_folded_value_not_the_next_episode() {
        // Step 0 is truncated: its reward r0 = 1 + γ·V(final) with V(final) = 3 was folded in
        // by the collector; step 1 starts a new episode whose value (100) must not leak back.
        let gamma = 0.9;
        let r0 = 1.0 + gamma * 3.0;
        let a = gae(
            &[r0 as f32, 0.0],
            &[2.0, 100.0],
            &[true, false],
            &[0.0],
            gamma,
            0.95,
        );
        assert!(
            (a.advantages[0] - (r0 - 2.0) as f32).abs() < 1e-5,
            "{:?}",
            a.advantages
        );
        // A terminated step (no bootstrap at all).
        let a = gae(
            &[1.0, 0.0],
            &[2.0, 100.0],
            &[true, false],
            &[0.0],
            gamma,
            0.95,
        );
        assert!((a.advantages[0] - (1.0 - 2.0)).abs() < 1e-6);
    }

    #[test]
    fn streams_are_independent() {
        let a = gae(
            &[1.0, 0.0, 1.0, 0.0],
            &[0.0; 4],
            &[false; 4],
            &[0.0, 10.0],
            1.0,
            1.0,
        );
        assert_eq!(a.advantages, vec![2.0, 10.0, 1.0, 10.0]);
    }
}
