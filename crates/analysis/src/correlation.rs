//! The degree of correlation between module outputs (thesis eq. 5.1):
//!
//! ```text
//! DoC = 1 / (M (M − 1)) · Σ_{i ≠ j} |⟨v_i, v_j⟩|,   v_i = r_i / ‖r_i‖
//! ```
//!
//! where `r_i` is module i's output over the used window (a column of the T × M feature
//! matrix). The thesis normalises without mean-centring (`raw`); the value with each column
//! mean-centred first (`centred`, i.e. the mean absolute Pearson correlation) is reported
//! beside it. 1 means all outputs are parallel, 0 that they are mutually orthogonal.

use purkinje_core::Matrix;
use serde::{Deserialize, Serialize};

/// Eq. 5.1, raw (as the thesis) and mean-centred.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DegreeOfCorrelation {
    /// Columns normalised to unit length, not centred (thesis eq. 5.1).
    pub raw: f64,
    /// Columns mean-centred, then normalised (mean |Pearson r| over pairs).
    pub centred: f64,
}

/// Degree of correlation of the columns of `features` (T × M). A column of zero length
/// (after centring, for `centred`) counts as orthogonal to every other. With fewer than two
/// columns there is no pair and both values are NaN.
pub fn degree_of_correlation(features: &Matrix) -> DegreeOfCorrelation {
    let (t, m) = (features.rows, features.cols);
    if m < 2 {
        return DegreeOfCorrelation { raw: f64::NAN, centred: f64::NAN };
    }
    let cols: Vec<Vec<f64>> = (0..m).map(|c| features.col(c)).collect();
    let raw = mean_abs_inner(&normalised(&cols));
    let centred_cols: Vec<Vec<f64>> = cols
        .iter()
        .map(|c| {
            let mean = c.iter().sum::<f64>() / t.max(1) as f64;
            c.iter().map(|v| v - mean).collect()
        })
        .collect();
    let centred = mean_abs_inner(&normalised(&centred_cols));
    DegreeOfCorrelation { raw, centred }
}

fn normalised(cols: &[Vec<f64>]) -> Vec<Vec<f64>> {
    cols.iter()
        .map(|c| {
            let norm = c.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm > 0.0 { c.iter().map(|v| v / norm).collect() } else { vec![0.0; c.len()] }
        })
        .collect()
}

/// Mean over ordered pairs i ≠ j of |⟨v_i, v_j⟩| (each unordered pair counted twice, which
/// leaves the mean unchanged).
fn mean_abs_inner(v: &[Vec<f64>]) -> f64 {
    let m = v.len();
    let mut sum = 0.0;
    for i in 0..m {
        for j in i + 1..m {
            let d: f64 = v[i].iter().zip(&v[j]).map(|(a, b)| a * b).sum();
            sum += d.abs();
        }
    }
    2.0 * sum / (m * (m - 1)) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn from_cols(cols: &[Vec<f64>]) -> Matrix {
        let t = cols[0].len();
        let mut m = Matrix::zeros(t, cols.len());
        for (c, col) in cols.iter().enumerate() {
            for (r, v) in col.iter().enumerate() {
                m.set(r, c, *v);
            }
        }
        m
    }

    #[test]
    fn identical_vectors_give_one_orthogonal_zero_sign_irrelevant() {
        let a = vec![1.0, 2.0, 3.0, -1.0];
        let d = degree_of_correlation(&from_cols(&[a.clone(), a.clone(), a.clone()]));
        assert!((d.raw - 1.0).abs() < 1e-12);
        assert!((d.centred - 1.0).abs() < 1e-12);
        let o = degree_of_correlation(&from_cols(&[
            vec![1.0, 0.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0, 0.0],
            vec![0.0, 0.0, 0.0, 2.0],
        ]));
        assert!(o.raw.abs() < 1e-15);
        let neg: Vec<f64> = a.iter().map(|v| -3.0 * v).collect();
        let s = degree_of_correlation(&from_cols(&[a.clone(), neg]));
        assert!((s.raw - 1.0).abs() < 1e-12);
    }

    #[test]
    fn centring_differs_from_raw() {
        // Two constant-offset signals: raw nearly parallel, centred orthogonal-ish.
        let a: Vec<f64> = (0..100).map(|t| 10.0 + (t as f64 * 0.3).sin()).collect();
        let b: Vec<f64> = (0..100).map(|t| 10.0 + (t as f64 * 0.3).cos()).collect();
        let d = degree_of_correlation(&from_cols(&[a, b]));
        assert!(d.raw > 0.99);
        assert!(d.centred < 0.2);
        assert!(degree_of_correlation(&Matrix::zeros(5, 1)).raw.is_nan());
    }

    proptest! {
        #[test]
        fn lies_in_unit_interval_and_ignores_scale(
            data in proptest::collection::vec(-5.0f64..5.0, 12..40),
            scale in 0.1f64..10.0,
        ) {
            let t = data.len() / 3;
            let cols: Vec<Vec<f64>> = (0..3).map(|c| data[c * t..(c + 1) * t].to_vec()).collect();
            let d = degree_of_correlation(&from_cols(&cols));
            prop_assert!((0.0..=1.0 + 1e-12).contains(&d.raw));
            let scaled: Vec<Vec<f64>> = cols.iter().map(|c| c.iter().map(|v| v * scale).collect()).collect();
            let e = degree_of_correlation(&from_cols(&scaled));
            prop_assert!((d.raw - e.raw).abs() < 1e-9);
        }
    }
}
