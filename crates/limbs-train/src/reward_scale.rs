//! Return-based reward scaling (OpenAI baselines' `VecNormalize`): rewards are divided by the
//! running standard deviation of a discounted return, per limb.

use limbs_policy::RunningMeanStd;
use serde::{Deserialize, Serialize};

/// Divides rewards by the running standard deviation of a discounted return, per limb.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    /// Statistics of the discounted return.
    pub rms: RunningMeanStd,
    /// Discounted return so far, per limb row.
    pub ret: Vec<f64>,
    /// Discount.
    pub gamma: f64,
}

impl RewardScaler {
    /// A scaler for `rows` parallel reward streams.
    pub fn new(rows: usize, gamma: f64) -> Self {
        Self {
            rms: RunningMeanStd::new(1),
            ret: vec![0.0; rows],
            gamma,
        }
    }

    /// Scales `rewards` in place (clip ±10), updating the statistics; `done[row]` restarts a stream.
    pub fn scale(&mut self, rewards: &mut [f32], done: &[bool]) {
        let mut rets = Vec::with_capacity(rewards.len());
        for (k, r) in rewards.iter().enumerate() {
            self.ret[k] = self.ret[k] * self.gamma + *r as f64;
            rets.push(self.ret[k] as f32);
        }
        self.rms.update(&rets);
        let inv = 1.0 / (self.rms.var[0] + 1e-8).sqrt();
        for (k, r) in rewards.iter_mut().enumerate() {
            *r = ((*r as f64 * inv) as f32).clamp(-10.0, 10.0);
            if done[k] {
                self.ret[k] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-computed: γ = 0.5, one stream, rewards 1 then 2. Returns 1 and 2.5; the running
    /// statistics start at mean 0, var 1, count 1e-4, so after the first step their variance
    /// is ≈ 1e-4 (a near-zero batch variance dominates) and after the second ≈ 0.56.
    #[test]
    fn rewards_are_divided_by_the_running_std_of_the_discounted_return() {
        let mut s = RewardScaler::new(1, 0.5);
        let mut r = [1.0f32];
        s.scale(&mut r, &[false]);
        let c0: f64 = 1e-4;
        // After one sample of 1: mean ≈ 1, var = c0/(c0+1)·1 + c0·1/(c0+1)²·1.
        let total = c0 + 1.0;
        let var1 = c0 / total + c0 / (total * total);
        assert!((s.rms.var[0] - var1).abs() < 1e-12, "{}", s.rms.var[0]);
        let expect = (1.0 / (var1 + 1e-8).sqrt()).min(10.0) as f32;
        assert_eq!(r[0], expect.clamp(-10.0, 10.0));
        assert_eq!(s.ret[0], 1.0);
        // A reset after the second step restarts the discounted return.
        let mut r = [2.0f32];
        s.scale(&mut r, &[true]);
        assert_eq!(s.ret[0], 0.0);
        let var2 = s.rms.var[0];
        assert!(
            (r[0] as f64 - 2.0 / (var2 + 1e-8).sqrt()).abs() < 1e-5,
            "{} {var2}",
            r[0]
        );
        // Scaled rewards are clipped to ±10.
        assert!(r[0].abs() <= 10.0);
    }

    #[test]
    fn each_limb_row_has_its_own_return() {
        let mut s = RewardScaler::new(2, 0.9);
        let mut r = [1.0f32, -1.0];
        s.scale(&mut r, &[false, false]);
        let mut r = [1.0f32, -1.0];
        s.scale(&mut r, &[false, false]);
        assert!(
            (s.ret[0] - 1.9).abs() < 1e-12 && (s.ret[1] + 1.9).abs() < 1e-12,
            "{:?}",
            s.ret
        );
        assert!(
            r[0] > 0.0 && r[1] < 0.0 && (r[0] + r[1]).abs() < 1e-6,
            "{r:?}"
        );
    }
}
