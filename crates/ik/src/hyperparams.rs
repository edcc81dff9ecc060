//! Hyperparameters of the MLP: [`MlpConfig`], its [`Activation`] and [`Loss`], and the
//! [`Mapping`] an inverse-kinematics model is trained on.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Widest hidden layer a config may ask for (keeps [`crate::Mlp::predict_into`] on the stack).
pub const MAX_LAYER_WIDTH: usize = 256;

/// Nonlinearity of the hidden layers (the output layer is linear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// `max(0, z)` (the default, Keras' `relu`).
    #[default]
    Relu,
    /// `tanh(z)`.
    Tanh,
}

impl Activation {
    /// The activation of pre-activation `z`.
    #[inline]
    pub fn apply(self, z: f64) -> f64 {
        match self {
            Self::Relu => z.max(0.0),
            Self::Tanh => z.tanh(),
        }
    }

    /// Derivative at pre-activation `z`, given the activation `a = apply(z)`.
    #[inline]
    pub fn derivative(self, z: f64, a: f64) -> f64 {
        match self {
            Self::Relu => {
                if z > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Self::Tanh => 1.0 - a * a,
        }
    }
}

/// Training loss (evaluated on normalised outputs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Loss {
    /// Mean squared error (the default; the thesis's §4.5 models).
    #[default]
    Mse,
    /// Mean absolute error (the thesis's first 3-D models, §4.4).
    Mae,
}

/// Which inputs the inverse-kinematics MLP maps to the joint angles θ(t) (4 values in %).
///
/// Input order is the order of the symbols in each equation, pixels as `x, y`, joints J1–J4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mapping {
    /// Eq. 3.1, the thesis's: `y_d(t) → θ(t)` (2 inputs).
    #[default]
    Static,
    /// Eq. 2.2, Kalidindi et al.'s open loop: `(y_d(t), θ(t−1)) → θ(t)` (6 inputs).
    OpenLoop,
    /// Eq. 2.3, the closed loop of Kalidindi et al. and Tan et al.:
    /// `(y_a(t−1), y_d(t), θ(t−1)) → θ(t)` (8 inputs).
    ClosedLoop,
}

impl Mapping {
    /// Number of MLP inputs.
    pub const fn input_dim(self) -> usize {
        match self {
            Self::Static => 2,
            Self::OpenLoop => 6,
            Self::ClosedLoop => 8,
        }
    }

    /// Number of MLP outputs (the four joint angles).
    pub const fn output_dim(self) -> usize {
        purkinje_core::N_JOINTS
    }

    /// The name used in files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Static => "static",
            Self::OpenLoop => "open-loop",
            Self::ClosedLoop => "closed-loop",
        }
    }
}

/// A name that is not one of the allowed values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{found}', expected one of: {expected}")]
pub struct ParseNameError {
    /// What was being parsed.
    pub what: &'static str,
    /// The text given.
    pub found: String,
    /// The allowed values.
    pub expected: &'static str,
}

impl FromStr for Activation {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "relu" => Ok(Self::Relu),
            "tanh" => Ok(Self::Tanh),
            _ => {
                Err(ParseNameError { what: "activation", found: s.into(), expected: "relu, tanh" })
            }
        }
    }
}

impl FromStr for Loss {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "mse" => Ok(Self::Mse),
            "mae" => Ok(Self::Mae),
            _ => Err(ParseNameError { what: "loss", found: s.into(), expected: "mse, mae" }),
        }
    }
}

impl FromStr for Mapping {
    type Err = ParseNameError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "static" | "y" => Ok(Self::Static),
            "open-loop" | "open" => Ok(Self::OpenLoop),
            "closed-loop" | "closed" => Ok(Self::ClosedLoop),
            _ => Err(ParseNameError {
                what: "mapping",
                found: s.into(),
                expected: "static, open-loop, closed-loop",
            }),
        }
    }
}

