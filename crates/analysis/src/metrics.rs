//! Movement error and trajectory statistics.
//!
//! - [`movement_mse_px2`]: the thesis's MSE, numpy's `mean((y_a − y_d)²)` over the T × 2 array
//!   (DESIGN.md §3): `MSE = 1/(2T) Σ_t [(x_a − x_d)² + (y_a − y_d)²]` in px²;
//!   [`rmse_px`] = √MSE, [`px_to_cm`] with the camera scale `CM_PER_PX`;
//!   [`mean_distance_px`] = `1/T Σ_t ‖p_a(t) − p_d(t)‖`. [`MovementError`] bundles them.
//! - [`per_loop_stats`]: mean and standard deviation per point over the loops of a movement
//!   (600 ticks = 5 loops × 120; Fig. 4.10b/c), [`mse_per_loop`].
//! - [`mafd`] (eq. 5.2): the mean absolute first-order difference `1/(N−1) Σ_{t=2..N} |x_t − x_{t−1}|`,
//!   per joint with [`mafd_per_joint`] (Fig. 5.18).
//! - [`MeanStd`]: mean, sample standard deviation and count over runs; [`MeanStd::per_index`]
//!   for series of unequal length (runs that stopped at different training steps).
//! - [`BestSoFar`]: the best (lowest) value seen so far and when, for early stopping.
//!
//! Functions returning a bare `f64` document when they return NaN (empty or mismatched input);
//! they never panic. The fallible forms return [`MetricsError`].

use purkinje_core::units::CM_PER_PX;
use purkinje_core::{Joints, N_JOINTS, Pixel};
use serde::{Deserialize, Serialize};

/// Why a metric could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// The two trajectories differ in length.
    #[error("trajectories differ in length: actual has {actual} points, desired has {desired}")]
    LengthMismatch {
        /// Points in the achieved trajectory.
        actual: usize,
        /// Points in the desired trajectory.
        desired: usize,
    },
    /// There is nothing to average.
    #[error("empty input: at least {needed} point(s) are needed")]
    Empty {
        /// How many points the metric needs at least.
        needed: usize,
    },
    /// The trajectory is not a whole number of loops.
    #[error("a trajectory of {len} points is not a whole number of loops of {loop_len} points")]
    LoopLength {
        /// Points in the trajectory.
        len: usize,
        /// Points per loop.
        loop_len: usize,
    },
    /// Too few loops remain (after excluding the first, if asked) to compute a statistic.
    #[error("{loops} loop(s) available, at least {needed} needed")]
    TooFewLoops {
        /// Loops available.
        loops: usize,
        /// Loops needed.
        needed: usize,
    },
}

/// The thesis's movement MSE in px²: numpy's `mean((y_a − y_d)²)` over the T × 2 array, i.e.
/// the mean of the 2T squared coordinate differences.
///
/// Returns NaN when the trajectories are empty or differ in length (use
/// [`MovementError::of`] for a typed error); NaN coordinates propagate.
pub fn movement_mse_px2(actual: &[Pixel], desired: &[Pixel]) -> f64 {
    if actual.is_empty() || actual.len() != desired.len() {
        return f64::NAN;
    }
    purkinje_core::metrics::mse_px2(actual, desired)
}

/// Root mean squared error in px from an MSE in px² (√MSE; the thesis: √1901 ≈ 43.6 px).
/// NaN for a negative or NaN input.
pub fn rmse_px(mse_px2: f64) -> f64 {
    mse_px2.sqrt()
}

/// Pixels to centimetres with the thesis's camera scale (`CM_PER_PX` = 0.087 cm/px).
pub fn px_to_cm(px: f64) -> f64 {
    px * CM_PER_PX
}

/// Mean Euclidean distance per point, `1/T Σ_t ‖p_a(t) − p_d(t)‖`, in px.
/// NaN when the trajectories are empty or differ in length.
pub fn mean_distance_px(actual: &[Pixel], desired: &[Pixel]) -> f64 {
    if actual.is_empty() || actual.len() != desired.len() {
        return f64::NAN;
    }
    purkinje_core::metrics::mean_distance_px(actual, desired)
}

/// All the error measures of one movement against its target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MovementError {
    /// MSE in px² (numpy convention, see [`movement_mse_px2`]).
    pub mse_px2: f64,
    /// √MSE in px.
    pub rmse_px: f64,
    /// √MSE in cm.
    pub rmse_cm: f64,
    /// Mean Euclidean distance per point in px.
    pub mean_distance_px: f64,
    /// Number of points compared.
    pub points: usize,
}

