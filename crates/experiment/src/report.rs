//! The experiment's report: the thesis's numbers beside this run's in every table ("figure
//! only" where the thesis gives none), and the thesis's findings checked against the measured
//! numbers — stated as measured, never tuned to agree.

use std::path::Path;

use purkinje_control::cerebellum::{Learner, LoopConfig, Paths};
use purkinje_report::doc::{fmt_mean_std, fmt_num, fmt_p};
use purkinje_report::{ConditionCurves, Report, ReportError, Table, Thesis, VsTable, figures};

use crate::config::{ConditionConfig, ReservoirChoice};
use crate::runner::ExperimentOutput;
use crate::summary::{ConditionSummary, Summary};

fn thesis_loop(l: &LoopConfig) -> bool {
    let d = LoopConfig::default();
    l.learner == Learner::Adam
        && !l.auto_lead
        && l.lead_ticks == 0
        && l.kappa == d.kappa
        && l.smoothness == 0.0
        && l.schedule == d.schedule
        && l.target_mode == d.target_mode
}

/// The condition that runs the thesis's setting for this reservoir and paths, if any.
fn find<'a>(
    out: &ExperimentOutput,
    s: &'a Summary,
    reservoir: ReservoirChoice,
    paths: Paths,
) -> Option<&'a ConditionSummary> {
    let c: &ConditionConfig = out.config.conditions.iter().find(|c| {
        c.reservoir == reservoir && c.loop_config.paths == paths && thesis_loop(&c.loop_config)
    })?;
    s.conditions.iter().find(|x| x.name == c.name)
}

fn v(text: &str) -> Thesis {
    Thesis::Value(text.into())
}

/// Steps until a condition's mean MSE first reaches `level` (None if never).
fn steps_to(c: &ConditionSummary, level: f64) -> Option<usize> {
    c.mse_per_step.iter().position(|m| m.mean <= level)
}

