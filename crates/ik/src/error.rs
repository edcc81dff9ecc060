//! Errors of training, cross-validation and model files.

use std::path::PathBuf;

use purkinje_core::io::IoError;

use crate::hyperparams::MlpConfigError;

/// Why an MLP could not be trained, evaluated, saved or loaded.
#[derive(Debug, thiserror::Error)]
pub enum IkError {
    /// The configuration breaks a rule.
    #[error("invalid MLP config: {0}")]
    Config(#[from] MlpConfigError),
    /// Inputs and targets (or a model and its input) do not fit together.
    #[error("{what}: found {found}, expected {expected}")]
    Shape {
        /// What was compared.
        what: &'static str,
        /// What was found.
        found: usize,
        /// What was expected.
        expected: usize,
    },
    /// Too few samples for the requested split.
    #[error("{found} samples are too few: {needed} needed ({why})")]
    TooFewSamples {
        /// Samples given.
        found: usize,
        /// Samples needed.
        needed: usize,
        /// What needs them.
        why: &'static str,
    },
    /// A NaN or infinite value in the data.
    #[error("{matrix} has a non-finite value {value} at row {row}, column {col}")]
    NonFinite {
        /// "x" or "y".
        matrix: &'static str,
        /// 0-based row.
        row: usize,
        /// 0-based column.
        col: usize,
        /// The value.
        value: f64,
    },
    /// A cross-validation fold count outside 2..=samples.
    #[error("{folds} folds for {samples} samples: expected 2 to {samples} folds")]
    Folds {
        /// Folds asked for.
        folds: usize,
        /// Samples available.
        samples: usize,
    },
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A model file is not valid JSON of the expected shape.
    #[error("{path}: not a purkinje model file: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's complaint.
        #[source]
        source: serde_json::Error,
    },
    /// A model file parses but its contents are inconsistent.
    #[error("{path}: {problem}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is inconsistent.
        problem: String,
    },
}
