//! The cerebellar training loop (Algorithm 2, with DESIGN.md §1/§5's signs).
//!
//! Per training step k:
//!
//! ```text
//! c(t)  = W_out r(t)                       6 outputs: c_y (2 px), c_θ (4 %)
//! ŷ_d   = y_d − c_y                        input ("MLP feedback") path
//! θ_d   = IK(ŷ_d);  θ̂ = θ_d − c_θ         angle ("Angle feedback") path, clamped to 5–95 %
//! play θ̂ on the robot → y_a(t), θ_a(t);   e_y = y_a − y_d,  e_θ = θ_a − θ_d
//! fit W_out so the active outputs move to  c_prev(t) + κ e(t+δ)   (or κ e(t+δ) alone)
//! ```
//!
//! Options beside the thesis's literal loop: e_θ against θ_d clamped to the 5–95 % command
//! range ([`AngleReference::Clamped`]), so the angle path does not chase angles no command can
//! reach; and bounds on the applied corrections ([`LoopConfig::bound_input_correction`]: ŷ_d
//! stays inside the babbled workspace box, or no further out than y_d where the target leaves
//! it; [`LoopConfig::bound_angle_correction`]: θ_d − c_θ stays inside 5–95 %). A bounded correction is what is applied, logged and accumulated
//! (`c_prev`), so the fit target cannot run away from what the arm can be asked to do; the
//! step log counts the ticks where each bound bound.
//!
//! The readout's regime (units, initial weights, Adam's form) is [`LoopConfig::units`],
//! [`LoopConfig::init`] and [`LoopConfig::adam`]; [`LoopConfig::keras`] is the thesis's (a
//! Keras `Dense` layer trained by Keras's `Adam()` on raw features and targets).
//!
//! Step 0 is the MLP alone (W_out = 0; with [`Init::GlorotUniform`] the MLP plus the small
//! random correction of the initial weights, as in the thesis's Keras model) and the first
//! best. The loop stops after `patience`
//! steps without a new best MSE, at `max_steps`, or when the divergence guard fires (a
//! non-finite value, or an MSE above `divergence_factor` × the MLP-only MSE); it always ends
//! holding the best weights. The whole state ([`LoopState`]) is plain data, saved after each
//! step, so a killed run resumes at the next step.

use purkinje_core::units::{CM_PER_PX, CMD_MAX_PCT, CMD_MIN_PCT};
use purkinje_core::{Joints, Matrix, N_JOINTS, Pixel, Robot, RobotError};
use serde::{Deserialize, Serialize};

use crate::ilc::{led, zero_phase_lowpass};
use crate::movement::{MovementRecord, MovementTiming, estimate_lag_ticks, play_with};
use crate::readout::{
    ANGLE_ROWS, AdamParams, AdamState, Cholesky, FeatureScaling, Gram, Init, N_OUT, OutputScaling,
    PX_ROWS, Rls, RowProblem, SolveError, Units, adam_epochs, glorot_uniform, hebbian_update,
    lms_update, ridge_factor, row_dot,
};
use crate::target::{Target, mean_distance_px, mse_px2};
use purkinje_arm::workspace::Extent;

/// Which outputs of the readout are trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Paths {
    /// The MLP-input path ("MLP feedback"): c_y corrects y_d.
    Input,
    /// The angle path ("Angle feedback"): c_θ corrects θ_d.
    Angle,
    /// Both paths.
    Both,
}

/// How two paths share the training steps (only matters with [`Paths::Both`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Both paths every step (the thesis).
    Simultaneous,
    /// The angle path until it has not improved for `switch_patience` steps, then the input
    /// path (Kawai et al. 2024).
    Sequential,
    /// One path per step, input first (the thesis's suggestion, §5.1).
    Alternating,
}

/// How W_out learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Learner {
    /// Full-batch Adam for `epochs` epochs after each movement (the thesis).
    Adam,
    /// Closed-form ridge after each movement.
    Ridge,
    /// Online LMS per tick (Tan et al. 2022, eq. 2.7).
    Lms,
    /// Online sign-Hebbian with cubic decay per tick (Kalidindi et al. 2019, eq. 2.6).
    Hebbian,
    /// Online RLS / FORCE per tick.
    Rls,
    /// No reservoir: a per-tick correction table, `c_{k+1}(t) = Q[c_k(t) + κ e_k(t+δ)]`.
    Ilc,
}

impl Learner {
    /// True for the per-tick learners.
    pub fn is_online(self) -> bool {
        matches!(self, Learner::Lms | Learner::Hebbian | Learner::Rls)
    }
}

/// What the active outputs are fitted to after a movement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetMode {
    /// `c_prev + κ e`: the correction accumulates (§3.3 "cumulative adaptation"; default).
    Cumulative,
    /// `κ e` alone: the literal reading of "trained to reproduce the error".
    Error,
}

/// What e_θ is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngleReference {
    /// θ_d as the MLP gives it, which can lie outside 5–95 % (the thesis; default).
    #[default]
    Mlp,
    /// θ_d clamped to the 5–95 % command range: the angles the arm can be commanded to.
    Clamped,
}

