//! Experiment configuration: a TOML file of shared stages (babbling, MLP, target) and
//! conditions × runs, with built-in presets. Unknown keys are rejected; semantic errors name
//! the key (`conditions[2].loop.kappa = -1: expected a finite number > 0`).

use purkinje_arm::SimArmParams;
use purkinje_arm::target::TargetConfig;
use purkinje_control::babble::BabbleConfig;
use purkinje_control::cerebellum::{ConfigError, Learner, LoopConfig, Paths, Schedule};
use purkinje_ik::MlpConfig;
use purkinje_reservoir::{EsnEnsembleConfig, RebasicsConfig};
use serde::{Deserialize, Serialize};

/// The names of the built-in presets ([`ExperimentConfig::preset`]).
pub const PRESETS: [&str; 4] = ["thesis", "full", "variants", "run"];

/// The experiment's seeds (DESIGN.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Seeds {
    /// The simulated robot's parameters and noise (default 1).
    pub robot: u64,
    /// Babbling and the MLP (default 2).
    pub data: u64,
    /// Reservoirs: run r's reservoir of each kind is built from this seed and r (default 3).
    /// ESN(y_d) and ESN([y_d; θ]) of one run share a seed and so their recurrent weights: a
    /// paired comparison in which only the input differs.
    pub reservoir: u64,
}

impl Default for Seeds {
    fn default() -> Self {
        Self { robot: 1, data: 2, reservoir: 3 }
    }
}

/// Which reservoir drives a condition's readout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReservoirChoice {
    /// reBASICS (pulse-driven, features computed once).
    Rebasics,
    /// The ESN ensemble driven by y_d (features computed once).
    Esn,
    /// The ESN ensemble driven by [y_d; θ], θ from the previous movement (recomputed every
    /// training step; the thesis saw it collapse).
    EsnTheta,
    /// No reservoir (the ILC baseline; the condition's learner must be `ilc`).
    None,
}

impl ReservoirChoice {
    /// Label used in names and reports.
    pub fn label(self) -> &'static str {
        match self {
            Self::Rebasics => "reBASICS",
            Self::Esn => "ESN(y_d)",
            Self::EsnTheta => "ESN([y_d; θ])",
            Self::None => "no reservoir",
        }
    }
}

/// Which θ drives ESN([y_d; θ]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThetaSource {
    /// The joint angles achieved in the previous movement (default).
    Achieved,
    /// The joint angles commanded in the previous movement.
    Commanded,
}

/// One experimental condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionConfig {
    /// Name, unique in the experiment (letters, digits, `-`, `_`), used as a folder name.
    pub name: String,
    /// The reservoir.
    pub reservoir: ReservoirChoice,
    /// θ source of ESN([y_d; θ]) (default achieved).
    #[serde(default = "default_theta")]
    pub theta: ThetaSource,
    /// The training loop's settings (defaults: the thesis's).
    #[serde(default, rename = "loop")]
    pub loop_config: LoopConfig,
}

fn default_theta() -> ThetaSource {
    ThetaSource::Achieved
}

impl ConditionConfig {
    /// A condition with the thesis's loop settings except `paths`.
    pub fn new(name: &str, reservoir: ReservoirChoice, paths: Paths) -> Self {
        Self {
            name: name.into(),
            reservoir,
            theta: ThetaSource::Achieved,
            loop_config: LoopConfig { paths, ..LoopConfig::default() },
        }
    }
}

/// The reservoirs' hyper-parameters (Table 3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Reservoirs {
    /// reBASICS (default 800 × 100).
    pub rebasics: RebasicsConfig,
    /// The ESN ensemble (default 80 × 1000); `inputs` is set to 2 (y_d) or 6 ([y_d; θ]).
    pub esn: EsnEnsembleConfig,
}

/// A whole experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    /// Name of the experiment (default "experiment").
    pub name: String,
    /// Seeds.
    pub seeds: Seeds,
    /// The simulated arm.
    pub sim: SimArmParams,
    /// Motor babbling (Algorithm 1).
    pub babble: BabbleConfig,
    /// The MLP inverse kinematics (§4.4–4.5).
    pub ik: MlpConfig,
    /// Recording the target movement (§4.6).
    pub target: TargetConfig,
    /// Replays of the joint sines against the target: the noise floor (default 3).
    pub noise_floor_repeats: usize,
    /// The MLP alone repeated this many times with rests, the warm-up baseline of Fig. 4.10e
    /// (default 10; 0 skips it).
    pub mlp_only_repeats: usize,
    /// Runs (seeded repetitions) of every condition (default 3).
    pub runs: usize,
    /// Reservoir hyper-parameters.
    pub reservoirs: Reservoirs,
    /// The conditions.
    pub conditions: Vec<ConditionConfig>,
    /// Welch's t-tests of every condition against this one only (default: every pair).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compare_to: Option<String>,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        preset_run()
    }
}

