//! The plain iterative-learning-control baseline: no reservoir, a per-tick correction table
//! `c_{k+1}(t) = Q[c_k(t) + κ e_k(t+δ)]`, with Q a zero-phase low-pass filter
//! ([`zero_phase_lowpass`]: a centred, normalised Gaussian kernel, so it shifts nothing).
//! The table is 6 × T, row-major, one row per output (c_x, c_y, c_J1..c_J4), in px / %.

use crate::readout::N_OUT;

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

/// The correction at tick `t` from a 6 × T table stored row-major (row k = output k).
pub fn table_at(table: &[f64], ticks: usize, t: usize) -> [f64; N_OUT] {
    let mut c = [0.0; N_OUT];
    for (k, ck) in c.iter_mut().enumerate() {
        *ck = table[k * ticks + t];
    }
    c
}

/// One ILC update: each given row k of the table becomes `Q[z_k]`, z_k its fit target
/// (`c_k + κ e_k(t+δ)`). Returns the fit loss before the update, the mean over the rows of
/// `mean_t (z_k(t) − table_k(t))²`.
pub fn table_update(
    table: &mut [f64],
    ticks: usize,
    rows: impl ExactSizeIterator<Item = (usize, Vec<f64>)>,
    sigma_ticks: f64,
) -> f64 {
    let n_rows = rows.len();
    let mut before = 0.0;
    for (k, z) in rows {
        let row = &mut table[k * ticks..(k + 1) * ticks];
        before +=
            z.iter().zip(row.iter()).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / ticks as f64;
        row.copy_from_slice(&zero_phase_lowpass(&z, sigma_ticks));
    }
    before / n_rows.max(1) as f64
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