/// The training loop's settings (validated by [`LoopConfig::validate`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Trained paths (default both, the thesis's main condition).
    pub paths: Paths,
    /// Schedule of two paths (default simultaneous, the thesis).
    pub schedule: Schedule,
    /// Sequential schedule: steps without a new best before switching from the angle path to
    /// the input path (default 2).
    pub switch_patience: usize,
    /// The learner (default adam).
    pub learner: Learner,
    /// Fit target (default cumulative).
    pub target_mode: TargetMode,
    /// Adam epochs per training step, each one full batch of the movement's ticks (default 50,
    /// §4.8).
    pub epochs: usize,
    /// Adam's hyper-parameters (default: purkinje's, for normalised units).
    pub adam: AdamParams,
    /// The readout's units (default normalised; raw: the thesis's Keras readout).
    pub units: Units,
    /// The readout's initial weights (default zeros; glorot_uniform: a Keras `Dense` layer's).
    pub init: Init,
    /// What e_θ is measured against (default mlp: θ_d as the MLP gives it).
    pub angle_reference: AngleReference,
    /// Keep ŷ_d = y_d − c_y inside the babbled workspace box (per axis; where y_d itself lies
    /// outside, no further out than y_d), applying and accumulating the bounded c_y (default
    /// false; needs [`CerebellarLoop::set_workspace`]).
    pub bound_input_correction: bool,
    /// Keep θ_d − c_θ inside the 5–95 % command range, applying and accumulating the bounded
    /// c_θ (default false). Each bound acts only where its path is trained.
    pub bound_angle_correction: bool,
    /// Ridge λ relative to the scale of G (default 1e-4): used as it is in normalised units
    /// (where trace(G) ≈ 1), multiplied by trace(G) in raw units. Also used for the ridge
    /// solution logged beside every Adam update.
    pub ridge_lambda: f64,
    /// LMS rate η per tick in normalised units (‖r̃‖ ≈ 1, errors / output scale; default
    /// 0.02). Tan et al.'s η = 0.001 assumes raw features and pixels.
    pub lms_rate: f64,
    /// Sign-Hebbian rate η per tick in normalised units (default 0.05; Kalidindi's η = 8
    /// assumes their scale).
    pub hebbian_rate: f64,
    /// Sign-Hebbian cubic decay λ in normalised units (default 1e-5: the weights settle where
    /// η = λ w³, so Kalidindi et al.'s λ = 0.02 would cap |w| at (η/λ)^⅓ ≈ 0.46 here).
    pub hebbian_decay: f64,
    /// RLS P₀ = I/δ in normalised units (default 1).
    pub rls_delta: f64,
    /// ILC low-pass Q: Gaussian σ in ticks (default 2; 0 = no filter).
    pub ilc_sigma_ticks: f64,
    /// Correction gain κ on the error (default 1, the thesis).
    pub kappa: f64,
    /// Lead δ in ticks: train c(t) on e(t+δ) (default 0, the thesis).
    pub lead_ticks: usize,
    /// Estimate δ from the MLP-only movement (the lag best aligning y_a with y_d), replacing
    /// `lead_ticks` (default false).
    pub auto_lead: bool,
    /// Upper bound of the automatic lead search, in ticks (default 20).
    pub max_lead_ticks: usize,
    /// Smoothness penalty μ on neighbouring differences of c_θ (normalised; default 0).
    pub smoothness: f64,
    /// Add a constant bias feature to the readout (default false, DESIGN.md §5).
    pub bias: bool,
    /// Stop after this many steps without a new best MSE (default 5, the thesis).
    pub patience: usize,
    /// Most training steps after step 0 (default 30).
    pub max_steps: usize,
    /// Divergence guard: stop when the MSE exceeds this × the MLP-only MSE (default 3).
    pub divergence_factor: f64,
    /// Floor of the pixel output scale, px (default 1).
    pub min_scale_px: f64,
    /// Floor of the angle output scale, % (default 0.5).
    pub min_scale_pct: f64,
    /// Timing around each movement.
    pub timing: MovementTiming,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            paths: Paths::Both,
            schedule: Schedule::Simultaneous,
            switch_patience: 2,
            learner: Learner::Adam,
            target_mode: TargetMode::Cumulative,
            epochs: 50,
            adam: AdamParams::default(),
            units: Units::Normalised,
            init: Init::Zeros,
            angle_reference: AngleReference::Mlp,
            bound_input_correction: false,
            bound_angle_correction: false,
            ridge_lambda: 1e-4,
            lms_rate: 0.02,
            hebbian_rate: 0.05,
            hebbian_decay: 1e-5,
            rls_delta: 1.0,
            ilc_sigma_ticks: 2.0,
            kappa: 1.0,
            lead_ticks: 0,
            auto_lead: false,
            max_lead_ticks: 20,
            smoothness: 0.0,
            bias: false,
            patience: 5,
            max_steps: 30,
            divergence_factor: 3.0,
            min_scale_px: 1.0,
            min_scale_pct: 0.5,
            timing: MovementTiming::default(),
        }
    }
}

/// A setting out of its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key} = {value}: expected {expected}")]
pub struct ConfigError {
    /// The key, as written in the config (`loop.kappa`).
    pub key: String,
    /// The value found.
    pub value: String,
    /// What is allowed.
    pub expected: &'static str,
}

impl ConfigError {
    /// A config error for `key`.
    pub fn new(
        key: impl Into<String>,
        value: impl std::fmt::Display,
        expected: &'static str,
    ) -> Self {
        Self { key: key.into(), value: value.to_string(), expected }
    }
}

fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(key, v, "a finite number > 0"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(key, v, "a finite number >= 0"))
    }
}

