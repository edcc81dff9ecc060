//! # purkinje-control — babbling, the target movement, and the cerebellar training loop
//!
//! - [`dataset`] and [`babble`]: motor babbling (Algorithm 1, step-limited, continuous) on any
//!   [`purkinje_core::Robot`], and the dataset it produces.

pub mod babble;
pub mod dataset;