/// Builds the report (without writing it).
pub fn build_report(out: &ExperimentOutput, s: &Summary) -> Report {
    let mut r = Report::new(format!("purkinje — experiment '{}'", s.name));
    let cfg = &out.config;
    {
        let sec = r.section("Setup");
        let robot = if out.robot == crate::runner::SIMULATED_ARM {
            format!(
                "Simulated Affetto arm (robot seed {}); every condition starts from a fresh \
                 simulator warmed up by the same routine",
                cfg.seeds.robot
            )
        } else {
            format!(
                "Robot: {}; the conditions took turns on it, each after the same warm-up routine",
                out.robot
            )
        };
        sec.paragraph(format!(
            "{robot}. {} babbled samples ({} seen), MLP y→θ with hidden {:?}, target: the §4.6 \
             joint sines recorded and extended to {} loops. {} condition(s) × {} run(s). \
             Training stops after 5 steps without a new best MSE (or the step cap / divergence \
             guard).",
            out.shared.info.samples,
            out.shared.info.valid_samples,
            cfg.ik.hidden,
            cfg.target.loops_extended,
            cfg.conditions.len(),
            cfg.runs
        ));
        let mut t = Table::new(
            "Conditions",
            ["name", "reservoir", "paths", "learner", "lead", "κ", "schedule"],
        );
        for c in &cfg.conditions {
            let l = &c.loop_config;
            t.push_row([
                c.name.clone(),
                c.reservoir.label().to_string(),
                format!("{:?}", l.paths).to_lowercase(),
                format!("{:?}", l.learner).to_lowercase(),
                if l.auto_lead {
                    format!("auto (≤ {})", l.max_lead_ticks)
                } else {
                    l.lead_ticks.to_string()
                },
                fmt_num(l.kappa, 2),
                format!("{:?}", l.schedule).to_lowercase(),
            ]);
        }
        sec.table(t);
    }
    {
        let sec = r.section("Results per condition (Fig. 5.5b)");
        let mut t = Table::new(
            "Best MSE and RMSE per run, mean ± std over runs (n = runs)",
            [
                "condition",
                "n",
                "MLP-only MSE px²",
                "best MSE px²",
                "best RMSE px",
                "best RMSE cm",
                "best step",
                "steps",
                "stops",
            ],
        );
        for c in &s.conditions {
            t.push_row([
                c.name.clone(),
                c.runs.to_string(),
                fmt_num(c.mlp_only_mse_px2, 0),
                if c.best_mse_std_px2.is_finite() {
                    format!("{} ± {}", fmt_num(c.best_mse_px2, 0), fmt_num(c.best_mse_std_px2, 0))
                } else {
                    fmt_num(c.best_mse_px2, 0)
                },
                fmt_mean_std(&c.best_rmse_px, 1),
                fmt_mean_std(&c.best_rmse_cm, 2),
                fmt_num(c.best_step, 1),
                fmt_num(c.steps, 1),
                c.stops.join(", "),
            ]);
        }
        sec.table(t);
        let mut t = Table::new("MSE per training step, mean over runs (px²)", {
            let mut h = vec!["step".to_string()];
            h.extend(s.conditions.iter().map(|c| c.name.clone()));
            h
        });
        let len = s.conditions.iter().map(|c| c.mse_per_step.len()).max().unwrap_or(0);
        for k in 0..len {
            let mut row = vec![k.to_string()];
            for c in &s.conditions {
                row.push(c.mse_per_step.get(k).map_or(String::new(), |m| fmt_num(m.mean, 0)));
            }
            t.push_row(row);
        }
        sec.table(t);
        if !s.tests.is_empty() {
            let mut t = Table::new(
                "Welch's t-test between conditions (best MSE per run)",
                ["a", "b", "n_a", "n_b", "t", "df", "p", "Hedges' g", "note"],
            );
            for p in &s.tests {
                t.push_row([
                    p.a.clone(),
                    p.b.clone(),
                    p.n_a.to_string(),
                    p.n_b.to_string(),
                    fmt_num(p.t, 2),
                    fmt_num(p.df, 1),
                    fmt_p(p.p),
                    fmt_num(p.hedges_g, 2),
                    p.note.clone().unwrap_or_default(),
                ]);
            }
            sec.table(t);
        }
    }

    // thesis vs this run
    let input = find(out, s, ReservoirChoice::Rebasics, Paths::Input);
    let angle = find(out, s, ReservoirChoice::Rebasics, Paths::Angle);
    let both = find(out, s, ReservoirChoice::Rebasics, Paths::Both);
    let esn = find(out, s, ReservoirChoice::Esn, Paths::Both);
    let esn_theta = find(out, s, ReservoirChoice::EsnTheta, Paths::Both);
    let best_of = |c: Option<&ConditionSummary>| {
        c.map_or("not run".to_string(), |c| {
            format!(
                "{} px² ({} cm), best step {}",
                fmt_num(c.best_mse_px2, 0),
                fmt_num(c.best_rmse_cm.mean, 2),
                fmt_num(c.best_step, 1)
            )
        })
    };
    let mut vs = VsTable::new("Thesis (real Affetto) vs this run (simulated arm)")
        .row(
            "noise floor: joint sines replayed against the target",
            v("MSE 70–120 px² (§4.6)"),
            format!("{} px²", fmt_num(s.noise_floor_mse_px2, 0)),
            "",
        )
        .row(
            "MLP alone (step 0)",
            Thesis::FigureOnly,
            format!(
                "{} px²",
                fmt_num(s.conditions.first().map_or(f64::NAN, |c| c.mlp_only_mse_px2), 0)
            ),
            "Fig. 4.10e / 5.5a",
        )
        .row(
            "reBASICS, input path: best MSE",
            v("just below 1901 px² (3.8 cm)"),
            best_of(input),
            "Fig. 5.1",
        )
        .row(
            "reBASICS, angle path: best MSE",
            v("3604 px² (5.22 cm) within 2 steps, then degrades"),
            best_of(angle),
            "Fig. 5.2",
        )
        .row(
            "reBASICS, both paths: best MSE",
            v("1810 px² (3.7 cm) after 13 steps"),
            best_of(both),
            "Fig. 5.3",
        )
        .row(
            "ESN(y_d), both paths: best MSE",
            Thesis::FigureOnly,
            best_of(esn),
            "Fig. 5.4: degrades after step 1",
        )
        .row(
            "ESN([y_d; θ]), both paths",
            v("near doubling of MSE after step 1, discontinued"),
            best_of(esn_theta),
            "§5.1",
        );
    if !s.mlp_only_repeats_mse_px2.is_empty() {
        let m = &s.mlp_only_repeats_mse_px2;
        vs = vs.row(
            "MLP alone repeated with 5 s rests (warm-up)",
            Thesis::FigureOnly,
            format!("first {} px², last {} px²", fmt_num(m[0], 0), fmt_num(m[m.len() - 1], 0)),
            "Fig. 4.10e: lower after the first two",
        );
    }
    for (kind, d) in &s.degree_of_correlation {
        let thesis = match kind.as_str() {
            "rebasics" => v("0.6194 / 0.6201 / 0.6072"),
            "esn" => v("0.9903 / 0.9909 / 0.9847"),
            _ => Thesis::NotInThesis,
        };
        vs = vs.row(
            format!("degree of correlation, {kind} ({} modules, run 0)", d.modules),
            thesis,
            format!("{} (centred {})", fmt_num(d.raw, 4), fmt_num(d.centred, 4)),
            "Table 5.1, eq. 5.1",
        );
    }
    r.section("Thesis vs this run").table(vs.to_table());

    // findings
    let mut findings = Vec::new();
    match (both, esn) {
        (Some(b), Some(e)) => findings.push(format!(
            "reBASICS beats the ESN ensemble (both paths): {} — reBASICS {} px² vs ESN(y_d) {} px².",
            if b.best_mse_px2 < e.best_mse_px2 { "holds" } else { "does not hold" },
            fmt_num(b.best_mse_px2, 0),
            fmt_num(e.best_mse_px2, 0)
        )),
        _ => findings.push("reBASICS vs the ESN ensemble: not measured in this experiment (run `purkinje experiment thesis`).".into()),
    }
    match esn_theta {
        Some(c) => {
            let m0 = c.mse_per_step.first().map_or(f64::NAN, |m| m.mean);
            let m1 = c.mse_per_step.get(1).map_or(f64::NAN, |m| m.mean);
            findings.push(format!(
                "ESN([y_d; θ]) collapses: {} — step 0 {} px², step 1 {} px² (×{}), best step {}.",
                if m1 > m0 && c.best_step < 1.5 { "holds" } else { "does not hold" },
                fmt_num(m0, 0),
                fmt_num(m1, 0),
                fmt_num(m1 / m0, 2),
                fmt_num(c.best_step, 1)
            ));
        }
        None => findings.push("ESN([y_d; θ]) collapse: not measured in this experiment.".into()),
    }
    match angle {
        Some(c) => {
            let last = c.mse_per_step.last().map_or(f64::NAN, |m| m.mean);
            findings.push(format!(
                "The angle path alone improves fast and then degrades: {} — best at step {} ({} px²), last step {} px².",
                if c.best_step <= 2.5 && last > c.best_mse_px2 { "holds" } else { "does not hold" },
                fmt_num(c.best_step, 1),
                fmt_num(c.best_mse_px2, 0),
                fmt_num(last, 0)
            ));
        }
        None => findings.push("The angle path alone: not measured in this experiment.".into()),
    }
    match (both, input) {
        (Some(b), Some(i)) => {
            let ti = i.best_step;
            let tb = steps_to(b, i.best_mse_px2);
            findings.push(format!(
                "Both paths reach the input path's level in fewer steps and end slightly lower: {} — both {} px² (reaches the input path's best {} px² at step {}), input path {} px² at step {}.",
                if b.best_mse_px2 < i.best_mse_px2 && tb.is_some_and(|t| (t as f64) < ti) { "holds" } else { "does not hold" },
                fmt_num(b.best_mse_px2, 0),
                fmt_num(i.best_mse_px2, 0),
                tb.map_or("never".to_string(), |t| t.to_string()),
                fmt_num(i.best_mse_px2, 0),
                fmt_num(ti, 1)
            ));
        }
        _ => findings.push("Both paths vs the input path: not measured in this experiment.".into()),
    }
    let rec = s.conditions.iter().find(|c| c.name == "recommended");
    let th = s.conditions.iter().find(|c| c.name == "thesis");
    if let (Some(rc), Some(tc)) = (rec, th) {
        findings.push(format!(
            "purkinje's recommended condition vs the thesis's: {} px² vs {} px² ({}% of it; MLP alone {} px²).",
            fmt_num(rc.best_mse_px2, 0),
            fmt_num(tc.best_mse_px2, 0),
            fmt_num(100.0 * rc.best_mse_px2 / tc.best_mse_px2, 0),
            fmt_num(tc.mlp_only_mse_px2, 0)
        ));
    }
    r.section("The thesis's findings on the simulated arm").list(findings);
    r
}