impl LoopConfig {
    /// The thesis's readout regime (§3.4, §4.8, trained with Keras): raw features and raw
    /// px / % targets, a `Dense(6)` layer's Glorot-uniform weights and zero bias, Keras's
    /// `Adam()` (rate 1e-3, β 0.9 / 0.999, ε̂ 1e-7), 50 epochs of one full batch per movement;
    /// every other setting the thesis's loop (both paths, κ = 1, no lead, patience 5).
    ///
    /// Why Glorot rather than zeros: the thesis names no initializer, and a Keras `Dense`
    /// layer that is not told otherwise draws its kernel Glorot-uniform with a zero bias — and
    /// the thesis says each run used "a newly randomly initialized ESN component". With 800
    /// reBASICS features the initial correction is small (l = 0.086: |c| of order 1 px / 1 %);
    /// `init = "zeros"` keeps the rest of the regime with step 0 the MLP alone.
    pub fn keras() -> Self {
        Self {
            units: Units::Raw,
            init: Init::GlorotUniform,
            bias: true,
            adam: AdamParams::keras(),
            epochs: 50,
            ..Self::default()
        }
    }

    /// Checks every field; errors name the key under `prefix` (e.g. "loop").
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let k = |name: &str| {
            if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") }
        };
        if self.epochs == 0 {
            return Err(ConfigError::new(k("epochs"), 0, "an integer >= 1"));
        }
        positive(&k("adam.learning_rate"), self.adam.learning_rate)?;
        for (name, b) in [("adam.beta1", self.adam.beta1), ("adam.beta2", self.adam.beta2)] {
            if !(b.is_finite() && (0.0..1.0).contains(&b)) {
                return Err(ConfigError::new(k(name), b, "a number in [0, 1)"));
            }
        }
        positive(&k("adam.epsilon"), self.adam.epsilon)?;
        positive(&k("ridge_lambda"), self.ridge_lambda)?;
        positive(&k("lms_rate"), self.lms_rate)?;
        positive(&k("hebbian_rate"), self.hebbian_rate)?;
        non_negative(&k("hebbian_decay"), self.hebbian_decay)?;
        positive(&k("rls_delta"), self.rls_delta)?;
        non_negative(&k("ilc_sigma_ticks"), self.ilc_sigma_ticks)?;
        positive(&k("kappa"), self.kappa)?;
        non_negative(&k("smoothness"), self.smoothness)?;
        if self.patience == 0 {
            return Err(ConfigError::new(k("patience"), 0, "an integer >= 1"));
        }
        if self.max_steps == 0 {
            return Err(ConfigError::new(k("max_steps"), 0, "an integer >= 1"));
        }
        if self.switch_patience == 0 {
            return Err(ConfigError::new(k("switch_patience"), 0, "an integer >= 1"));
        }
        if !(self.divergence_factor.is_finite() && self.divergence_factor > 1.0) {
            return Err(ConfigError::new(
                k("divergence_factor"),
                self.divergence_factor,
                "a finite number > 1",
            ));
        }
        positive(&k("min_scale_px"), self.min_scale_px)?;
        positive(&k("min_scale_pct"), self.min_scale_pct)?;
        if self.learner == Learner::Ilc && self.init != Init::Zeros {
            return Err(ConfigError::new(
                k("init"),
                "glorot_uniform",
                "\"zeros\" with learner = \"ilc\" (the ILC table has no weights to draw)",
            ));
        }
        if self.lead_ticks > 300 {
            return Err(ConfigError::new(k("lead_ticks"), self.lead_ticks, "an integer 0..=300"));
        }
        if self.max_lead_ticks > 300 {
            return Err(ConfigError::new(
                k("max_lead_ticks"),
                self.max_lead_ticks,
                "an integer 0..=300",
            ));
        }
        Ok(())
    }
}

/// Why a loop stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// `patience` steps without a new best MSE.
    NoImprovement,
    /// `max_steps` reached.
    StepCap,
    /// The divergence guard fired.
    Diverged,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::NoImprovement => "no new best (patience)",
            StopReason::StepCap => "step cap",
            StopReason::Diverged => "divergence guard",
        })
    }
}

/// Which outputs an update trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Updated {
    /// No update (the loop stopped, or an online learner).
    None,
    /// The input path's two outputs.
    Input,
    /// The angle path's four outputs.
    Angle,
    /// All six outputs.
    Both,
}

impl Updated {
    fn rows(self) -> Vec<usize> {
        match self {
            Updated::None => vec![],
            Updated::Input => PX_ROWS.collect(),
            Updated::Angle => ANGLE_ROWS.collect(),
            Updated::Both => (0..N_OUT).collect(),
        }
    }
}

/// One training step's numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepLog {
    /// Training step (0 = the MLP alone).
    pub step: usize,
    /// numpy `mean((y_a − y_d)²)` in px².
    pub mse_px2: f64,
    /// √MSE in px.
    pub rmse_px: f64,
    /// √MSE in cm.
    pub rmse_cm: f64,
    /// Mean Euclidean distance per point in px.
    pub mean_distance_px: f64,
    /// RMS of e_θ over the movement, in %.
    pub angle_rms_pct: f64,
    /// Best MSE so far (this step included).
    pub best_mse_px2: f64,
    /// True when this step set a new best.
    pub is_best: bool,
    /// Ticks whose ball was not seen.
    pub lost_ticks: usize,
    /// Ticks where θ_d − c_θ (before any bound) left 5–95 % in some joint, so the command
    /// was clamped.
    pub clamped_ticks: usize,
    /// Ticks where the input-path bound moved ŷ_d back into the workspace box (0 when the bound
    /// is off).
    #[serde(default)]
    pub bound_px_ticks: usize,
    /// Ticks where the angle-path bound limited c_θ in some joint (0 when the bound is off).
    #[serde(default)]
    pub bound_pct_ticks: usize,
    /// Largest |c_y| applied (after any bound), px.
    pub max_correction_px: f64,
    /// Largest |c_θ| applied (after any bound), %.
    pub max_correction_pct: f64,
    /// The lead δ used for this step's update.
    pub lead_ticks: usize,
    /// Outputs updated after this movement.
    pub updated: Updated,
    /// Fit loss (normalised MSE, mean over updated rows) before the update.
    pub fit_loss_before: f64,
    /// Fit loss after the update.
    pub fit_loss_after: f64,
    /// Fit loss of the ridge solution (λ = ridge_lambda) for comparison (NaN when not computed).
    pub ridge_loss: f64,
}

