//! Observation normalisation, shared by all limbs, as in OpenAI baselines' `VecNormalize`:
//! running per-component statistics, and the clipped standardisation an agent acts on.

use serde::{Deserialize, Serialize};

/// Clip of normalised observations (in standard deviations).
pub const OBS_CLIP: f32 = 10.0;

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

    /// Checks statistics read from a file: `dim` components, finite means, finite
    /// non-negative variances and a finite positive count.
    pub fn check(&self, dim: usize) -> Result<(), crate::PolicyError> {
        let bad = |m: String| Err(crate::PolicyError::Checkpoint(m));
        if self.mean.len() != dim || self.var.len() != dim {
            return bad(format!(
                "observation statistics of {} and {} components; the policy observes {dim}",
                self.mean.len(),
                self.var.len()
            ));
        }
        if self.mean.iter().any(|m| !m.is_finite()) {
            return bad("observation means are not finite".into());
        }
        if self.var.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return bad("observation variances are not finite numbers >= 0".into());
        }
        if !(self.count.is_finite() && self.count > 0.0) {
            return bad(format!(
                "observation count {}; expected a finite number > 0",
                self.count
            ));
        }
        Ok(())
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
        out.resize(batch.len() / dim * dim, 0.0);
        let inv: Vec<f32> = self
            .var
            .iter()
            .map(|v| (1.0 / (v + 1e-8).sqrt()) as f32)
            .collect();
        let mean: Vec<f32> = self.mean.iter().map(|&m| m as f32).collect();
        // Written in place rather than pushed, so that the loop vectorises.
        for (row, dst) in batch.chunks_exact(dim).zip(out.chunks_exact_mut(dim)) {
            for (((o, &x), &m), &i) in dst.iter_mut().zip(row).zip(&mean).zip(&inv) {
                *o = ((x - m) * i).clamp(-clip, clip);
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

    #[test]
    fn statistics_read_from_a_file_are_checked() {
        let ok = RunningMeanStd::new(4);
        ok.check(4).unwrap();
        let e = ok.check(5).unwrap_err().to_string();
        assert!(
            e.contains("4 and 4 components") && e.contains("observes 5"),
            "{e}"
        );
        let mut bad = ok.clone();
        bad.var[2] = -1.0;
        assert!(bad.check(4).unwrap_err().to_string().contains("variances"));
        let mut bad = ok.clone();
        bad.mean[0] = f64::NAN;
        assert!(bad.check(4).unwrap_err().to_string().contains("means"));
        let mut bad = ok;
        bad.count = 0.0;
        assert!(bad.check(4).unwrap_err().to_string().contains("count"));
    }
}
