//! The sensory path between the plant and Affetto's PID: the robot PC samples every joint's
//! potentiometer and chamber pressures at 100 Hz, and the host (affctrllib) keeps a moving
//! average over the last `n` samples:
//!
//! `q̄(k) = (1/n) Σ_{i=0}^{n−1} q(k−i)`,  `dq(k) = (q̄(k) − q̄(k−1)) · f_sensory`.
//!
//! The PID reads `q̄` and `dq`, so the filter adds `(n − 1)/2` samples of lag to the loop (50 ms
//! for n = 11 at 100 Hz). [`MovingAverage`] is that filter; the Affetto driver uses it on real
//! packets and [`crate::SimArm`] on its simulated ones.

use std::collections::VecDeque;

/// affctrllib's `Filter`: a moving average over the last `n_points` samples.
///
/// One deviation: affctrllib starts its buffer at zeros and relies on an idle phase before
/// control starts; here the buffer starts filled with the first sample, which is the same once
/// `n` samples have arrived and never shows the start-up ramp from 0.
#[derive(Debug, Clone)]
pub struct MovingAverage {
    buffer: VecDeque<f64>,
    sum: f64,
    n_points: usize,
    since_resum: u32,
}

impl MovingAverage {
    /// A filter over `n_points` samples (at least 1).
    pub fn new(n_points: usize) -> Self {
        Self {
            buffer: VecDeque::with_capacity(n_points.max(1)),
            sum: 0.0,
            n_points: n_points.max(1),
            since_resum: 0,
        }
    }

    /// Adds a sample and returns the current average. The first sample fills the buffer.
    pub fn update(&mut self, x: f64) -> f64 {
        if self.buffer.is_empty() {
            self.fill(x);
            return x;
        }
        self.buffer.push_back(x);
        let old = self.buffer.pop_front().unwrap_or(x);
        self.sum += x - old;
        // Re-sum now and then so rounding never accumulates over hours of packets.
        self.since_resum += 1;
        if self.since_resum >= 1000 || !self.sum.is_finite() {
            self.since_resum = 0;
            self.sum = self.buffer.iter().sum();
        }
        self.sum / self.n_points as f64
    }

    /// Forgets the history: the buffer holds `x` `n` times (a joint known to be at rest).
    pub fn fill(&mut self, x: f64) {
        self.buffer.clear();
        self.buffer.extend(std::iter::repeat_n(x, self.n_points));
        self.sum = x * self.n_points as f64;
        self.since_resum = 0;
    }

    /// The current average (`None` before the first sample).
    pub fn value(&self) -> Option<f64> {
        (!self.buffer.is_empty()).then(|| self.sum / self.n_points as f64)
    }

    /// The filter length.
    pub fn n_points(&self) -> usize {
        self.n_points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_matches_the_definition() {
        let mut f = MovingAverage::new(3);
        assert_eq!(f.value(), None);
        assert_eq!(f.update(3.0), 3.0);
        assert!((f.update(6.0) - 4.0).abs() < 1e-12); // (3 + 3 + 6) / 3
        assert!((f.update(9.0) - 6.0).abs() < 1e-12); // (3 + 6 + 9) / 3
        assert!((f.update(0.0) - 5.0).abs() < 1e-12); // (6 + 9 + 0) / 3
        f.fill(2.0);
        assert_eq!(f.value(), Some(2.0));
        assert!((f.update(5.0) - 3.0).abs() < 1e-12);
    }
}
