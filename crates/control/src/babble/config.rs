//! Babbling settings: the mode, the sample count, the hold timing, the command range, and
//! their validation.

use std::fmt;
use std::str::FromStr;

use purkinje_core::HoldTiming;
use purkinje_core::units::{CMD_MAX_PCT, CMD_MIN_PCT};
use serde::{Deserialize, Serialize};

/// How commands are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BabbleMode {
    /// Algorithm 1: uniform random commands, held and read (the default).
    #[default]
    Uniform,
    /// Tan et al. 2022: steps of 3–10 % per joint from the previous command.
    Step,
    /// Smooth random movement, recorded every tick.
    Continuous,
    /// Rolf, Steil & Gienger 2010: goals along straight paths in pixel space, reached with an
    /// inverse estimate learned online, held and read as Algorithm 1.
    Goal,
}

impl BabbleMode {
    /// The name used on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Uniform => "uniform",
            Self::Step => "step",
            Self::Continuous => "continuous",
            Self::Goal => "goal",
        }
    }
}

impl fmt::Display for BabbleMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A babbling mode name that is not one of the four.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown babbling mode '{0}', expected uniform, step, continuous or goal")]
pub struct ParseModeError(pub String);

impl FromStr for BabbleMode {
    type Err = ParseModeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "uniform" => Ok(Self::Uniform),
            "step" => Ok(Self::Step),
            "continuous" => Ok(Self::Continuous),
            "goal" => Ok(Self::Goal),
            _ => Err(ParseModeError(s.into())),
        }
    }
}

/// Babbling settings. Defaults: Algorithm 1, 2000 samples (the thesis's), 5–95 %.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BabbleConfig {
    /// How commands are chosen (default uniform).
    pub mode: BabbleMode,
    /// Samples to record (default 2000; for continuous babbling, ticks).
    pub points: usize,
    /// Hold, read window and rests (default Algorithm 1: 60-tick hold, last 30 ticks read,
    /// home and 150-tick rest every 50 samples). Continuous babbling uses `rest_every ×
    /// hold_ticks` ticks between rests.
    pub timing: HoldTiming,
    /// Lowest command, % (default 5).
    pub min_pct: f64,
    /// Highest command, % (default 95).
    pub max_pct: f64,
    /// Step mode: smallest step per joint, % of range (default 3).
    pub step_min_pct: f64,
    /// Step mode: largest step per joint, % of range (default 10).
    pub step_max_pct: f64,
    /// Continuous mode: shortest movement segment, ticks (default 30 = 1 s).
    pub segment_min_ticks: u64,
    /// Continuous mode: longest movement segment, ticks (default 90 = 3 s). Longer segments
    /// move more slowly (peak speed ≈ 1.57 × distance / duration).
    pub segment_max_ticks: u64,
    /// Goal mode: left edge of the goal box, px (default 200). The goal box is the pixel
    /// region goal points are drawn from; the defaults frame what 500 uniform samples reach
    /// on the default simulated arm. Goals the arm cannot reach only push it to its border.
    pub goal_min_x_px: f64,
    /// Goal mode: right edge of the goal box, px (default 490).
    pub goal_max_x_px: f64,
    /// Goal mode: top edge of the goal box, px (default 130).
    pub goal_min_y_px: f64,
    /// Goal mode: bottom edge of the goal box, px (default 390).
    pub goal_max_y_px: f64,
    /// Goal mode: samples per straight goal path (default 10). Shorter paths jump further
    /// per sample; the learning relies on consecutive goals being close.
    pub goal_path_samples: usize,
    /// Goal mode: return home (one sample at 50 %, the anchor) after this many paths
    /// (default 5).
    pub goal_home_every: usize,
    /// Goal mode: standard deviation of each entry of the exploratory perturbation, % of
    /// range (default 15; with 5, 500 samples on the default simulated arm cover only about
    /// a fifth of the workspace). More explores more but trains on noisier commands.
    pub goal_noise_pct: f64,
    /// Goal mode: fraction of the perturbation's variance renewed per sample, in (0, 1]
    /// (default 0.3: a slowly varying perturbation that decorrelates within a path of 10;
    /// 1: independent Gaussian noise per sample).
    pub goal_noise_drift: f64,
    /// Goal mode: learning rate η in (0, 1], the fraction of a fully weighted sample's error
    /// the inverse estimate corrects at that sample's pixel (default 0.5).
    pub goal_learning_rate: f64,
    /// Goal mode: prototypes per side of the inverse estimate's grid over the goal box,
    /// at least 2 (default 5: 25 local-linear units).
    pub goal_rbf_grid: usize,
}

impl Default for BabbleConfig {
    fn default() -> Self {
        Self {
            mode: BabbleMode::Uniform,
            points: 2000,
            timing: HoldTiming::default(),
            min_pct: CMD_MIN_PCT,
            max_pct: CMD_MAX_PCT,
            step_min_pct: 3.0,
            step_max_pct: 10.0,
            segment_min_ticks: 30,
            segment_max_ticks: 90,
            goal_min_x_px: 200.0,
            goal_max_x_px: 490.0,
            goal_min_y_px: 130.0,
            goal_max_y_px: 390.0,
            goal_path_samples: 10,
            goal_home_every: 5,
            goal_noise_pct: 15.0,
            goal_noise_drift: 0.3,
            goal_learning_rate: 0.5,
            goal_rbf_grid: 5,
        }
    }
}