/// The best step so far and its weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// The step.
    pub step: usize,
    /// Its MSE, px².
    pub mse_px2: f64,
    /// The weights that produced it.
    pub w: Vec<f64>,
}

/// Which path a sequential schedule is training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Angle path first.
    Angle,
    /// Then the input path.
    Input,
}

/// Everything a loop needs to continue: saved after every step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopState {
    /// The next step to run.
    pub step: usize,
    /// Feature scaling (fitted to the first feature matrix).
    pub scaling: Option<FeatureScaling>,
    /// Output scales (fitted to the MLP-only movement's errors).
    pub out_scale: Option<OutputScaling>,
    /// W_out, 6 × M' row-major in normalised units; for ILC the 6 × T table in px / %.
    pub w: Vec<f64>,
    /// Adam's state.
    pub adam: Option<AdamState>,
    /// RLS's state.
    pub rls: Option<Rls>,
    /// The lead δ in use (resolved after step 0 when automatic).
    pub lead_ticks: usize,
    /// The best step.
    pub best: Option<Best>,
    /// MSE of step 0.
    pub mlp_only_mse_px2: Option<f64>,
    /// Steps since the last new best.
    pub steps_since_best: usize,
    /// Sequential schedule's phase.
    pub phase: Phase,
    /// Steps since the last new best within the phase.
    pub phase_since_best: usize,
    /// Every step's log.
    pub log: Vec<StepLog>,
    /// Set when the loop stopped.
    pub stopped: Option<StopReason>,
    /// θ_a of the last movement (drives ESN([y_d; θ]) features).
    pub last_joints_pct: Vec<Joints>,
    /// θ̂ commanded in the last movement.
    pub last_commands: Vec<Joints>,
}

/// Why a training step failed.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// A setting is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The robot stopped.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The feature matrix has the wrong shape.
    #[error(
        "features have {rows} rows × {cols} columns, expected {expected_rows} rows (one per tick) and {expected_cols} columns"
    )]
    FeatureShape {
        /// Rows found.
        rows: usize,
        /// Columns found.
        cols: usize,
        /// Ticks of the target.
        expected_rows: usize,
        /// Columns expected (the first matrix's), or 0 when any.
        expected_cols: usize,
    },
    /// The features hold a non-finite value.
    #[error("features hold a non-finite value")]
    FeaturesNotFinite,
    /// A step was asked for before features were set.
    #[error("no features set (call set_features first)")]
    NoFeatures,
    /// `bound_input_correction` is on but no workspace box was set.
    #[error("loop.bound_input_correction needs the workspace box (call set_workspace first)")]
    NoWorkspace,
    /// The loop already stopped.
    #[error("the loop already stopped ({0:?})")]
    Stopped(StopReason),
    /// A ridge solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The saved state does not fit this config/target.
    #[error("saved state does not match: {0}")]
    State(String),
}

/// What one training step produced beside its log.
#[derive(Debug, Clone)]
pub struct StepOutcome {
    /// The step's numbers.
    pub log: StepLog,
    /// The movement as played.
    pub movement: MovementRecord,
    /// θ_d(t) = IK(ŷ_d(t)), before the angle correction.
    pub desired_joints: Vec<Joints>,
    /// The corrections applied (after any bound), per tick: [c_x, c_y, c_J1..c_J4].
    pub corrections: Vec<[f64; N_OUT]>,
    /// Set when the loop stopped after this step.
    pub stopped: Option<StopReason>,
}

/// One tick's command and what shaped it ([`CerebellarLoop::tick_command`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickCommand {
    /// θ̂ clamped to 5–95 %: what is sent.
    pub command: Joints,
    /// θ_d = IK(ŷ_d), before the angle correction.
    pub theta_d: Joints,
    /// The correction applied (after any bound): [c_x, c_y, c_J1..c_J4].
    pub correction: [f64; N_OUT],
    /// θ_d − c_θ (before any bound) left 5–95 % in some joint.
    pub clamped: bool,
    /// The input-path bound changed c_y.
    pub bound_px: bool,
    /// The angle-path bound changed c_θ.
    pub bound_pct: bool,
}

/// The cerebellar training loop for one run of one condition.
#[derive(Debug)]
pub struct CerebellarLoop {
    config: LoopConfig,
    target: Target,
    state: LoopState,
    features: Option<Matrix>,
    gram: Option<Gram>,
    ridge: Option<(f64, Cholesky)>,
    init_seed: u64,
    workspace: Option<Extent>,
}

impl CerebellarLoop {
    /// A fresh loop (W_out = 0).
    pub fn new(config: LoopConfig, target: Target) -> Result<Self, LoopError> {
        config.validate("loop")?;
        let state = LoopState {
            step: 0,
            scaling: None,
            out_scale: None,
            w: Vec::new(),
            adam: None,
            rls: None,
            lead_ticks: config.lead_ticks,
            best: None,
            mlp_only_mse_px2: None,
            steps_since_best: 0,
            phase: Phase::Angle,
            phase_since_best: 0,
            log: Vec::new(),
            stopped: None,
            last_joints_pct: Vec::new(),
            last_commands: Vec::new(),
        };
        let mut l = Self {
            config,
            target,
            state,
            features: None,
            gram: None,
            ridge: None,
            init_seed: 0,
            workspace: None,
        };
        if l.config.learner == Learner::Ilc {
            l.state.w = vec![0.0; N_OUT * l.target.len()];
        }
        Ok(l)
    }

