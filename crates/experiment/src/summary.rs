//! Aggregates over runs (Fig. 5.5a/b), Welch's t-tests between conditions, the degree of
//! correlation per ensemble (Table 5.1), and `summary.json`.

use std::collections::BTreeMap;

use purkinje_analysis::correlation::degree_of_correlation;
use purkinje_analysis::metrics::MeanStd;
use purkinje_analysis::stats::compare;
use purkinje_core::units::CM_PER_PX;
use serde::{Deserialize, Serialize};

use crate::config::ReservoirChoice;
use crate::runner::{ExperimentOutput, RunResult};

/// One condition over its runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ConditionSummary {
    /// Name.
    pub name: String,
    /// Reservoir label.
    pub reservoir: String,
    /// Paths trained.
    pub paths: String,
    /// Mean best MSE over runs, px².
    pub best_mse_px2: f64,
    /// Sample std of the best MSE over runs (NaN with one run), px².
    pub best_mse_std_px2: f64,
    /// Mean best step over runs.
    pub best_step: f64,
    /// Best RMSE per run, mean ± std, px.
    pub best_rmse_px: MeanStd,
    /// Best RMSE per run, mean ± std, cm.
    pub best_rmse_cm: MeanStd,
    /// Steps run per run (step 0 included), mean.
    pub steps: f64,
    /// MSE of step 0 (the MLP alone on this condition's fresh robot), mean over runs, px².
    pub mlp_only_mse_px2: f64,
    /// MSE per training step over runs (n = runs still going at that step).
    pub mse_per_step: Vec<MeanStd>,
    /// Why each run stopped.
    pub stops: Vec<String>,
    /// Lead used by each run, ticks.
    pub lead_ticks: Vec<usize>,
    /// Number of runs.
    pub runs: usize,
}

/// Welch's t-test between two conditions' best MSEs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PairTest {
    /// Condition a.
    pub a: String,
    /// Condition b.
    pub b: String,
    /// Runs of a.
    pub n_a: usize,
    /// Runs of b.
    pub n_b: usize,
    /// t statistic (NaN when not computable).
    pub t: f64,
    /// Welch–Satterthwaite df.
    pub df: f64,
    /// Two-sided p-value.
    pub p: f64,
    /// Hedges' g.
    pub hedges_g: f64,
    /// Why it could not be computed, if so.
    pub note: Option<String>,
}

/// The degree of correlation of one ensemble (eq. 5.1).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Correlation {
    /// Unit-length columns, not centred (the thesis's).
    pub raw: f64,
    /// Mean-centred first.
    pub centred: f64,
    /// Feature columns (modules).
    pub modules: usize,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Experiment name.
    pub name: String,
    /// The robot that ran it (`"simulated arm"`, or a real robot's name).
    pub robot: String,
    /// The better condition (lowest mean best MSE).
    pub best_condition: String,
    /// Its MLP-only MSE (step 0), px².
    pub mlp_only_mse_px2: f64,
    /// Its best MSE (mean over runs), px².
    pub best_mse_px2: f64,
    /// Its best step (run 0's).
    pub best_step: usize,
    /// Its steps run (run 0's, step 0 included).
    pub steps: usize,
    /// Its best RMSE, cm.
    pub rmse_cm: f64,
    /// Every condition.
    pub conditions: Vec<ConditionSummary>,
    /// Degree of correlation per reservoir (run 0's ensemble).
    pub degree_of_correlation: BTreeMap<String, Correlation>,
    /// The sines' replay MSE against the target (mean of the replays), px².
    pub noise_floor_mse_px2: f64,
    /// MLP alone repeated with rests (Fig. 4.10e), px².
    pub mlp_only_repeats_mse_px2: Vec<f64>,
    /// Welch's t-tests between every pair of conditions (best MSE per run).
    pub tests: Vec<PairTest>,
    /// Wall-clock seconds of the whole command (not part of any result file compared for
    /// determinism).
    pub seconds: f64,
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
}