impl MovementError {
    /// Computes every measure; errors on empty or mismatched trajectories.
    pub fn of(actual: &[Pixel], desired: &[Pixel]) -> Result<Self, MetricsError> {
        check_pair(actual, desired)?;
        let mse = movement_mse_px2(actual, desired);
        Ok(Self {
            mse_px2: mse,
            rmse_px: rmse_px(mse),
            rmse_cm: px_to_cm(rmse_px(mse)),
            mean_distance_px: mean_distance_px(actual, desired),
            points: actual.len(),
        })
    }
}

fn check_pair(actual: &[Pixel], desired: &[Pixel]) -> Result<(), MetricsError> {
    if actual.len() != desired.len() {
        return Err(MetricsError::LengthMismatch { actual: actual.len(), desired: desired.len() });
    }
    if actual.is_empty() {
        return Err(MetricsError::Empty { needed: 1 });
    }
    Ok(())
}

/// Mean and spread per point of a looped movement (Fig. 4.10b/c: red circles).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopStats {
    /// Mean position per point of the loop, over the loops used (`loop_len` points).
    pub mean: Vec<Pixel>,
    /// Standard deviation per axis per point, over the loops used (population form, numpy's
    /// default `ddof = 0`).
    pub std: Vec<Pixel>,
    /// Radius of the spread circle per point, `√(σ_x² + σ_y²)` in px: the RMS distance of the
    /// loops' points from their mean.
    pub radius_px: Vec<f64>,
    /// Loops averaged over.
    pub loops: usize,
    /// Whether the first loop was excluded (it starts from rest, Fig. 4.10c).
    pub first_excluded: bool,
}

/// Splits a trajectory of `k × loop_len` points into its loops and computes the mean and
/// standard deviation per point over them, optionally excluding the first loop.
pub fn per_loop_stats(
    trajectory: &[Pixel],
    loop_len: usize,
    exclude_first: bool,
) -> Result<LoopStats, MetricsError> {
    let loops = loops_of(trajectory.len(), loop_len)?;
    let first = usize::from(exclude_first);
    let used = loops.saturating_sub(first);
    if used == 0 {
        return Err(MetricsError::TooFewLoops { loops, needed: first + 1 });
    }
    let n = used as f64;
    let mut mean = Vec::with_capacity(loop_len);
    let mut std = Vec::with_capacity(loop_len);
    let mut radius = Vec::with_capacity(loop_len);
    for i in 0..loop_len {
        let pts = (first..loops).map(|k| trajectory[k * loop_len + i]);
        let (sx, sy) = pts.clone().fold((0.0, 0.0), |(sx, sy), p| (sx + p.x, sy + p.y));
        let m = Pixel::new(sx / n, sy / n);
        let (vx, vy) = pts
            .fold((0.0, 0.0), |(vx, vy), p| (vx + (p.x - m.x).powi(2), vy + (p.y - m.y).powi(2)));
        let (vx, vy) = (vx / n, vy / n);
        mean.push(m);
        std.push(Pixel::new(vx.sqrt(), vy.sqrt()));
        radius.push((vx + vy).sqrt());
    }
    Ok(LoopStats { mean, std, radius_px: radius, loops: used, first_excluded: exclude_first })
}

fn loops_of(len: usize, loop_len: usize) -> Result<usize, MetricsError> {
    if loop_len == 0 || len == 0 {
        return Err(MetricsError::Empty { needed: loop_len.max(1) });
    }
    if !len.is_multiple_of(loop_len) {
        return Err(MetricsError::LoopLength { len, loop_len });
    }
    Ok(len / loop_len)
}

/// The MSE (px², numpy convention) of each loop of a movement against the same loop of the
/// target.
pub fn mse_per_loop(
    actual: &[Pixel],
    desired: &[Pixel],
    loop_len: usize,
) -> Result<Vec<f64>, MetricsError> {
    check_pair(actual, desired)?;
    let loops = loops_of(actual.len(), loop_len)?;
    Ok((0..loops)
        .map(|k| {
            let r = k * loop_len..(k + 1) * loop_len;
            movement_mse_px2(&actual[r.clone()], &desired[r])
        })
        .collect())
}

/// Mean absolute first-order difference (eq. 5.2): `1/(N−1) Σ_{t=2..N} |x_t − x_{t−1}|`, the
/// mean change per tick. The thesis writes the sum from t = 1 with `1/N`; with no `x_0` the
/// N − 1 differences are averaged here. NaN for fewer than 2 values.
pub fn mafd(series: &[f64]) -> f64 {
    if series.len() < 2 {
        return f64::NAN;
    }
    let sum: f64 = series.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
    sum / (series.len() - 1) as f64
}