    /// A loop continuing from a saved state.
    pub fn from_state(
        config: LoopConfig,
        target: Target,
        state: LoopState,
    ) -> Result<Self, LoopError> {
        config.validate("loop")?;
        if config.learner == Learner::Ilc && state.w.len() != N_OUT * target.len() {
            return Err(LoopError::State(format!(
                "ILC table has {} values, expected {}",
                state.w.len(),
                N_OUT * target.len()
            )));
        }
        Ok(Self {
            config,
            target,
            state,
            features: None,
            gram: None,
            ridge: None,
            init_seed: 0,
            workspace: None,
        })
    }

    /// Sets the seed of the initial weights ([`Init::GlorotUniform`]; default 0). Only a loop
    /// whose weights are not drawn yet (before the first [`CerebellarLoop::set_features`])
    /// uses it.
    pub fn with_init_seed(mut self, seed: u64) -> Self {
        self.init_seed = seed;
        self
    }

    /// Sets the workspace box that bounds ŷ_d when `bound_input_correction` is on (the
    /// bounding box of the babbled pixels, on which the MLP was trained).
    pub fn set_workspace(&mut self, workspace: Extent) {
        self.workspace = Some(workspace);
    }

    /// The settings.
    pub fn config(&self) -> &LoopConfig {
        &self.config
    }

    /// The target.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// The state (save it after each step to resume).
    pub fn state(&self) -> &LoopState {
        &self.state
    }

    /// True once the loop has stopped.
    pub fn is_done(&self) -> bool {
        self.state.stopped.is_some()
    }

    /// True when this learner needs reservoir features (all but ILC).
    pub fn needs_features(&self) -> bool {
        self.config.learner != Learner::Ilc
    }

    /// Sets the raw T × M feature matrix (once for static features, before every step for
    /// features driven by the last movement). The scaling is fitted to the first matrix.
    pub fn set_features(&mut self, raw: &Matrix) -> Result<(), LoopError> {
        let t = self.target.len();
        let expected_cols =
            self.state.scaling.as_ref().map_or(0, |s| s.n_features() - usize::from(s.bias));
        if raw.rows != t || raw.cols == 0 || (expected_cols != 0 && raw.cols != expected_cols) {
            return Err(LoopError::FeatureShape {
                rows: raw.rows,
                cols: raw.cols,
                expected_rows: t,
                expected_cols,
            });
        }
        if !raw.is_finite() {
            return Err(LoopError::FeaturesNotFinite);
        }
        let (units, bias) = (self.config.units, self.config.bias);
        let scaling = self.state.scaling.get_or_insert_with(|| match units {
            Units::Normalised => FeatureScaling::fit(raw, bias),
            Units::Raw => FeatureScaling::raw(raw.cols, bias),
        });
        let r = scaling.apply(raw);
        let m = r.cols;
        if units == Units::Raw && self.state.out_scale.is_none() {
            // raw units need no MLP-only movement to fix the scales: the initial weights act
            // from step 0 on
            self.state.out_scale = Some(OutputScaling { px: 1.0, pct: 1.0 });
        }
        if self.state.w.is_empty() {
            self.state.w = match self.config.init {
                Init::Zeros => vec![0.0; N_OUT * m],
                Init::GlorotUniform => {
                    let mut w = glorot_uniform(raw.cols, bias, self.init_seed);
                    // outputs of an untrained path are never applied
                    let used = self.path_rows();
                    for k in (0..N_OUT).filter(|k| !used.contains(k)) {
                        w[k * m..(k + 1) * m].iter_mut().for_each(|x| *x = 0.0);
                    }
                    w
                }
            };
        }
        self.features = Some(r);
        self.gram = None;
        self.ridge = None;
        Ok(())
    }

    /// The corrections c(t) the current weights give, per tick, in px / %.
    pub fn corrections(&self) -> Vec<[f64; N_OUT]> {
        (0..self.target.len()).map(|t| self.correction_at(t)).collect()
    }

