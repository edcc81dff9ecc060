//! # purkinje-analysis — pure analysis functions, no I/O
//!
//! - [`metrics`]: movement error (MSE in px² as numpy's `mean((y_a − y_d)²)`, RMSE in px and
//!   cm, mean Euclidean distance), per-loop statistics, MAFD (eq. 5.2).
//! - [`stats`]: Welch's t-test and effect sizes.
//! - [`correlation`]: the degree of correlation between module outputs (eq. 5.1).
//! - [`spectrum`]: FFT magnitude and phase per module, binned as the thesis's Fig. 5.14/5.15.

pub mod correlation;
pub mod metrics;
pub mod spectrum;
pub mod stats;
