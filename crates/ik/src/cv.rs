//! k-fold cross-validation (thesis §4.4–4.5, Figure 4.7).
//!
//! The rows are shuffled with the seed and cut into `folds` contiguous folds of near-equal
//! size. For each fold a model is trained on the other folds (with the config's own
//! validation split for early stopping) and its MSE on the held-out fold is measured in the
//! target's units squared (%² for joint angles). Mean and standard deviation are over the
//! folds (population std, numpy's default `ddof = 0`).

use rand::seq::SliceRandom as _;
use serde::{Deserialize, Serialize};

use purkinje_core::Matrix;
use purkinje_core::seed::{derive_seed, rng};

use crate::error::IkError;
use crate::hyperparams::MlpConfig;
use crate::train::{check_data, train_rows_impl};

/// One fold's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldResult {
    /// Rows trained on (training part and validation split together).
    pub train_samples: usize,
    /// Rows held out.
    pub test_samples: usize,
    /// MSE on the held-out rows (target units squared).
    pub mse: f64,
    /// Epochs run.
    pub epochs_run: usize,
    /// Epoch whose weights were kept.
    pub best_epoch: usize,
}

/// Cross-validation of one config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CvReport {
    /// Hidden layers, "10" or "20x10".
    pub hidden: String,
    /// Mean held-out MSE over the folds.
    pub mse_mean: f64,
    /// Standard deviation of the held-out MSE over the folds (ddof 0).
    pub mse_std: f64,
    /// Per fold.
    pub folds: Vec<FoldResult>,
}

/// Runs `folds`-fold cross-validation of `config` on `x`, `y`, seeded.
pub fn cross_validate(
    config: &MlpConfig,
    x: &Matrix,
    y: &Matrix,
    folds: usize,
    seed: u64,
) -> Result<CvReport, IkError> {
    config.check()?;
    check_data(x, y)?;
    let n = x.rows;
    if folds < 2 || folds > n {
        return Err(IkError::Folds { folds, samples: n });
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng(derive_seed(seed, "ik.cv", 0)));
    let mut results = Vec::with_capacity(folds);
    for k in 0..folds {
        let (lo, hi) = (k * n / folds, (k + 1) * n / folds);
        let test = &order[lo..hi];
        let rest: Vec<usize> = order[..lo].iter().chain(&order[hi..]).copied().collect();
        let n_val = if config.validation_fraction > 0.0 {
            ((rest.len() as f64 * config.validation_fraction).round() as usize).max(1)
        } else {
            0
        };
        if rest.len() < n_val + 1 {
            return Err(IkError::TooFewSamples {
                found: rest.len(),
                needed: n_val + 1,
                why: "a fold's training part and validation split",
            });
        }
        let (train_rows, val_rows) = rest.split_at(rest.len() - n_val);
        let fold_seed = derive_seed(seed, "ik.cv.fold", k as u64);
        let (mlp, report) = train_rows_impl(config, x, y, train_rows, val_rows, fold_seed)?;
        let mut out = vec![0.0; y.cols];
        let mut total = 0.0;
        for &r in test {
            mlp.predict_into(x.row(r), &mut out);
            total += out.iter().zip(y.row(r)).map(|(p, t)| (p - t) * (p - t)).sum::<f64>();
        }
        results.push(FoldResult {
            train_samples: rest.len(),
            test_samples: test.len(),
            mse: total / (test.len() * y.cols) as f64,
            epochs_run: report.epochs_run,
            best_epoch: report.best_epoch,
        });
    }
    let m = results.len() as f64;
    let mse_mean = results.iter().map(|f| f.mse).sum::<f64>() / m;
    let mse_std = (results.iter().map(|f| (f.mse - mse_mean).powi(2)).sum::<f64>() / m).sqrt();
    Ok(CvReport { hidden: config.hidden_label(), mse_mean, mse_std, folds: results })
}
