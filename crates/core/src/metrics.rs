//! The movement error measures every stage shares, defined once.
//!
//! ```text
//! MSE  = 1/(2T) Σ_t [(x_a(t) − x_d(t))² + (y_a(t) − y_d(t))²]     numpy's mean((a − d)²), px²
//! dist = 1/T Σ_t ‖p_a(t) − p_d(t)‖                                  mean distance, px
//! ```
//!
//! Both take the first `min(len)` points of two sequences and are NaN when that is zero
//! (`purkinje_analysis::metrics` adds the strict forms that refuse different lengths).

use crate::Pixel;

/// numpy's `mean((a − d)²)` over the T × 2 arrays of two pixel sequences, in px²; NaN when
/// either is empty.
pub fn mse_px2(actual: &[Pixel], desired: &[Pixel]) -> f64 {
    let n = actual.len().min(desired.len());
    if n == 0 {
        return f64::NAN;
    }
    let sum: f64 =
        actual.iter().zip(desired).map(|(a, d)| (a.x - d.x).powi(2) + (a.y - d.y).powi(2)).sum();
    sum / (2 * n) as f64
}

/// Mean Euclidean distance per point, in px; NaN when either sequence is empty.
pub fn mean_distance_px(actual: &[Pixel], desired: &[Pixel]) -> f64 {
    let n = actual.len().min(desired.len());
    if n == 0 {
        return f64::NAN;
    }
    actual.iter().zip(desired).map(|(a, d)| a.distance(d)).sum::<f64>() / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mse_is_numpy_mean_over_both_coordinates() {
        let a = [Pixel::new(1.0, 2.0), Pixel::new(3.0, 4.0)];
        let d = [Pixel::new(0.0, 2.0), Pixel::new(3.0, 2.0)];
        // ((1)² + 0 + 0 + (2)²) / 4
        assert_eq!(mse_px2(&a, &d), 5.0 / 4.0);
        assert_eq!(mean_distance_px(&a, &d), 1.5);
        assert!(mse_px2(&[], &d).is_nan() && mean_distance_px(&a, &[]).is_nan());
        // the longer sequence's tail is left out
        assert_eq!(mse_px2(&a, &d[..1]), 0.5);
    }
}