    /// The correction at tick t with the current weights.
    pub fn correction_at(&self, t: usize) -> [f64; N_OUT] {
        let mut c = [0.0; N_OUT];
        if self.config.learner == Learner::Ilc {
            let n = self.target.len();
            for (k, ck) in c.iter_mut().enumerate() {
                *ck = self.state.w[k * n + t];
            }
            return c;
        }
        let (Some(r), Some(s)) = (&self.features, &self.state.out_scale) else { return c };
        let m = r.cols;
        let row = r.row(t);
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = s.of(k) * row_dot(&self.state.w, m, k, row);
        }
        c
    }

    /// The output rows the configured paths apply.
    fn path_rows(&self) -> Vec<usize> {
        match self.config.paths {
            Paths::Input => PX_ROWS.collect(),
            Paths::Angle => ANGLE_ROWS.collect(),
            Paths::Both => (0..N_OUT).collect(),
        }
    }

    /// One 30 Hz tick's command: `(θ̂ clamped, θ_d, c)`. This is the hot path of a movement.
    pub fn command_at<F: Fn(Pixel) -> Joints>(
        &self,
        t: usize,
        ik: &F,
    ) -> (Joints, Joints, [f64; N_OUT]) {
        let c = self.tick_command(t, ik);
        (c.command, c.theta_d, c.correction)
    }

    /// One tick's command with the bounds applied and what bound ([`TickCommand`]).
    pub fn tick_command<F: Fn(Pixel) -> Joints>(&self, t: usize, ik: &F) -> TickCommand {
        let mut c = self.correction_at(t);
        let yd = self.target.pos_px[t];
        let mut y_hat = Pixel::new(yd.x - c[0], yd.y - c[1]);
        let mut bound_px = false;
        if self.config.bound_input_correction
            && self.config.paths != Paths::Angle
            && let Some(b) = &self.workspace
        {
            // the box, widened to y_d where the target itself leaves it: the correction may
            // not move the MLP's input out of its training domain, or further out
            let inside = Pixel::new(
                y_hat.x.clamp(b.min_x_px.min(yd.x), b.max_x_px.max(yd.x)),
                y_hat.y.clamp(b.min_y_px.min(yd.y), b.max_y_px.max(yd.y)),
            );
            if inside != y_hat {
                bound_px = true;
                y_hat = inside;
                c[0] = yd.x - inside.x;
                c[1] = yd.y - inside.y;
            }
        }
        let theta_d = ik(y_hat);
        let mut cmd = theta_d;
        let (mut clamped, mut bound_pct) = (false, false);
        let bound_angle = self.config.bound_angle_correction && self.config.paths != Paths::Input;
        for j in 0..N_JOINTS {
            let v = theta_d[j] - c[2 + j];
            if !(CMD_MIN_PCT..=CMD_MAX_PCT).contains(&v) {
                clamped = true;
                if bound_angle {
                    bound_pct = true;
                    c[2 + j] = theta_d[j] - v.clamp(CMD_MIN_PCT, CMD_MAX_PCT);
                }
            }
            cmd[j] = theta_d[j] - c[2 + j];
        }
        TickCommand {
            command: cmd.clamped_command(),
            theta_d,
            correction: c,
            clamped,
            bound_px,
            bound_pct,
        }
    }

    /// e_θ's reference for θ_d ([`AngleReference`]).
    fn angle_reference(&self, theta_d: &Joints) -> Joints {
        match self.config.angle_reference {
            AngleReference::Mlp => *theta_d,
            AngleReference::Clamped => theta_d.clamped_command(),
        }
    }

    fn active(&self, step: usize) -> Updated {
        match self.config.paths {
            Paths::Input => Updated::Input,
            Paths::Angle => Updated::Angle,
            Paths::Both => match self.config.schedule {
                Schedule::Simultaneous => Updated::Both,
                Schedule::Alternating => {
                    if step.is_multiple_of(2) {
                        Updated::Input
                    } else {
                        Updated::Angle
                    }
                }
                Schedule::Sequential => match self.state.phase {
                    Phase::Angle => Updated::Angle,
                    Phase::Input => Updated::Input,
                },
            },
        }
    }

    /// Runs one training step: a movement with the current correction, then the update.
    pub fn step<R, F>(&mut self, robot: &mut R, ik: F) -> Result<StepOutcome, LoopError>
    where
        R: Robot + ?Sized,
        F: Fn(Pixel) -> Joints,
    {
        if let Some(reason) = self.state.stopped {
            return Err(LoopError::Stopped(reason));
        }
        if self.needs_features() && self.features.is_none() {
            return Err(LoopError::NoFeatures);
        }
        if self.config.bound_input_correction
            && self.config.paths != Paths::Angle
            && self.workspace.is_none()
        {
            return Err(LoopError::NoWorkspace);
        }
        let k = self.state.step;
        let n = self.target.len();
        let online = self.config.learner.is_online() && k > 0;
        let w_start = self.state.w.clone();
        let active_online = if online { self.active(k) } else { Updated::None };
        if online && self.config.learner == Learner::Rls && self.state.rls.is_none() {
            let m = self.features.as_ref().map_or(0, |f| f.cols);
            self.state.rls = Some(Rls::new(m, self.config.rls_delta));
        }

        // the movement (online learners update W between ticks)
        // per tick θ_d and c; counts of clamped, input-bound and angle-bound ticks
        type Recorded = (Vec<Joints>, Vec<[f64; N_OUT]>, [usize; 3]);
        let rec: std::cell::RefCell<Recorded> =
            std::cell::RefCell::new((Vec::with_capacity(n), Vec::with_capacity(n), [0; 3]));
        let timing = self.config.timing;
        let target = self.target.pos_px.clone();
        let movement = {
            let this = std::cell::RefCell::new(&mut *self);
            let ik = &ik;
            play_with(
                robot,
                n,
                &timing,
                |t| {
                    let l = this.borrow();
                    let tc = l.tick_command(t, ik);
                    let mut r = rec.borrow_mut();
                    if r.0.len() == t {
                        r.0.push(tc.theta_d);
                        r.1.push(tc.correction);
                        for (count, hit) in
                            r.2.iter_mut().zip([tc.clamped, tc.bound_px, tc.bound_pct])
                        {
                            *count += usize::from(hit);
                        }
                    }
                    tc.command
                },
                |t, obs, pos| {
                    if online {
                        let td = rec.borrow().0[t];
                        let mut l = this.borrow_mut();
                        let td = l.angle_reference(&td);
                        let e = errors(pos, target[t], &obs.joints_pct, &td);
                        l.online_update(t, &e, active_online);
                    }
                },
            )?
        };
        let (desired, corrections, [clamped, bound_px, bound_pct]) = rec.into_inner();

        // errors and metrics
        let y_d = &self.target.pos_px;
        let mse = mse_px2(&movement.pos_px, y_d);
        let mut e_rows = vec![vec![0.0; n]; N_OUT];
        let mut angle_sq = 0.0;
        for t in 0..n {
            let reference = self.angle_reference(&desired[t]);
            let e = errors(movement.pos_px[t], y_d[t], &movement.joints_pct[t], &reference);
            for kk in 0..N_OUT {
                e_rows[kk][t] = e[kk];
            }
            angle_sq += e[2..].iter().map(|x| x * x).sum::<f64>();
        }
        let angle_rms = (angle_sq / (n * N_JOINTS) as f64).sqrt();
        let max_c = |rows: std::ops::Range<usize>| {
            corrections
                .iter()
                .flat_map(|c| c[rows.clone()].iter().map(|v| v.abs()))
                .fold(0.0, f64::max)
        };
        let finite = mse.is_finite() && self.state.w.iter().all(|v| v.is_finite());

        if k == 0 {
            self.state.mlp_only_mse_px2 = Some(mse);
            let rms = |rows: std::ops::Range<usize>| {
                let v: Vec<f64> = rows.flat_map(|r| e_rows[r].iter().copied()).collect();
                (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
            };
            self.state.out_scale = Some(match self.config.units {
                Units::Normalised => OutputScaling {
                    px: rms(PX_ROWS).max(self.config.min_scale_px),
                    pct: rms(ANGLE_ROWS).max(self.config.min_scale_pct),
                },
                Units::Raw => OutputScaling { px: 1.0, pct: 1.0 },
            });
            if self.config.auto_lead {
                self.state.lead_ticks =
                    estimate_lag_ticks(&movement.pos_px, y_d, self.config.max_lead_ticks);
            }
        }
        let is_best = finite && self.state.best.as_ref().is_none_or(|b| mse < b.mse_px2);
        if is_best {
            self.state.best = Some(Best { step: k, mse_px2: mse, w: w_start.clone() });
            self.state.steps_since_best = 0;
            self.state.phase_since_best = 0;
        } else {
            self.state.steps_since_best += 1;
            self.state.phase_since_best += 1;
        }
        let mlp_only = self.state.mlp_only_mse_px2.unwrap_or(f64::INFINITY);
        let mut stopped = None;
        if !finite || (k > 0 && mse > self.config.divergence_factor * mlp_only) {
            stopped = Some(StopReason::Diverged);
        } else if self.state.steps_since_best >= self.config.patience {
            stopped = Some(StopReason::NoImprovement);
        } else if k >= self.config.max_steps {
            stopped = Some(StopReason::StepCap);
        }
        // sequential: switch from the angle path to the input path
        if stopped.is_none()
            && self.config.paths == Paths::Both
            && self.config.schedule == Schedule::Sequential
            && self.state.phase == Phase::Angle
            && self.state.phase_since_best >= self.config.switch_patience
        {
            self.state.phase = Phase::Input;
            self.state.phase_since_best = 0;
            self.state.steps_since_best = 0;
        }

        let mut log = StepLog {
            step: k,
            mse_px2: mse,
            rmse_px: mse.sqrt(),
            rmse_cm: mse.sqrt() * CM_PER_PX,
            mean_distance_px: mean_distance_px(&movement.pos_px, y_d),
            angle_rms_pct: angle_rms,
            best_mse_px2: self.state.best.as_ref().map_or(f64::NAN, |b| b.mse_px2),
            is_best,
            lost_ticks: movement.lost_ticks,
            clamped_ticks: clamped,
            bound_px_ticks: bound_px,
            bound_pct_ticks: bound_pct,
            max_correction_px: max_c(PX_ROWS),
            max_correction_pct: max_c(ANGLE_ROWS),
            lead_ticks: self.state.lead_ticks,
            updated: active_online,
            fit_loss_before: f64::NAN,
            fit_loss_after: f64::NAN,
            ridge_loss: f64::NAN,
        };

        if stopped.is_none() && !self.config.learner.is_online() {
            let active = self.active(k);
            let (before, after, ridge) = self.batch_update(active, &corrections, &e_rows)?;
            log.updated = active;
            log.fit_loss_before = before;
            log.fit_loss_after = after;
            log.ridge_loss = ridge;
        }
        if let Some(reason) = stopped {
            self.state.stopped = Some(reason);
            if let Some(b) = &self.state.best {
                self.state.w = b.w.clone();
            }
        }
        self.state.last_joints_pct = movement.joints_pct.clone();
        self.state.last_commands = movement.commands.clone();
        self.state.log.push(log.clone());
        self.state.step = k + 1;
        Ok(StepOutcome { log, movement, desired_joints: desired, corrections, stopped })
    }

    fn online_update(&mut self, t: usize, e: &[f64; N_OUT], active: Updated) {
        let lead = self.state.lead_ticks;
        if t < lead {
            return;
        }
        let (Some(r), Some(s)) = (&self.features, self.state.out_scale) else { return };
        let m = r.cols;
        let row = r.row(t - lead).to_vec();
        let kappa = self.config.kappa;
        let rows = active.rows();
        match self.config.learner {
            Learner::Lms => {
                for &kk in &rows {
                    lms_update(
                        &mut self.state.w,
                        m,
                        kk,
                        &row,
                        kappa * e[kk] / s.of(kk),
                        self.config.lms_rate,
                    );
                }
            }
            Learner::Hebbian => {
                for &kk in &rows {
                    hebbian_update(
                        &mut self.state.w,
                        m,
                        kk,
                        &row,
                        e[kk],
                        self.config.hebbian_rate * kappa,
                        self.config.hebbian_decay,
                    );
                }
            }
            Learner::Rls => {
                if let Some(rls) = self.state.rls.as_mut() {
                    let gain = rls.gain(&row);
                    for &kk in &rows {
                        let ek = kappa * e[kk] / s.of(kk);
                        self.state.w[kk * m..(kk + 1) * m]
                            .iter_mut()
                            .zip(&gain)
                            .for_each(|(w, g)| *w += ek * g);
                    }
                }
            }
            _ => {}
        }
    }

    /// Fits the active rows to `c_prev + κ e(t+δ)` (or `κ e(t+δ)`); returns the normalised
    /// losses (before, after, ridge).
    fn batch_update(
        &mut self,
        active: Updated,
        applied: &[[f64; N_OUT]],
        e_rows: &[Vec<f64>],
    ) -> Result<(f64, f64, f64), LoopError> {
        let n = self.target.len();
        let lead = self.state.lead_ticks;
        let kappa = self.config.kappa;
        let cumulative = self.config.target_mode == TargetMode::Cumulative;
        let rows = active.rows();
        let target_of = |kk: usize, t: usize, scale: f64| {
            let c = if cumulative { applied[t][kk] } else { 0.0 };
            (c + kappa * led(&e_rows[kk], lead, t)) / scale
        };
        if self.config.learner == Learner::Ilc {
            let sigma = self.config.ilc_sigma_ticks;
            let mut before = 0.0;
            for &kk in &rows {
                let z: Vec<f64> = (0..n).map(|t| target_of(kk, t, 1.0)).collect();
                before += z
                    .iter()
                    .zip(&self.state.w[kk * n..(kk + 1) * n])
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    / n as f64;
                let filtered = zero_phase_lowpass(&z, sigma);
                self.state.w[kk * n..(kk + 1) * n].copy_from_slice(&filtered);
            }
            return Ok((before / rows.len().max(1) as f64, f64::NAN, f64::NAN));
        }
        let s = self.state.out_scale.ok_or(LoopError::NoFeatures)?;
        let r = self.features.as_ref().ok_or(LoopError::NoFeatures)?;
        let m = r.cols;
        let smooth = self.config.smoothness;
        if self.gram.is_none() {
            self.gram = Some(Gram::new(r, smooth > 0.0));
        }
        let gram = self.gram.as_ref().ok_or(LoopError::NoFeatures)?;
        let problems: Vec<RowProblem> = rows
            .iter()
            .map(|&kk| {
                let z: Vec<f64> = (0..n).map(|t| target_of(kk, t, s.of(kk))).collect();
                let zz = z.iter().map(|x| x * x).sum::<f64>() / n as f64;
                let mu = if ANGLE_ROWS.contains(&kk) { smooth } else { 0.0 };
                RowProblem { k: kk, b: Gram::rhs(r, &z), zz, mu }
            })
            .collect();
        let mean_loss = |w: &[f64]| {
            problems
                .iter()
                .map(|p| gram.loss(&w[p.k * m..(p.k + 1) * m], &p.b, p.zz, p.mu))
                .sum::<f64>()
                / problems.len().max(1) as f64
        };
        let before = mean_loss(&self.state.w);
        // ridge solution (the learner itself, or the comparison logged beside Adam)
        let lambda = match self.config.units {
            Units::Normalised => self.config.ridge_lambda,
            Units::Raw => self.config.ridge_lambda * (0..m).map(|i| gram.g[i * m + i]).sum::<f64>(),
        };
        let mut ridge_w = vec![0.0; N_OUT * m];
        let mut ridge_ok = true;
        for p in &problems {
            let key = p.mu;
            if self.ridge.as_ref().is_none_or(|(mu, _)| *mu != key) {
                match ridge_factor(gram, key, lambda) {
                    Ok(f) => self.ridge = Some((key, f)),
                    Err(e) if self.config.learner == Learner::Ridge => return Err(e.into()),
                    Err(_) => {
                        ridge_ok = false;
                        break;
                    }
                }
            }
            if let Some((_, f)) = &self.ridge {
                ridge_w[p.k * m..(p.k + 1) * m].copy_from_slice(&f.solve(&p.b));
            }
        }
        let ridge_loss = if ridge_ok { mean_loss(&ridge_w) } else { f64::NAN };
        let grad_scale = match self.config.units {
            Units::Normalised => 1.0,
            Units::Raw => 1.0 / N_OUT as f64,
        };
        match self.config.learner {
            Learner::Ridge => {
                for p in &problems {
                    self.state.w[p.k * m..(p.k + 1) * m]
                        .copy_from_slice(&ridge_w[p.k * m..(p.k + 1) * m]);
                }
            }
            _ => {
                let adam = self.state.adam.get_or_insert_with(|| AdamState::new(m));
                adam_epochs(
                    gram,
                    &mut self.state.w,
                    adam,
                    &self.config.adam,
                    &problems,
                    self.config.epochs,
                    grad_scale,
                );
            }
        }
        let after = mean_loss(&self.state.w);
        Ok((before, after, ridge_loss))
    }

    /// Runs steps until the loop stops; `on_step` sees each outcome (for logs and files).
    pub fn run<R, F, S>(&mut self, robot: &mut R, ik: F, mut on_step: S) -> Result<(), LoopError>
    where
        R: Robot + ?Sized,
        F: Fn(Pixel) -> Joints,
        S: FnMut(&Self, &StepOutcome) -> Result<(), LoopError>,
    {
        while !self.is_done() {
            let out = self.step(robot, &ik)?;
            on_step(self, &out)?;
        }
        Ok(())
    }
}

/// The six errors of one tick: e_y = y_a − y_d (px), e_θ = θ_a − θ_d (%).
fn errors(y_a: Pixel, y_d: Pixel, theta_a: &Joints, theta_d: &Joints) -> [f64; N_OUT] {
    let mut e = [0.0; N_OUT];
    e[0] = y_a.x - y_d.x;
    e[1] = y_a.y - y_d.y;
    for j in 0..N_JOINTS {
        e[2 + j] = theta_a[j] - theta_d[j];
    }
    e
}
