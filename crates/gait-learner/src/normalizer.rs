//! rsl_rl's empirical observation normalisation (`EmpiricalNormalization`):
//! a running mean and variance over every observation seen while training,
//! applied the same way at training, evaluation and export as
//! `(x − mean) / (√var + eps)`, eps = 1e-2.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
    pub eps: f64,
}

impl Normalizer {
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 0.0,
            eps: 1e-2,
        }
    }

    /// Merges a batch (`rows × dim`) into the running statistics (Chan's
    /// parallel update, as rsl_rl does).
    pub fn update(&mut self, batch: &[f32], rows: usize) {
        let dim = self.mean.len();
        if rows == 0 {
            return;
        }
        let n = rows as f64;
        let total = self.count + n;
        for k in 0..dim {
            let mut m = 0.0;
            for r in 0..rows {
                m += batch[r * dim + k] as f64;
            }
            m /= n;
            let mut v = 0.0;
            for r in 0..rows {
                v += (batch[r * dim + k] as f64 - m).powi(2);
            }
            v /= n;
            let delta = m - self.mean[k];
            let new_mean = self.mean[k] + delta * n / total;
            let m2 = self.var[k] * self.count + v * n + delta * delta * self.count * n / total;
            self.mean[k] = new_mean;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// Normalises rows in place.
    /// Raw observations from normalised ones: the inverse of `apply`.
    pub fn invert(&self, x: &mut [f32]) {
        let dim = self.mean.len();
        for row in x.chunks_mut(dim) {
            for k in 0..dim {
                row[k] = (row[k] as f64 * (self.var[k].sqrt() + self.eps) + self.mean[k]) as f32;
            }
        }
    }

    pub fn apply(&self, x: &mut [f32]) {
        let dim = self.mean.len();
        for row in x.chunks_mut(dim) {
            for k in 0..dim {
                row[k] = ((row[k] as f64 - self.mean[k]) / (self.var[k].sqrt() + self.eps)) as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_statistics_equal_the_batch_statistics() {
        let data: Vec<f32> = (0..100)
            .map(|i| (i as f32 * 0.37).sin() * 3.0 + 1.0)
            .collect();
        let mut n = Normalizer::new(1);
        n.update(&data[..30], 30);
        n.update(&data[30..], 70);
        let mean = data.iter().map(|&x| x as f64).sum::<f64>() / 100.0;
        let var = data.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / 100.0;
        assert!((n.mean[0] - mean).abs() < 1e-9 && (n.var[0] - var).abs() < 1e-9);
        let mut x = [mean as f32];
        n.apply(&mut x);
        assert!(x[0].abs() < 1e-6);
    }
}