/// Draws the figures that the run's data supports into `dir/plots/` and adds them to `r`:
/// MSE per training step (Fig. 5.5a, with the MLP alone repeated), best RMSE per condition
/// (Fig. 5.5b), and the reservoir outputs of each ensemble (Fig. 5.11/5.12). A figure that
/// cannot be drawn (e.g. no finite value) is replaced by a sentence saying why.
pub fn add_figures(r: &mut Report, out: &ExperimentOutput, dir: &Path) {
    let curves: Vec<ConditionCurves> = out
        .config
        .conditions
        .iter()
        .map(|c| ConditionCurves {
            name: c.name.clone(),
            mse_per_step: out
                .runs
                .iter()
                .filter(|r| r.condition == c.name)
                .map(|r| r.mse_px2.clone())
                .collect(),
        })
        .collect();
    let repeats = &out.shared.info.mlp_only_repeats_mse_px2;
    let mut figures = vec![
        ("MSE per training step", figures::mse_per_step(dir, &curves, Some(repeats))),
        ("best RMSE", figures::best_rmse(dir, &curves)),
    ];
    for (kind, features) in &out.features {
        let title = format!("{} outputs (first 80 modules)", kind.label());
        let file = format!("reservoir-{}", kind.label());
        figures.push((
            "reservoir outputs",
            figures::reservoir_outputs(dir, &file, &title, features, 80),
        ));
    }
    let sec = r.section("Figures");
    for (what, fig) in figures {
        match fig {
            Ok(f) => {
                sec.figure(f);
            }
            Err(e) => {
                sec.paragraph(format!("The {what} figure could not be drawn: {e}."));
            }
        }
    }
}

/// Builds and writes `report.md` and `report.html` (with their figures) into `dir`.
pub fn write_report(out: &ExperimentOutput, s: &Summary, dir: &Path) -> Result<(), ReportError> {
    let mut r = build_report(out, s);
    add_figures(&mut r, out, dir);
    r.write(dir).map(|_| ())
}
