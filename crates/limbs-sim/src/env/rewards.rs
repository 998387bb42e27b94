//! Rewards (steps 3 and 7 of a step): assembly membership is frozen before the physics in an
//! [`AssemblySnapshot`], and every limb is paid its assembly's reward after it.
//!
//! * Stand-up: the height (m) of the assembly's highest point, after the step.
//! * Locomotion: the assembly's centre-of-mass displacement along +X (m) over the step
//!   (limb masses are equal, so the centre of mass is the mean limb centre).

use crate::config::Task;
use crate::graph::AssemblyGraph;
use crate::limb::LimbState;

use super::Env;

/// Who belonged to which assembly when the step began, and what the reward needs of the
/// assemblies then. Kept between steps to avoid allocation; the graph may change during
/// the step (links close), the snapshot does not.
#[derive(Debug, Clone, Default)]
pub(super) struct AssemblySnapshot {
    /// Assembly index of each limb.
    of_limb: Vec<u32>,
    /// Limbs per assembly.
    sizes: Vec<f32>,
    /// Centre-of-mass x (m) of each assembly when the snapshot was taken (locomotion).
    x_before: Vec<f32>,
    /// Per-assembly working values after the physics (highest point or summed x).
    after: Vec<f32>,
}

impl AssemblySnapshot {
    /// An empty snapshot for `n` limbs.
    pub(super) fn new(n: usize) -> Self {
        Self {
            of_limb: vec![0; n],
            sizes: Vec::with_capacity(n),
            x_before: Vec::with_capacity(n),
            after: Vec::with_capacity(n),
        }
    }

    /// Records the assemblies of `graph` and, for locomotion, their centres before the step.
    fn take(&mut self, graph: &AssemblyGraph, states: &[LimbState], task: Task) {
        let k = graph.num_assemblies();
        for (i, a) in self.of_limb.iter_mut().enumerate() {
            *a = graph.assembly_of(i) as u32;
        }
        self.sizes.clear();
        self.sizes.resize(k, 0.0);
        self.x_before.clear();
        self.x_before.resize(k, 0.0);
        for &a in &self.of_limb {
            self.sizes[a as usize] += 1.0;
        }
        if task == Task::Locomotion {
            for (&a, s) in self.of_limb.iter().zip(states) {
                self.x_before[a as usize] += s.position[0];
            }
            for (x, &size) in self.x_before.iter_mut().zip(&self.sizes) {
                *x /= size;
            }
        }
    }

    /// Pays each limb its snapshot assembly's reward for the states after the step.
    fn pay(
        &mut self,
        task: Task,
        states: &[LimbState],
        half_segment: f32,
        radius: f32,
        rewards: &mut [f32],
    ) {
        let k = self.sizes.len();
        self.after.clear();
        match task {
            Task::Standup => {
                self.after.resize(k, f32::MIN);
                for (&a, s) in self.of_limb.iter().zip(states) {
                    let top = s.top(half_segment, radius);
                    if top > self.after[a as usize] {
                        self.after[a as usize] = top;
                    }
                }
                for (r, &a) in rewards.iter_mut().zip(&self.of_limb) {
                    *r = self.after[a as usize];
                }
            }
            Task::Locomotion => {
                self.after.resize(k, 0.0);
                for (&a, s) in self.of_limb.iter().zip(states) {
                    self.after[a as usize] += s.position[0];
                }
                for (r, &a) in rewards.iter_mut().zip(&self.of_limb) {
                    let a = a as usize;
                    *r = self.after[a] / self.sizes[a] - self.x_before[a];
                }
            }
        }
    }
}

impl Env {
    /// Step 3: freezes assembly membership (and locomotion's starting centres) for the reward.
    pub(super) fn freeze_assemblies_for_reward(&mut self) {
        self.snapshot.take(&self.graph, &self.states, self.cfg.task);
    }

    /// Step 7: every limb's reward, by its frozen assembly.
    pub(super) fn compute_rewards(&mut self) {
        let (hs, r) = (self.cfg.limb.half_segment(), self.cfg.limb.radius);
        self.snapshot
            .pay(self.cfg.task, &self.states, hs, r, &mut self.rewards);
    }

    /// The episode's assembly statistics after the step.
    pub(super) fn update_assembly_stats(&mut self) {
        let n = self.states.len();
        self.stats.mean_assembly_size = n as f32 / self.graph.num_assemblies() as f32;
        self.stats.max_assembly_size = self.graph.max_assembly_size();
    }
}
