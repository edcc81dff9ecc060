//! Adam (Kingma & Ba 2015) over a flat parameter vector.
//!
//! With gradient `g` at step `t` (1-based):
//! `m ← β1 m + (1−β1) g`, `v ← β2 v + (1−β2) g²`,
//! `p ← p − lr · m̂ / (√v̂ + ε)` with `m̂ = m / (1−β1ᵗ)`, `v̂ = v / (1−β2ᵗ)`.

use serde::{Deserialize, Serialize};

/// Adam's hyperparameters (defaults: Keras').
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamParams {
    /// Step size (default 1e-3).
    pub learning_rate: f64,
    /// First-moment decay (default 0.9).
    pub beta1: f64,
    /// Second-moment decay (default 0.999).
    pub beta2: f64,
    /// Added to √v̂ (default 1e-7).
    pub epsilon: f64,
}

impl Default for AdamParams {
    fn default() -> Self {
        Self { learning_rate: 1e-3, beta1: 0.9, beta2: 0.999, epsilon: 1e-7 }
    }
}

/// Adam's state for `n` parameters; it carries over between calls to [`Adam::step`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// The hyperparameters.
    pub params: AdamParams,
    m: Vec<f64>,
    v: Vec<f64>,
    t: u64,
}

impl Adam {
    /// Fresh state (zero moments, step 0) for `n` parameters.
    pub fn new(params: AdamParams, n: usize) -> Self {
        Self { params, m: vec![0.0; n], v: vec![0.0; n], t: 0 }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.m.len()
    }

    /// True for zero parameters.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One Adam step on the parameters yielded by `params` (exactly `len()` of them, in the
    /// order of `grads`).
    pub fn step<'a>(&mut self, params: impl IntoIterator<Item = &'a mut f64>, grads: &[f64]) {
        assert_eq!(grads.len(), self.m.len(), "Adam: gradient length");
        self.t += 1;
        let AdamParams { learning_rate, beta1, beta2, epsilon } = self.params;
        let t = self.t as i32;
        let c1 = 1.0 / (1.0 - beta1.powi(t));
        let c2 = 1.0 / (1.0 - beta2.powi(t));
        let mut count = 0;
        for (((p, &g), m), v) in
            params.into_iter().zip(grads).zip(self.m.iter_mut()).zip(self.v.iter_mut())
        {
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *p -= learning_rate * (*m * c1) / ((*v * c2).sqrt() + epsilon);
            count += 1;
        }
        assert_eq!(count, grads.len(), "Adam: parameter count");
    }

    /// [`Adam::step`] on a slice.
    pub fn step_slice(&mut self, params: &mut [f64], grads: &[f64]) {
        self.step(params.iter_mut(), grads);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_about_lr_against_the_gradient_sign() {
        let mut adam = Adam::new(AdamParams::default(), 3);
        let mut p = [1.0, 1.0, 1.0];
        adam.step_slice(&mut p, &[2.0, -0.5, 0.0]);
        assert!((p[0] - (1.0 - 1e-3)).abs() < 1e-9, "{p:?}");
        assert!((p[1] - (1.0 + 1e-3)).abs() < 1e-9, "{p:?}");
        assert_eq!(p[2], 1.0);
        assert_eq!(adam.steps(), 1);
    }

    #[test]
    fn minimises_a_quadratic() {
        let params = AdamParams { learning_rate: 0.05, ..AdamParams::default() };
        let mut adam = Adam::new(params, 2);
        let mut p = [3.0, -2.0];
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 1.0), 2.0 * (p[1] + 0.5)];
            adam.step_slice(&mut p, &g);
        }
        assert!((p[0] - 1.0).abs() < 1e-3 && (p[1] + 0.5).abs() < 1e-3, "{p:?}");
    }
}
