//! # purkinje-ik — the MLP inverse-kinematics approximator
//!
//! The base layer of the cerebellar architecture (thesis §2.5, §3.2, §4.4–4.5): a small
//! multilayer perceptron trained on motor-babbling data to map a desired end-effector pixel
//! to the four joint angles, `y_d(t) → θ(t)` (eq. 3.1), or one of the sequence mappings of
//! eq. 2.2–2.3.
//!
//! - [`MlpConfig`] (hyperparameters; defaults are the thesis's: one hidden layer of 10 ReLU
//!   units, Adam lr 1e-3, MSE, batch 100, up to 200 epochs, early stopping with patience 20 on
//!   a validation split) → [`train`] → [`Mlp`] (weights with the input/output
//!   standardisation; [`Mlp::predict`], allocation-free [`Mlp::predict_into`]) and a
//!   [`TrainReport`].
//! - [`cross_validate`]: k-fold CV giving the held-out MSE in %² (Figure 4.7).
//! - [`IkModel`]: an [`Mlp`] with its [`Mapping`]; `IkModel::joints(y) -> Joints` is what the
//!   cerebellar loop calls. Saved and loaded as JSON with its config and normalisation.
//! - [`static_reaching`]: command the model's output on any [`purkinje_core::Robot`] with
//!   Algorithm 1's timing and measure the reached–desired distance (Figure 4.5–4.6).
//! - [`Adam`]: the optimiser, over a flat parameter vector, reusable elsewhere.
//!
//! The network is hand-written (burn and candle take minutes to build and are slower on nets
//! this small); its backpropagation is checked against finite differences. Its place in the
//! system: `docs/ARCHITECTURE.md`, "The models".
//!
//! ```
//! use purkinje_core::{Matrix, Pixel};
//! use purkinje_ik::{IkModel, Mapping, MlpConfig};
//!
//! // joint angles that depend smoothly on the pixel
//! let mut xs = Vec::new();
//! let mut ys = Vec::new();
//! for i in 0..200 {
//!     let (px, py) = ((i % 20) as f64 * 10.0, (i / 20) as f64 * 20.0);
//!     xs.push(vec![px, py]);
//!     ys.push(vec![20.0 + px / 4.0, 30.0 + py / 8.0, 50.0, 60.0 - px / 10.0]);
//! }
//! let (x, y) = (Matrix::from_rows(&xs).unwrap(), Matrix::from_rows(&ys).unwrap());
//! let config = MlpConfig { max_epochs: 20, ..MlpConfig::default() };
//! let (model, report) = IkModel::train(&config, Mapping::Static, &x, &y, 7).unwrap();
//! let theta = model.joints(Pixel::new(100.0, 100.0));
//! assert!(theta.is_finite() && report.epochs_run <= 20);
//! ```

mod adam;
mod cv;
mod error;
mod eval;
mod hyperparams;
mod mlp;
mod model;
mod train;

pub use adam::{Adam, AdamParams};
pub use cv::{CvReport, FoldResult, cross_validate};
pub use error::IkError;
pub use eval::{ReachPair, ReachReport, static_reaching};
pub use hyperparams::{
    Activation, Loss, MAX_LAYER_WIDTH, Mapping, MlpConfig, MlpConfigError, ParseNameError,
    hidden_label, parse_hidden,
};
pub use mlp::{Layer, Mlp, Normalizer};
pub use model::{IkContext, IkModel, MODEL_FORMAT, MODEL_VERSION};
pub use train::{TrainReport, constant_baseline_mse, train};
