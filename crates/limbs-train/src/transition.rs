//! The one record of what happened at a limb-step, shared by collection, the update and the
//! loss: a rollout is a [`Transitions`] in step order, a shard of a minibatch is the
//! [`Transitions`] of some of its environment steps, and the loss reads one.

use std::ops::Range;

use limbs_policy::Agent;
use limbs_sim::{Forest, OBS_DIM};

/// Limb-steps column by column: row `r` is one limb at one environment step, rows in blocks
/// of `limbs` (one block per environment step, limbs in arena order).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Transitions {
    /// Limbs per environment step (rows per block).
    pub limbs: usize,
    /// Normalised observations the policy acted on, `rows × OBS_DIM`.
    pub obs: Vec<f32>,
    /// The assembly graph the policy acted on, one row per row (blocks as the arenas gave
    /// them, [`limbs_sim::VecEnv::forest`]), so that the update re-evaluates the policy on it.
    pub graph: Forest,
    /// Sampled (unclamped) torques in [−1, 1] units of the torque limit, `rows × 3`.
    pub torque: Vec<f32>,
    /// Link decisions (0/1), per row.
    pub link: Vec<f32>,
    /// Unlink decisions (0/1), per row.
    pub unlink: Vec<f32>,
    /// Log-probability of the whole action at sampling time, per row.
    pub log_prob: Vec<f32>,
    /// Value estimate at sampling time, per row.
    pub value: Vec<f32>,
    /// Scaled reward of the step (with `γ·V(final observation)` folded into a time-limit
    /// truncation's), per row.
    pub reward: Vec<f32>,
    /// Whether the limb's episode ended at this step, per row.
    pub reset: Vec<bool>,
}

impl Transitions {
    /// Rows held.
    pub fn rows(&self) -> usize {
        self.log_prob.len()
    }

    /// Environment steps held (`rows / limbs`).
    pub fn steps(&self) -> usize {
        self.rows().checked_div(self.limbs).unwrap_or(0)
    }

    /// Empties every column (keeping its memory) for rows of `limbs` limbs per step.
    pub fn clear(&mut self, limbs: usize) {
        self.limbs = limbs;
        self.obs.clear();
        self.graph.clear();
        for v in [
            &mut self.torque,
            &mut self.link,
            &mut self.unlink,
            &mut self.log_prob,
            &mut self.value,
            &mut self.reward,
        ] {
            v.clear();
        }
        self.reset.clear();
    }

    /// Reserves room for exactly `rows` more rows in every column.
    pub fn reserve_exact(&mut self, rows: usize) {
        self.obs.reserve_exact(rows * OBS_DIM);
        self.graph.reserve(rows);
        self.torque.reserve_exact(rows * 3);
        for v in [
            &mut self.link,
            &mut self.unlink,
            &mut self.log_prob,
            &mut self.value,
            &mut self.reward,
        ] {
            v.reserve_exact(rows);
        }
        self.reset.reserve_exact(rows);
    }

    /// Appends what the agent did at one environment step of the batch (its last
    /// [`Agent::act_rows`] on `graph`): its samples, one per row, with the normalised
    /// observations and the graph it acted on. The step's rewards and resets follow with
    /// [`Transitions::push_outcome`].
    pub fn push_action(&mut self, agent: &Agent, graph: &Forest) {
        let samples = agent.samples();
        for s in samples {
            self.torque.extend_from_slice(&s.torque);
            self.link.push(s.link as u8 as f32);
            self.unlink.push(s.unlink as u8 as f32);
            self.log_prob.push(s.log_prob);
            self.value.push(s.value);
        }
        self.obs.extend_from_slice(agent.normalized());
        self.graph.extend_from(graph, 0..samples.len());
    }

    /// Appends the rewards and episode ends of the rows last pushed by
    /// [`Transitions::push_action`].
    pub fn push_outcome(&mut self, reward: &[f32], reset: &[bool]) {
        self.reward.extend_from_slice(reward);
        self.reset.extend_from_slice(reset);
    }

    /// Appends rows `rows` of `other` (whole blocks: the graph is re-indexed onto this one's).
    pub fn extend_from(&mut self, other: &Transitions, rows: Range<usize>) {
        let Range { start, end } = rows.clone();
        self.obs
            .extend_from_slice(&other.obs[start * OBS_DIM..end * OBS_DIM]);
        self.graph.extend_from(&other.graph, rows.clone());
        self.torque
            .extend_from_slice(&other.torque[start * 3..end * 3]);
        self.link.extend_from_slice(&other.link[rows.clone()]);
        self.unlink.extend_from_slice(&other.unlink[rows.clone()]);
        self.log_prob
            .extend_from_slice(&other.log_prob[rows.clone()]);
        self.value.extend_from_slice(&other.value[rows.clone()]);
        self.reward.extend_from_slice(&other.reward[rows.clone()]);
        self.reset.extend_from_slice(&other.reset[rows]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three steps of two limbs whose row `r` holds `r` in every column (limb 1 the child
    /// of limb 0 at step 1 only).
    fn three_steps() -> Transitions {
        let mut t = Transitions::default();
        t.clear(2);
        for step in 0..3 {
            let local = if step == 1 { [-1, 0] } else { [-1, -1] };
            t.graph.push_block(&local).unwrap();
        }
        for r in 0..6 {
            let v = r as f32;
            t.obs.extend(std::iter::repeat_n(v, OBS_DIM));
            t.torque.extend([v; 3]);
            for c in [
                &mut t.link,
                &mut t.unlink,
                &mut t.log_prob,
                &mut t.value,
                &mut t.reward,
            ] {
                c.push(v);
            }
            t.reset.push(r % 2 == 1);
        }
        t
    }

    #[test]
    fn extending_from_whole_steps_keeps_every_column_aligned_and_the_graph_local() {
        let all = three_steps();
        assert_eq!((all.rows(), all.steps()), (6, 3));
        let mut shard = Transitions::default();
        shard.clear(2);
        shard.extend_from(&all, 2..4); // step 1
        shard.extend_from(&all, 0..2); // step 0
        assert_eq!((shard.rows(), shard.steps()), (4, 2));
        assert_eq!(shard.log_prob, [2.0, 3.0, 0.0, 1.0]);
        assert_eq!(shard.torque[3..6], [3.0; 3]);
        assert_eq!(shard.obs[OBS_DIM * 2], 0.0);
        assert_eq!(shard.reset, [false, true, false, true]);
        // Step 1's link, re-indexed onto the shard's rows.
        assert_eq!(shard.graph.parents(), [-1, 0, -1, -1]);
        let mut again = Transitions::default();
        again.clear(2);
        again.extend_from(&all, 0..6);
        assert_eq!(again, all);
    }
}
