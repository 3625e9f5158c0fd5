//! Adam (PyTorch's defaults: β = (0.9, 0.999), ε = 1e-8) with the global
//! gradient-norm clipping of rsl_rl (`clip_grad_norm_` over all parameters).

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub step: u64,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl Adam {
    pub fn new(parameters: usize) -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            step: 0,
            m: vec![0.0; parameters],
            v: vec![0.0; parameters],
        }
    }

    /// Scales `grads` so that their global L2 norm is at most `max_norm`;
    /// returns the norm before scaling.
    pub fn clip_grad_norm(grads: &mut [f32], max_norm: f64) -> f64 {
        let norm = grads
            .iter()
            .map(|&g| (g as f64) * (g as f64))
            .sum::<f64>()
            .sqrt();
        // PyTorch: coefficient max_norm / (norm + 1e-6), applied when below 1.
        let coef = max_norm / (norm + 1e-6);
        if coef < 1.0 {
            for g in grads.iter_mut() {
                *g = (*g as f64 * coef) as f32;
            }
        }
        norm
    }

    pub fn update(&mut self, params: &mut [f32], grads: &[f32], lr: f64) {
        self.step += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let bias1 = 1.0 - b1.powi(self.step as i32);
        let bias2 = 1.0 - b2.powi(self.step as i32);
        let step_size = lr / bias1;
        let (b1f, b2f) = (b1 as f32, b2 as f32);
        for i in 0..params.len() {
            let g = grads[i];
            self.m[i] = b1f * self.m[i] + (1.0 - b1f) * g;
            self.v[i] = b2f * self.v[i] + (1.0 - b2f) * g * g;
            let denom = (self.v[i] as f64 / bias2).sqrt() + self.eps;
            params[i] -= (step_size * self.m[i] as f64 / denom) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_adam_step_moves_each_parameter_by_the_learning_rate() {
        // With bias correction, step 1 moves by lr · g/|g| (up to ε).
        let mut adam = Adam::new(2);
        let mut p = [1.0f32, -2.0];
        adam.update(&mut p, &[0.5, -3.0], 0.1);
        assert!(
            (p[0] - 0.9).abs() < 1e-6 && (p[1] + 1.9).abs() < 1e-6,
            "{p:?}"
        );
    }

    #[test]
    fn gradient_clipping_scales_to_the_maximum_norm() {
        let mut g = [3.0f32, 4.0];
        let norm = Adam::clip_grad_norm(&mut g, 1.0);
        assert!((norm - 5.0).abs() < 1e-12);
        assert!((g[0] - 0.6).abs() < 1e-6 && (g[1] - 0.8).abs() < 1e-6);
        let mut small = [0.1f32, 0.0];
        Adam::clip_grad_norm(&mut small, 1.0);
        assert_eq!(small, [0.1, 0.0]);
    }
}