/// [`mafd`] of each joint (J1..J4) over a sequence of commanded angles, in % per tick.
/// NaN entries for fewer than 2 ticks.
pub fn mafd_per_joint(angles: &[Joints]) -> [f64; N_JOINTS] {
    std::array::from_fn(|j| {
        let col: Vec<f64> = angles.iter().map(|a| a.0[j]).collect();
        mafd(&col)
    })
}

/// Mean, sample standard deviation (`ddof = 1`) and count of a set of values (e.g. one number
/// per run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Arithmetic mean; NaN when `n == 0`.
    pub mean: f64,
    /// Sample standard deviation `√(Σ(x − x̄)² / (n − 1))`; NaN when `n < 2` (one run has no
    /// spread to estimate — plots then draw no error bar).
    pub std: f64,
    /// Number of values.
    pub n: usize,
}

impl MeanStd {
    /// Mean and sample std of `values`. Non-finite values propagate into the result.
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self { mean: f64::NAN, std: f64::NAN, n };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n < 2 {
            f64::NAN
        } else {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        };
        Self { mean, std, n }
    }

    /// Per index `i`, the mean and std over the series that have an entry `i` (runs that stop
    /// early contribute to fewer steps; `n` says how many contributed). The result is as long
    /// as the longest series.
    pub fn per_index<S: AsRef<[f64]>>(series: &[S]) -> Vec<Self> {
        let len = series.iter().map(|s| s.as_ref().len()).max().unwrap_or(0);
        (0..len)
            .map(|i| {
                let vals: Vec<f64> =
                    series.iter().filter_map(|s| s.as_ref().get(i).copied()).collect();
                Self::of(&vals)
            })
            .collect()
    }
}

/// Tracks the lowest value seen so far (e.g. MSE per training step) and how long ago it was.
/// Non-finite values are never a best.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BestSoFar {
    /// The best value so far; `+∞` before the first finite value.
    pub best: f64,
    /// The step at which it was seen (`None` before the first finite value).
    pub step: Option<usize>,
    /// Updates since the best was last improved (or since the start).
    pub since_best: usize,
}

impl Default for BestSoFar {
    fn default() -> Self {
        Self { best: f64::INFINITY, step: None, since_best: 0 }
    }
}

impl BestSoFar {
    /// A tracker with nothing seen yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records `value` at `step`; returns true when it is a new best (strictly lower).
    pub fn update(&mut self, step: usize, value: f64) -> bool {
        if value.is_finite() && value < self.best {
            self.best = value;
            self.step = Some(step);
            self.since_best = 0;
            true
        } else {
            self.since_best += 1;
            false
        }
    }

