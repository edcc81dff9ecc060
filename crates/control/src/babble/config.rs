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
}

impl BabbleMode {
    /// The name used on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Uniform => "uniform",
            Self::Step => "step",
            Self::Continuous => "continuous",
        }
    }
}

impl fmt::Display for BabbleMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A babbling mode name that is not one of the three.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown babbling mode '{0}', expected uniform, step or continuous")]
pub struct ParseModeError(pub String);

impl FromStr for BabbleMode {
    type Err = ParseModeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "uniform" => Ok(Self::Uniform),
            "step" => Ok(Self::Step),
            "continuous" => Ok(Self::Continuous),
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
        Ok(())
    }
}