/// Aggregates the runs of every condition.
pub fn summarize(out: &ExperimentOutput, seconds: f64) -> Summary {
    let cfg = &out.config;
    let mut conditions = Vec::new();
    for c in &cfg.conditions {
        let runs: Vec<&RunResult> = out.runs.iter().filter(|r| r.condition == c.name).collect();
        let best: Vec<f64> = runs.iter().map(|r| r.best_mse_px2).collect();
        let rmse: Vec<f64> = best.iter().map(|m| m.sqrt()).collect();
        let series: Vec<Vec<f64>> = runs.iter().map(|r| r.mse_px2.clone()).collect();
        let ms = MeanStd::of(&best);
        conditions.push(ConditionSummary {
            name: c.name.clone(),
            reservoir: c.reservoir.label().into(),
            paths: format!("{:?}", c.loop_config.paths).to_lowercase(),
            best_mse_px2: ms.mean,
            best_mse_std_px2: ms.std,
            best_step: mean(&runs.iter().map(|r| r.best_step as f64).collect::<Vec<_>>()),
            best_rmse_px: MeanStd::of(&rmse),
            best_rmse_cm: MeanStd::of(&rmse.iter().map(|r| r * CM_PER_PX).collect::<Vec<_>>()),
            steps: mean(&runs.iter().map(|r| r.steps as f64).collect::<Vec<_>>()),
            mlp_only_mse_px2: mean(
                &runs.iter().filter_map(|r| r.mse_px2.first().copied()).collect::<Vec<_>>(),
            ),
            mse_per_step: MeanStd::per_index(&series),
            stops: runs.iter().map(|r| r.stop.clone()).collect(),
            lead_ticks: runs.iter().map(|r| r.lead_ticks).collect(),
            runs: runs.len(),
        });
    }
    let best_idx = conditions
        .iter()
        .enumerate()
        .filter(|(_, c)| c.best_mse_px2.is_finite())
        .min_by(|a, b| a.1.best_mse_px2.total_cmp(&b.1.best_mse_px2))
        .map_or(0, |(i, _)| i);
    let bc = &conditions[best_idx];
    let run0 = out.runs.iter().find(|r| r.condition == bc.name);
    let mut tests = Vec::new();
    let reference =
        cfg.compare_to.as_ref().and_then(|n| conditions.iter().position(|c| &c.name == n));
    for i in 0..conditions.len() {
        for j in i + 1..conditions.len() {
            if reference.is_some_and(|r| i != r && j != r) {
                continue;
            }
            let a: Vec<f64> = out
                .runs
                .iter()
                .filter(|r| r.condition == conditions[i].name)
                .map(|r| r.best_mse_px2)
                .collect();
            let b: Vec<f64> = out
                .runs
                .iter()
                .filter(|r| r.condition == conditions[j].name)
                .map(|r| r.best_mse_px2)
                .collect();
            let (t, df, p, g, note) = match compare(&a, &b) {
                Ok(c) => (c.welch.t, c.welch.df, c.welch.p_two_sided, c.hedges_g, None),
                Err(e) => (f64::NAN, f64::NAN, f64::NAN, f64::NAN, Some(e.to_string())),
            };
            tests.push(PairTest {
                a: conditions[i].name.clone(),
                b: conditions[j].name.clone(),
                n_a: a.len(),
                n_b: b.len(),
                t,
                df,
                p,
                hedges_g: g,
                note,
            });
        }
    }
    let mut doc = BTreeMap::new();
    for (kind, f) in &out.features {
        let d = degree_of_correlation(f);
        let key = match kind {
            ReservoirChoice::Rebasics => "rebasics",
            ReservoirChoice::Esn => "esn",
            ReservoirChoice::EsnTheta => "esn_theta",
            ReservoirChoice::None => continue,
        };
        doc.insert(
            key.to_string(),
            Correlation { raw: d.raw, centred: d.centred, modules: f.cols },
        );
    }
    Summary {
        name: cfg.name.clone(),
        robot: out.robot.clone(),
        best_condition: bc.name.clone(),
        mlp_only_mse_px2: bc.mlp_only_mse_px2,
        best_mse_px2: bc.best_mse_px2,
        best_step: run0.map_or(0, |r| r.best_step),
        steps: run0.map_or(0, |r| r.steps),
        rmse_cm: bc.best_mse_px2.sqrt() * CM_PER_PX,
        conditions,
        degree_of_correlation: doc,
        noise_floor_mse_px2: mean(&out.shared.info.noise_floor_mse_px2),
        mlp_only_repeats_mse_px2: out.shared.info.mlp_only_repeats_mse_px2.clone(),
        tests,
        seconds,
    }
}
