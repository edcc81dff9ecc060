//! # purkinje-control — babbling, the target movement, and the cerebellar training loop
//!
//! - [`dataset`] and [`babble`]: motor babbling (Algorithm 1, step-limited, continuous) on any
//!   [`purkinje_core::Robot`], and the dataset it produces.
//! - [`target`]: the target movement y_d (600 × 2 px) recorded from the joint sines on any
//!   robot, CSV/`.npy` I/O, the replay MSE.
//! - [`workspace`]: the workspace survey on any robot (Algorithm 1's timing over uniform
//!   commands): bounding box, redundant pairs.
//! - [`movement`]: playing one movement on any robot (settle, 600 ticks, rest), lag estimate.
//! - [`readout`]: the linear readout c = W_out r in normalised units (purkinje) or raw units
//!   (the thesis's Keras readout: Glorot-uniform weights, Adam with ε̂), Adam, ridge, LMS,
//!   sign-Hebbian, RLS.
//! - [`ilc`]: the plain iterative-learning-control baseline's low-pass filter.
//! - [`cerebellum`]: Algorithm 2 — [`cerebellum::CerebellarLoop`] with its
//!   [`cerebellum::LoopConfig`] and saved [`cerebellum::LoopState`].

pub mod babble;
pub mod cerebellum;
pub mod dataset;
pub mod ilc;
pub mod movement;
pub mod readout;
pub mod target;
pub mod workspace;