impl fmt::Display for Mapping {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Hyperparameters of an MLP and its training. The defaults are the thesis's (§4.4–4.5):
/// one hidden layer of 10 ReLU units, Adam (lr 1e-3, β 0.9/0.999), MSE, batch 100, up to 200
/// epochs with early stopping (patience 20) on a 10 % validation split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpConfig {
    /// Hidden layer widths, input side first (default `[10]`; the thesis compared 3, 5, 10,
    /// 20, 30, 40, 60 and `[20, 10]`). Empty means a linear model.
    pub hidden: Vec<usize>,
    /// Hidden-layer nonlinearity (default ReLU).
    pub activation: Activation,
    /// Training loss on normalised outputs (default MSE).
    pub loss: Loss,
    /// Adam step size (default 1e-3, Keras' default).
    pub learning_rate: f64,
    /// Adam first-moment decay β1 (default 0.9).
    pub beta1: f64,
    /// Adam second-moment decay β2 (default 0.999).
    pub beta2: f64,
    /// Adam ε (default 1e-7, Keras' default).
    pub epsilon: f64,
    /// Samples per Adam step (default 100). The last batch of an epoch may be smaller.
    pub batch_size: usize,
    /// Most epochs (passes over the training part) to run (default 200).
    pub max_epochs: usize,
    /// Stop when the monitored loss has not improved for this many epochs and restore the
    /// best epoch's weights (default 20). 0 disables early stopping: all `max_epochs` run and
    /// the last weights are kept.
    pub patience: usize,
    /// Fraction of the samples held out (after a seeded shuffle) as the validation split that
    /// early stopping monitors (default 0.1). 0 monitors the training loss instead.
    pub validation_fraction: f64,
    /// Standardise inputs and outputs (z-score per column, statistics of the training part,
    /// stored with the model). Default true; false trains on raw values.
    pub normalize: bool,
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self {
            hidden: vec![10],
            activation: Activation::Relu,
            loss: Loss::Mse,
            learning_rate: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-7,
            batch_size: 100,
            max_epochs: 200,
            patience: 20,
            validation_fraction: 0.1,
            normalize: true,
        }
    }
}

/// A rule an [`MlpConfig`] breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MlpConfigError {
    /// A hidden layer of width 0.
    #[error("hidden layer {index} has 0 units, expected at least 1")]
    EmptyLayer {
        /// 0-based index of the layer.
        index: usize,
    },
    /// A hidden layer wider than [`MAX_LAYER_WIDTH`].
    #[error("hidden layer {index} has {width} units, expected at most {max}")]
    TooWide {
        /// 0-based index of the layer.
        index: usize,
        /// Its width.
        width: usize,
        /// The limit.
        max: usize,
    },
    /// Learning rate not finite and positive.
    #[error("learning rate {value} must be finite and > 0")]
    LearningRate {
        /// The value given.
        value: f64,
    },
    /// An Adam decay outside [0, 1).
    #[error("Adam {name} = {value} must lie in [0, 1)")]
    Beta {
        /// "beta1" or "beta2".
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// Adam ε not finite and positive.
    #[error("Adam epsilon {value} must be finite and > 0")]
    Epsilon {
        /// The value given.
        value: f64,
    },
    /// Batch size 0.
    #[error("batch size must be at least 1")]
    BatchSize,
    /// Zero epochs.
    #[error("max epochs must be at least 1")]
    MaxEpochs,
    /// Validation fraction outside [0, 1).
    #[error("validation fraction {value} must lie in [0, 1)")]
    ValidationFraction {
        /// The value given.
        value: f64,
    },
    /// A hidden-layer spec like "20x10" that does not parse.
    #[error(
        "hidden layers '{spec}' do not parse: expected widths joined by 'x', e.g. \"10\" or \"20x10\""
    )]
    HiddenSpec {
        /// The text given.
        spec: String,
    },
}

impl MlpConfig {
    /// Checks every rule; the first broken one is returned.
    pub fn check(&self) -> Result<(), MlpConfigError> {
        for (index, &width) in self.hidden.iter().enumerate() {
            if width == 0 {
                return Err(MlpConfigError::EmptyLayer { index });
            }
            if width > MAX_LAYER_WIDTH {
                return Err(MlpConfigError::TooWide { index, width, max: MAX_LAYER_WIDTH });
            }
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(MlpConfigError::LearningRate { value: self.learning_rate });
        }
        for (name, value) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&value) {
                return Err(MlpConfigError::Beta { name, value });
            }
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(MlpConfigError::Epsilon { value: self.epsilon });
        }
        if self.batch_size == 0 {
            return Err(MlpConfigError::BatchSize);
        }
        if self.max_epochs == 0 {
            return Err(MlpConfigError::MaxEpochs);
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return Err(MlpConfigError::ValidationFraction { value: self.validation_fraction });
        }
        Ok(())
    }

    /// The hidden layers as the thesis writes them: "10", "20x10" ("linear" when none).
    pub fn hidden_label(&self) -> String {
        hidden_label(&self.hidden)
    }
}

