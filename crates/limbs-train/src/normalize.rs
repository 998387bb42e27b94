//! Running statistics: per-component observation normalisation (shared by all limbs) and
//! return-based reward scaling, both as in OpenAI baselines' `VecNormalize`.

use serde::{Deserialize, Serialize};

/// Running mean and variance (Chan et al. parallel update), in f64.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean per component.
    pub mean: Vec<f64>,
    /// Variance per component.
    pub var: Vec<f64>,
    /// Number of samples seen (starts at a small epsilon).
    pub count: f64,
}

impl RunningMeanStd {
    /// Statistics of `dim` components, mean 0 and variance 1.
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Folds in a batch of rows (`rows × dim`, row-major).
    pub fn update(&mut self, batch: &[f32]) {
        let dim = self.mean.len();
        let n = batch.len() / dim;
        if n == 0 {
            return;
        }
        let mut bmean = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for (m, &x) in bmean.iter_mut().zip(row) {
                *m += x as f64;
            }
        }
        bmean.iter_mut().for_each(|m| *m /= n as f64);
        let mut bvar = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for ((v, &x), m) in bvar.iter_mut().zip(row).zip(&bmean) {
                *v += (x as f64 - m).powi(2);
            }
        }
        bvar.iter_mut().for_each(|v| *v /= n as f64);
        let total = self.count + n as f64;
        for k in 0..dim {
            let delta = bmean[k] - self.mean[k];
            let m2 = self.var[k] * self.count
                + bvar[k] * n as f64
                + delta * delta * self.count * n as f64 / total;
            self.mean[k] += delta * n as f64 / total;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// Writes `(x − mean) / sqrt(var + 1e-8)`, clipped to ±`clip`, into `out`.
    pub fn normalize(&self, batch: &[f32], clip: f32, out: &mut Vec<f32>) {
        let dim = self.mean.len();
        out.clear();
        out.reserve(batch.len());
        let inv: Vec<f32> = self
            .var
            .iter()
            .map(|v| (1.0 / (v + 1e-8).sqrt()) as f32)
            .collect();
        let mean: Vec<f32> = self.mean.iter().map(|&m| m as f32).collect();
        for row in batch.chunks_exact(dim) {
            for k in 0..dim {
                out.push(((row[k] - mean[k]) * inv[k]).clamp(-clip, clip));
            }
        }
    }
}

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

    #[test]
    fn running_stats_match_the_batch_stats() {
        let mut r = RunningMeanStd::new(2);
        let data: Vec<f32> = (0..1000)
            .map(|i| (i % 7) as f32 + if i % 2 == 0 { 0.0 } else { 10.0 })
            .collect();
        r.update(&data[..500]);
        r.update(&data[500..]);
        let col0: Vec<f64> = data.iter().step_by(2).map(|&x| x as f64).collect();
        let m = col0.iter().sum::<f64>() / col0.len() as f64;
        let v = col0.iter().map(|x| (x - m).powi(2)).sum::<f64>() / col0.len() as f64;
        assert!(
            (r.mean[0] - m).abs() < 1e-3 && (r.var[0] - v).abs() < 1e-2,
            "{r:?} vs {m} {v}"
        );
    }
}