    /// The running minimum of a series (non-finite values do not lower it; leading entries are
    /// `+∞` until the first finite value).
    pub fn running_min(series: &[f64]) -> Vec<f64> {
        let mut t = Self::new();
        series
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                t.update(i, v);
                t.best
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(v: &[(f64, f64)]) -> Vec<Pixel> {
        v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
    }

    #[test]
    fn mse_is_numpy_mean_over_both_axes() {
        // errors (3, 4) and (0, 0): numpy mean([9, 16, 0, 0]) = 6.25
        let a = px(&[(3.0, 4.0), (1.0, 1.0)]);
        let d = px(&[(0.0, 0.0), (1.0, 1.0)]);
        assert_eq!(movement_mse_px2(&a, &d), 6.25);
        assert_eq!(mean_distance_px(&a, &d), 2.5);
        let e = MovementError::of(&a, &d).expect("same length");
        assert_eq!(e.rmse_px, 2.5);
        assert!((e.rmse_cm - 2.5 * 0.087).abs() < 1e-12);
    }

    #[test]
    fn thesis_rmse_example() {
        // §5.1: √1901 ≈ 43.6 px ≈ 3.8 cm
        assert!((rmse_px(1901.0) - 43.6).abs() < 0.05);
        assert!((px_to_cm(rmse_px(1901.0)) - 3.8).abs() < 0.05);
    }

    #[test]
    fn mismatched_or_empty_is_nan_or_error() {
        let a = px(&[(0.0, 0.0)]);
        assert!(movement_mse_px2(&a, &[]).is_nan());
        assert!(movement_mse_px2(&[], &[]).is_nan());
        assert!(mean_distance_px(&[], &[]).is_nan());
        assert_eq!(
            MovementError::of(&a, &[]),
            Err(MetricsError::LengthMismatch { actual: 1, desired: 0 })
        );
        assert_eq!(MovementError::of(&[], &[]), Err(MetricsError::Empty { needed: 1 }));
    }

    #[test]
    fn loop_stats_of_identical_loops_have_zero_spread() {
        let lp = px(&[(1.0, 2.0), (3.0, 5.0), (7.0, 11.0)]);
        let traj: Vec<Pixel> = lp.iter().cycle().take(15).copied().collect();
        let s = per_loop_stats(&traj, 3, false).expect("5 loops");
        assert_eq!(s.loops, 5);
        assert_eq!(s.mean, lp);
        assert!(s.radius_px.iter().all(|&r| r == 0.0));
    }

    #[test]
    fn loop_stats_exclude_first() {
        // loop 0 far away, loops 1 and 2 at ±1 around (10, 10) in x
        let traj = px(&[(100.0, 100.0), (9.0, 10.0), (11.0, 10.0)]);
        let all = per_loop_stats(&traj, 1, false).expect("3 loops");
        let rest = per_loop_stats(&traj, 1, true).expect("2 loops");
        assert_eq!(rest.loops, 2);
        assert_eq!(rest.mean[0], Pixel::new(10.0, 10.0));
        assert_eq!(rest.std[0], Pixel::new(1.0, 0.0));
        assert_eq!(rest.radius_px[0], 1.0);
        assert!(all.radius_px[0] > 10.0);
    }

    #[test]
    fn loop_stats_errors() {
        let traj = px(&[(0.0, 0.0); 5]);
        assert_eq!(
            per_loop_stats(&traj, 2, false),
            Err(MetricsError::LoopLength { len: 5, loop_len: 2 })
        );
        assert!(matches!(per_loop_stats(&traj, 0, false), Err(MetricsError::Empty { .. })));
        assert_eq!(
            per_loop_stats(&traj, 5, true),
            Err(MetricsError::TooFewLoops { loops: 1, needed: 2 })
        );
    }

    #[test]
    fn mse_per_loop_averages_to_movement_mse() {
        let a = px(&[(1.0, 0.0), (0.0, 2.0), (3.0, 0.0), (0.0, 0.0)]);
        let d = px(&[(0.0, 0.0); 4]);
        let per = mse_per_loop(&a, &d, 2).expect("2 loops");
        assert_eq!(per, vec![(1.0 + 4.0) / 4.0, 9.0 / 4.0]);
        let mean = per.iter().sum::<f64>() / 2.0;
        assert!((mean - movement_mse_px2(&a, &d)).abs() < 1e-12);
    }

    #[test]
    fn mafd_examples() {
        assert_eq!(mafd(&[0.0, 1.0, -1.0, -1.0]), (1.0 + 2.0 + 0.0) / 3.0);
        assert!(mafd(&[5.0]).is_nan());
        assert!(mafd(&[]).is_nan());
        let angles = [Joints([0.0, 10.0, 5.0, 5.0]), Joints([2.0, 10.0, 6.0, 5.0])];
        assert_eq!(mafd_per_joint(&angles), [2.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn mean_std_sample_form() {
        let m = MeanStd::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m.mean, 5.0);
        assert!((m.std - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!(m.n, 8);
        let one = MeanStd::of(&[3.0]);
        assert_eq!((one.mean, one.n), (3.0, 1));
        assert!(one.std.is_nan());
        assert!(MeanStd::of(&[]).mean.is_nan());
    }

    #[test]
    fn mean_std_per_index_handles_ragged_runs() {
        let runs = vec![vec![10.0, 8.0, 6.0], vec![12.0, 10.0]];
        let per = MeanStd::per_index(&runs);
        assert_eq!(per.len(), 3);
        assert_eq!((per[0].mean, per[0].n), (11.0, 2));
        assert_eq!((per[2].mean, per[2].n), (6.0, 1));
        assert!(MeanStd::per_index::<Vec<f64>>(&[]).is_empty());
    }

    #[test]
    fn best_so_far_tracks_patience() {
        let mut b = BestSoFar::new();
        assert!(b.update(0, 100.0));
        assert!(!b.update(1, f64::NAN));
        assert!(b.update(2, 50.0));
        assert!(!b.update(3, 50.0));
        assert!(!b.update(4, 60.0));
        assert_eq!((b.best, b.step, b.since_best), (50.0, Some(2), 2));
        let r = BestSoFar::running_min(&[f64::NAN, 3.0, 5.0, 1.0]);
        assert_eq!(r, vec![f64::INFINITY, 3.0, 3.0, 1.0]);
    }
}