/// Hidden layer widths as a label: `[20, 10]` → "20x10", `[]` → "linear".
pub fn hidden_label(hidden: &[usize]) -> String {
    if hidden.is_empty() {
        return "linear".into();
    }
    hidden.iter().map(usize::to_string).collect::<Vec<_>>().join("x")
}

/// Parses a hidden-layer label: "10" → `[10]`, "20x10" → `[20, 10]`, "linear" → `[]`.
pub fn parse_hidden(spec: &str) -> Result<Vec<usize>, MlpConfigError> {
    let spec = spec.trim();
    if spec.eq_ignore_ascii_case("linear") {
        return Ok(Vec::new());
    }
    let bad = || MlpConfigError::HiddenSpec { spec: spec.to_string() };
    let widths: Vec<usize> = spec
        .split(['x', 'X'])
        .map(|w| w.trim().parse::<usize>().map_err(|_| bad()))
        .collect::<Result<_, _>>()?;
    if widths.contains(&0) {
        return Err(bad());
    }
    Ok(widths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_the_thesis() {
        let c = MlpConfig::default();
        c.check().unwrap();
        assert_eq!(c.hidden, vec![10]);
        assert_eq!((c.batch_size, c.max_epochs, c.patience), (100, 200, 20));
        assert_eq!(c.learning_rate, 1e-3);
    }

    #[test]
    fn rule_empty_layer() {
        let c = MlpConfig { hidden: vec![10, 0], ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::EmptyLayer { index: 1 })));
    }

    #[test]
    fn rule_too_wide() {
        let c = MlpConfig { hidden: vec![MAX_LAYER_WIDTH + 1], ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::TooWide { index: 0, .. })));
    }

    #[test]
    fn rule_learning_rate() {
        for lr in [0.0, -1.0, f64::NAN] {
            let c = MlpConfig { learning_rate: lr, ..MlpConfig::default() };
            assert!(matches!(c.check(), Err(MlpConfigError::LearningRate { .. })));
        }
    }

    #[test]
    fn rule_beta() {
        let c = MlpConfig { beta2: 1.0, ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::Beta { name: "beta2", .. })));
    }

    #[test]
    fn rule_epsilon() {
        let c = MlpConfig { epsilon: 0.0, ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::Epsilon { .. })));
    }

    #[test]
    fn rule_batch_and_epochs() {
        let c = MlpConfig { batch_size: 0, ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::BatchSize)));
        let c = MlpConfig { max_epochs: 0, ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::MaxEpochs)));
    }

    #[test]
    fn rule_validation_fraction() {
        let c = MlpConfig { validation_fraction: 1.0, ..MlpConfig::default() };
        assert!(matches!(c.check(), Err(MlpConfigError::ValidationFraction { .. })));
    }

    #[test]
    fn hidden_labels_round_trip() {
        assert_eq!(parse_hidden("20x10").unwrap(), vec![20, 10]);
        assert_eq!(parse_hidden(" 10 ").unwrap(), vec![10]);
        assert_eq!(parse_hidden("linear").unwrap(), Vec::<usize>::new());
        assert_eq!(hidden_label(&[20, 10]), "20x10");
        for bad in ["", "x", "10x", "ten", "0", "5x0"] {
            assert!(matches!(parse_hidden(bad), Err(MlpConfigError::HiddenSpec { .. })), "{bad}");
        }
    }

    #[test]
    fn names_parse() {
        assert_eq!("closed-loop".parse::<Mapping>().unwrap(), Mapping::ClosedLoop);
        assert_eq!("TANH".parse::<Activation>().unwrap(), Activation::Tanh);
        assert_eq!("mae".parse::<Loss>().unwrap(), Loss::Mae);
        let err = "sigmoid".parse::<Activation>().unwrap_err().to_string();
        assert!(err.contains("sigmoid") && err.contains("relu"), "{err}");
        assert_eq!(Mapping::ClosedLoop.input_dim(), 8);
    }

    #[test]
    fn config_serde_round_trip_and_rejects_unknown_fields() {
        let c = MlpConfig { hidden: vec![20, 10], ..MlpConfig::default() };
        let text = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<MlpConfig>(&text).unwrap(), c);
        assert!(serde_json::from_str::<MlpConfig>(r#"{"hiden": [3]}"#).is_err());
    }
}
