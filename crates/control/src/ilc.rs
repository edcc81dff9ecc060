//! The plain iterative-learning-control baseline: no reservoir, a per-tick correction table
//! `c_{k+1}(t) = Q[c_k(t) + κ e_k(t+δ)]`, with Q a zero-phase low-pass filter
//! ([`zero_phase_lowpass`]: a centred, normalised Gaussian kernel, so it shifts nothing).

/// Zero-phase low-pass of `x`: convolution with a centred Gaussian of standard deviation
/// `sigma_ticks` (truncated at 3σ and renormalised at the ends). `sigma_ticks <= 0` returns
/// `x` unchanged.
pub fn zero_phase_lowpass(x: &[f64], sigma_ticks: f64) -> Vec<f64> {
    if sigma_ticks.is_nan() || sigma_ticks <= 0.0 || x.is_empty() {
        return x.to_vec();
    }
    let half = (3.0 * sigma_ticks).ceil() as isize;
    let kernel: Vec<f64> = (-half..=half)
        .map(|k| (-(k as f64).powi(2) / (2.0 * sigma_ticks * sigma_ticks)).exp())
        .collect();
    let n = x.len() as isize;
    (0..n)
        .map(|t| {
            let (mut s, mut wsum) = (0.0, 0.0);
            for (i, w) in kernel.iter().enumerate() {
                let j = t + i as isize - half;
                if (0..n).contains(&j) {
                    s += w * x[j as usize];
                    wsum += w;
                }
            }
            s / wsum
        })
        .collect()
}

/// `e(t + lead)`, holding the last value past the end.
pub fn led(e: &[f64], lead: usize, t: usize) -> f64 {
    e[(t + lead).min(e.len() - 1)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lowpass_keeps_constants_and_does_not_shift() {
        let c = zero_phase_lowpass(&[2.0; 50], 3.0);
        assert!(c.iter().all(|v| (v - 2.0).abs() < 1e-12));
        // a symmetric bump stays centred
        let x: Vec<f64> = (0..101).map(|t| (-((t as f64 - 50.0) / 5.0).powi(2)).exp()).collect();
        let y = zero_phase_lowpass(&x, 2.0);
        let argmax = y.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        assert_eq!(argmax, 50);
        assert!(y[50] < x[50]);
        assert_eq!(zero_phase_lowpass(&x, 0.0), x);
    }

    #[test]
    fn led_holds_the_end() {
        let e = [1.0, 2.0, 3.0];
        assert_eq!(led(&e, 1, 0), 2.0);
        assert_eq!(led(&e, 5, 1), 3.0);
    }
}