/// A rule a [`BabbleConfig`] breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BabbleConfigError {
    /// No samples asked for.
    #[error("points must be at least 1")]
    NoPoints,
    /// Command range not within 5–95 % or empty.
    #[error("command range {min}–{max} % must satisfy 5 <= min < max <= 95")]
    Range {
        /// Lowest command.
        min: f64,
        /// Highest command.
        max: f64,
    },
    /// Step sizes not `0 < min <= max < range`.
    #[error("step sizes {min}–{max} % must satisfy 0 < min <= max < the command range {range} %")]
    Steps {
        /// Smallest step.
        min: f64,
        /// Largest step.
        max: f64,
        /// Width of the command range.
        range: f64,
    },
    /// Zero hold, or a read window longer than the hold.
    #[error("hold of {hold} ticks with a read window of {window}: expected 1 <= window <= hold")]
    Hold {
        /// Hold ticks.
        hold: u64,
        /// Read-window ticks.
        window: u64,
    },
    /// Continuous segment lengths not `1 <= min <= max`.
    #[error("segment lengths {min}–{max} ticks must satisfy 1 <= min <= max")]
    Segments {
        /// Shortest.
        min: u64,
        /// Longest.
        max: u64,
    },
    /// A goal-mode setting out of its range.
    #[error("{key} is {value}, expected {expected}")]
    Goal {
        /// The setting's key in `[babble]`.
        key: &'static str,
        /// The value found.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
}

impl BabbleConfig {
    /// Checks every rule; the first broken one is returned.
    pub fn check(&self) -> Result<(), BabbleConfigError> {
        if self.points == 0 {
            return Err(BabbleConfigError::NoPoints);
        }
        let (min, max) = (self.min_pct, self.max_pct);
        if !(min >= CMD_MIN_PCT && max <= CMD_MAX_PCT && min < max) {
            return Err(BabbleConfigError::Range { min, max });
        }
        let range = max - min;
        let (smin, smax) = (self.step_min_pct, self.step_max_pct);
        if !(smin > 0.0 && smin <= smax && smax < range) {
            return Err(BabbleConfigError::Steps { min: smin, max: smax, range });
        }
        let (hold, window) = (self.timing.hold_ticks, self.timing.read_window_ticks);
        if hold == 0 || window == 0 || window > hold {
            return Err(BabbleConfigError::Hold { hold, window });
        }
        if self.segment_min_ticks == 0 || self.segment_min_ticks > self.segment_max_ticks {
            return Err(BabbleConfigError::Segments {
                min: self.segment_min_ticks,
                max: self.segment_max_ticks,
            });
        }
        self.check_goal()
    }

    /// The goal-mode rules (checked in every mode, so that a file never holds a setting that
    /// would fail once the mode changes).
    fn check_goal(&self) -> Result<(), BabbleConfigError> {
        let bad = |key, value, expected| Err(BabbleConfigError::Goal { key, value, expected });
        let finite = "a finite pixel coordinate";
        for (key, v) in [
            ("goal_min_x_px", self.goal_min_x_px),
            ("goal_max_x_px", self.goal_max_x_px),
            ("goal_min_y_px", self.goal_min_y_px),
            ("goal_max_y_px", self.goal_max_y_px),
        ] {
            if !v.is_finite() {
                return bad(key, v, finite);
            }
        }
        if self.goal_max_x_px <= self.goal_min_x_px {
            return bad("goal_max_x_px", self.goal_max_x_px, "more than goal_min_x_px");
        }
        if self.goal_max_y_px <= self.goal_min_y_px {
            return bad("goal_max_y_px", self.goal_max_y_px, "more than goal_min_y_px");
        }
        if self.goal_path_samples == 0 {
            return bad("goal_path_samples", 0.0, "at least 1");
        }
        if self.goal_home_every == 0 {
            return bad("goal_home_every", 0.0, "at least 1");
        }
        if !(self.goal_noise_pct >= 0.0 && self.goal_noise_pct <= CMD_MAX_PCT - CMD_MIN_PCT) {
            return bad("goal_noise_pct", self.goal_noise_pct, "0 <= noise <= 90 %");
        }
        if !(self.goal_noise_drift > 0.0 && self.goal_noise_drift <= 1.0) {
            return bad("goal_noise_drift", self.goal_noise_drift, "0 < drift <= 1");
        }
        if !(self.goal_learning_rate > 0.0 && self.goal_learning_rate <= 1.0) {
            return bad("goal_learning_rate", self.goal_learning_rate, "0 < rate <= 1");
        }
        if !(2..=50).contains(&self.goal_rbf_grid) {
            return bad("goal_rbf_grid", self.goal_rbf_grid as f64, "2 <= grid <= 50");
        }
        Ok(())
    }
}