/// Why a config could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentConfigError {
    /// The TOML does not parse or has unknown keys (the message names the key and line).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: {source}")]
    Invalid {
        /// The file.
        path: String,
        /// Which key and what is expected.
        #[source]
        source: ConfigError,
    },
    /// Not a preset name and no such file.
    #[error("'{0}' is neither a preset (thesis, full, variants, run) nor a readable file")]
    UnknownPreset(String),
}

fn err(
    key: impl Into<String>,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> ConfigError {
    ConfigError::new(key, value, expected)
}

impl ExperimentConfig {
    /// Checks every rule; the error names the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.runs == 0 {
            return Err(err("runs", 0, "an integer >= 1"));
        }
        if self.conditions.is_empty() {
            return Err(err("conditions", "[]", "at least one [[conditions]] table"));
        }
        if self.noise_floor_repeats == 0 {
            return Err(err("noise_floor_repeats", 0, "an integer >= 1"));
        }
        self.babble.check().map_err(|e| err("babble", e, "a valid babbling config"))?;
        self.ik.check().map_err(|e| err("ik", e, "a valid MLP config"))?;
        if self.target.loops_played == 0 {
            return Err(err("target.loops_played", 0, "an integer >= 1"));
        }
        if self.target.loops_extended == 0 {
            return Err(err("target.loops_extended", 0, "an integer >= 1"));
        }
        let uses = |r: ReservoirChoice| self.conditions.iter().any(|c| c.reservoir == r);
        if uses(ReservoirChoice::Rebasics) {
            self.reservoirs
                .rebasics
                .validate()
                .map_err(|e| err("reservoirs.rebasics", e, "a valid reBASICS config"))?;
            let t = self.target.loops_extended * purkinje_arm::target::COMMANDS_PER_LOOP;
            if self.reservoirs.rebasics.used_steps != t {
                return Err(err(
                    "reservoirs.rebasics.used_steps",
                    self.reservoirs.rebasics.used_steps,
                    "the target's length (120 × target.loops_extended)",
                ));
            }
        }
        if uses(ReservoirChoice::Esn) || uses(ReservoirChoice::EsnTheta) {
            self.reservoirs
                .esn
                .validate()
                .map_err(|e| err("reservoirs.esn", e, "a valid ESN ensemble config"))?;
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, c) in self.conditions.iter().enumerate() {
            let key = format!("conditions[{i}]");
            if c.name.is_empty()
                || !c.name.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_')
            {
                return Err(err(
                    format!("{key}.name"),
                    format!("{:?}", c.name),
                    "a non-empty name of letters, digits, '-' and '_'",
                ));
            }
            if !names.insert(c.name.clone()) {
                return Err(err(format!("{key}.name"), &c.name, "a name no other condition has"));
            }
            c.loop_config.validate(&format!("{key}.loop"))?;
            let ilc = c.loop_config.learner == Learner::Ilc;
            if ilc != (c.reservoir == ReservoirChoice::None) {
                return Err(err(
                    format!("{key}.reservoir"),
                    format!("{:?} with learner {:?}", c.reservoir, c.loop_config.learner),
                    "reservoir = \"none\" exactly when loop.learner = \"ilc\"",
                ));
            }
        }
        if let Some(name) = &self.compare_to
            && !names.contains(name)
        {
            return Err(err("compare_to", name, "the name of one of the [[conditions]]"));
        }
        Ok(())
    }

    /// Parses and validates TOML text (`path` is only used in messages).
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ExperimentConfigError> {
        let cfg: Self = toml::from_str(text).map_err(|e| ExperimentConfigError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
        cfg.validate()
            .map_err(|source| ExperimentConfigError::Invalid { path: path.into(), source })?;
        Ok(cfg)
    }

    /// The config as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# could not render the config: {e}\n"))
    }

    /// The built-in preset `name` (one of [`PRESETS`]); `runs` only matters for `full`.
    pub fn preset(name: &str, runs: Option<usize>) -> Option<Self> {
        Some(match name {
            "thesis" => preset_thesis(),
            "full" => preset_full(runs.unwrap_or(3)),
            "variants" => preset_variants(),
            "run" => preset_run(),
            _ => return None,
        })
    }

    /// A preset by name (one of [`PRESETS`]), or a TOML file.
    pub fn resolve(name_or_path: &str, runs: Option<usize>) -> Result<Self, ExperimentConfigError> {
        let mut cfg = match Self::preset(name_or_path, runs) {
            Some(cfg) => cfg,
            None => {
                let path = name_or_path;
                let text = std::fs::read_to_string(path)
                    .map_err(|_| ExperimentConfigError::UnknownPreset(path.into()))?;
                Self::from_toml(&text, path)?
            }
        };
        if let Some(r) = runs {
            cfg.runs = r;
        }
        cfg.validate().map_err(|source| ExperimentConfigError::Invalid {
            path: name_or_path.into(),
            source,
        })?;
        Ok(cfg)
    }
}

/// The thesis's condition in `purkinje run`: reBASICS, both paths simultaneously, no lead, κ = 1.
pub fn thesis_condition() -> ConditionConfig {
    ConditionConfig::new("thesis", ReservoirChoice::Rebasics, Paths::Both)
}

/// purkinje's recommended condition (see the README for the evidence): reBASICS, the input
/// path, the lead estimated from the MLP-only movement, κ = 0.5.
pub fn recommended_condition() -> ConditionConfig {
    let mut c = ConditionConfig::new("recommended", ReservoirChoice::Rebasics, Paths::Input);
    c.loop_config.auto_lead = true;
    c.loop_config.kappa = 0.5;
    c
}

fn base(name: &str) -> ExperimentConfig {
    ExperimentConfig {
        name: name.into(),
        seeds: Seeds::default(),
        sim: SimArmParams::default(),
        babble: BabbleConfig::default(),
        ik: MlpConfig::default(),
        target: TargetConfig::default(),
        noise_floor_repeats: 3,
        mlp_only_repeats: 10,
        runs: 3,
        reservoirs: Reservoirs::default(),
        conditions: Vec::new(),
        compare_to: None,
    }
}

/// `purkinje run`'s default: the thesis's condition beside the recommended one, one run each.
pub fn preset_run() -> ExperimentConfig {
    ExperimentConfig {
        runs: 1,
        mlp_only_repeats: 0,
        conditions: vec![thesis_condition(), recommended_condition()],
        ..base("run")
    }
}

/// The thesis's grid (§5.1): reBASICS × {input, angle, both}, ESN(y_d) both, ESN([y_d; θ])
/// both, 3 runs each, and the MLP alone repeated 10×.
pub fn preset_thesis() -> ExperimentConfig {
    use ReservoirChoice::*;
    ExperimentConfig {
        conditions: vec![
            ConditionConfig::new("rebasics-input", Rebasics, Paths::Input),
            ConditionConfig::new("rebasics-angle", Rebasics, Paths::Angle),
            ConditionConfig::new("rebasics-both", Rebasics, Paths::Both),
            ConditionConfig::new("esn-both", Esn, Paths::Both),
            ConditionConfig::new("esn-theta-both", EsnTheta, Paths::Both),
        ],
        ..base("thesis")
    }
}

/// Every reservoir × every path (§5.1's missing comparisons), plus the ILC baseline.
pub fn preset_full(runs: usize) -> ExperimentConfig {
    use ReservoirChoice::*;
    let mut conditions = Vec::new();
    for (r, label) in [(Rebasics, "rebasics"), (Esn, "esn"), (EsnTheta, "esn-theta")] {
        for (p, pl) in [(Paths::Input, "input"), (Paths::Angle, "angle"), (Paths::Both, "both")] {
            conditions.push(ConditionConfig::new(&format!("{label}-{pl}"), r, p));
        }
    }
    let mut ilc = ConditionConfig::new("ilc-input", None, Paths::Input);
    ilc.loop_config.learner = Learner::Ilc;
    ilc.loop_config.auto_lead = true;
    ilc.loop_config.kappa = 0.5;
    conditions.push(ilc);
    conditions.push(recommended_condition());
    ExperimentConfig { runs, conditions, ..base("full") }
}

/// purkinje's own switches, one at a time and combined, against the thesis's condition
/// (reBASICS, both paths, Adam, κ = 1, no lead), 3 runs each: the paths alone; a lead
/// (automatic) and a gain κ = 0.5 on the input path, alone and together (the recommended
/// condition); the same on both paths; the smoothness penalty on the angle path; the
/// sequential and alternating schedules; the ridge, LMS, RLS and sign-Hebbian learners on the
/// recommended setting; and the ILC baseline without a reservoir. The evidence behind the
/// recommended condition (README).
pub fn preset_variants() -> ExperimentConfig {
    use ReservoirChoice::Rebasics;
    let cond = |name: &str, paths: Paths, f: &dyn Fn(&mut LoopConfig)| {
        let mut c = ConditionConfig::new(name, Rebasics, paths);
        f(&mut c.loop_config);
        c
    };
    let lead = |l: &mut LoopConfig| l.auto_lead = true;
    let half = |l: &mut LoopConfig| l.kappa = 0.5;
    let both_switches = |l: &mut LoopConfig| {
        l.auto_lead = true;
        l.kappa = 0.5;
    };
    let learner = |learner: Learner| {
        move |l: &mut LoopConfig| {
            both_switches(l);
            l.learner = learner;
        }
    };
    let mut ilc = ConditionConfig::new("ilc-input", ReservoirChoice::None, Paths::Input);
    ilc.loop_config.learner = Learner::Ilc;
    both_switches(&mut ilc.loop_config);
    let conditions = vec![
        thesis_condition(),
        cond("input", Paths::Input, &|_| {}),
        cond("angle", Paths::Angle, &|_| {}),
        cond("input-lead", Paths::Input, &lead),
        cond("input-kappa", Paths::Input, &half),
        recommended_condition(),
        cond("both-lead-kappa", Paths::Both, &both_switches),
        cond("angle-smooth", Paths::Angle, &|l| l.smoothness = 1.0),
        cond("angle-lead-kappa", Paths::Angle, &both_switches),
        cond("both-sequential", Paths::Both, &|l| l.schedule = Schedule::Sequential),
        cond("both-alternating", Paths::Both, &|l| l.schedule = Schedule::Alternating),
        cond("recommended-ridge", Paths::Input, &learner(Learner::Ridge)),
        cond("recommended-lms", Paths::Input, &learner(Learner::Lms)),
        cond("recommended-rls", Paths::Input, &learner(Learner::Rls)),
        cond("recommended-hebbian", Paths::Input, &learner(Learner::Hebbian)),
        ilc,
    ];
    ExperimentConfig {
        mlp_only_repeats: 0,
        conditions,
        compare_to: Some("thesis".into()),
        ..base("variants")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_round_trip_through_toml() {
        for cfg in [preset_run(), preset_thesis(), preset_full(2), preset_variants()] {
            cfg.validate().unwrap();
            let text = cfg.to_toml();
            let back = ExperimentConfig::from_toml(&text, "x.toml").unwrap();
            assert_eq!(back, cfg);
        }
    }

    #[test]
    fn unknown_keys_are_rejected_with_their_name() {
        let e =
            ExperimentConfig::from_toml("runs = 2\nbogus = 1\n", "a.toml").unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
        let e = ExperimentConfig::from_toml(
            "[[conditions]]\nname = \"a\"\nreservoir = \"rebasics\"\n[conditions.loop]\nkapa = 1\n",
            "a.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("kapa"), "{e}");
    }

    #[test]
    fn validation_names_the_key() {
        let e = ExperimentConfig::from_toml(
            "[[conditions]]\nname = \"a\"\nreservoir = \"rebasics\"\n[conditions.loop]\nkappa = -1.0\n",
            "a.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("conditions[0].loop.kappa") && e.contains("> 0"), "{e}");
        let mut c = preset_run();
        c.runs = 0;
        assert!(c.validate().unwrap_err().to_string().contains("runs"));
        let mut c = preset_run();
        c.conditions[1].name = "thesis".into();
        assert!(c.validate().unwrap_err().to_string().contains("conditions[1].name"));
        let mut c = preset_run();
        c.conditions[0].reservoir = ReservoirChoice::None;
        assert!(c.validate().unwrap_err().to_string().contains("conditions[0].reservoir"));
        assert!(matches!(
            ExperimentConfig::resolve("/no/such/file.toml", None),
            Err(ExperimentConfigError::UnknownPreset(_))
        ));
    }
}
