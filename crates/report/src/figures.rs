//! The thesis's figures from plain run data, one function each, ready for a [`Report`].
//!
//! Each function draws one figure into `<dir>/plots/<file>.png|.svg` and returns a
//! [`Figure`] whose paths are relative to `dir` (the report's folder), or the [`PlotError`]
//! (e.g. `NoData` when a condition produced no finite number — a report can then say so
//! instead of showing a figure).
//!
//! | function | thesis figure |
//! |---|---|
//! | [`mse_per_step`] | Fig. 5.5a (with the MLP alone repeated, Fig. 4.10e) |
//! | [`best_rmse`] | Fig. 5.5b |
//! | [`trajectory_vs_target`] | Fig. 3.3/3.4 (error lines), 4.10a |
//! | [`loops`] | Fig. 5.6 (the five loops of the best step) |
//! | [`loop_mean_std`] | Fig. 4.10b/c, 5.7 (mean ± std per point over loops) |
//! | [`commanded_angles`] | Fig. 5.20 |
//! | [`mafd_per_joint`] | Fig. 5.18 |
//! | [`reservoir_outputs`] | Fig. 5.11/5.12 |
//! | [`spectrum`], [`spectrum_bands`] | Fig. 5.14/5.15 |
//! | [`versus_rate`] | not in the thesis: best MSE / best step per Adam rate |
//! | [`across_change`] | not in the thesis: MSE per step before and after the arm changes |
//!
//! [`Report`]: crate::doc::Report

use std::path::Path;

use purkinje_analysis::metrics::{MeanStd, per_loop_stats};
use purkinje_core::{JOINT_NAMES, Joints, Matrix, N_JOINTS, Pixel};

use crate::doc::Figure;
use crate::plot::{
    self, BandSeries, BarGroup, BarPlot, Lane, LinePlot, PlotError, PlotSize, SpectrumPlot,
    SpreadCircles, TraceLayout, TracesPlot, Track, TrajectoryPlot,
};
use crate::thesis::ConditionCurves;

/// A file-name-safe form of `name` (lower-case ASCII letters, digits and `-`).
pub fn slug(name: &str) -> String {
    let mut s = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    let s = s.trim_matches('-').to_string();
    if s.is_empty() { "figure".into() } else { s }
}

fn base(dir: &Path, file: &str) -> std::path::PathBuf {
    dir.join("plots").join(slug(file))
}

/// MSE per training step per condition, mean ± std over runs (runs that stopped early count
/// at the steps they reached), with the MLP alone repeated as a dashed line when given.
pub fn mse_per_step(
    dir: &Path,
    conditions: &[ConditionCurves],
    mlp_only_repeats_px2: Option<&[f64]>,
) -> Result<Figure, PlotError> {
    let mut series: Vec<BandSeries> = conditions
        .iter()
        .map(|c| BandSeries::from_mean_std(&c.name, &MeanStd::per_index(&c.mse_per_step)))
        .collect();
    if let Some(m) = mlp_only_repeats_px2.filter(|m| !m.is_empty()) {
        series.push(BandSeries {
            name: "MLP alone, repeated".into(),
            mean: m.to_vec(),
            dashed: true,
            ..Default::default()
        });
    }
    let p = LinePlot {
        title: "MSE per training step (mean ± std over runs)".into(),
        x_label: "training step (0 = MLP alone)".into(),
        y_label: "MSE (px²)".into(),
        series,
        y_from_zero: true,
        markers: true,
    };
    let files = plot::line_bands(&p, &base(dir, "mse_per_step"), PlotSize::default())?;
    Ok(Figure::from_plot(
        &files,
        dir,
        "MSE per training step, mean ± std over runs (thesis Fig. 5.5a); dashed: the MLP alone \
         repeated with rests",
    ))
}

/// One condition's MSE curves around a change of the robot ([`across_change`]): per run, the
/// steps before the change and those after it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChangeCurves {
    /// Legend name.
    pub name: String,
    /// Per run: the MSE of every step before the change, px².
    pub before: Vec<Vec<f64>>,
    /// Per run: the MSE of every movement after it (the first before any training on it), px².
    pub after: Vec<Vec<f64>>,
    /// Draw dashed (a baseline).
    pub dashed: bool,
}

/// MSE per step across a change of the robot, mean ± std over runs, aligned at the change
/// (x = steps after it; the last `shown_before` steps before it at negative x), the change
/// marked by a vertical dashed line at x = −0.5.
pub fn across_change(
    dir: &Path,
    file: &str,
    title: &str,
    curves: &[ChangeCurves],
    shown_before: usize,
) -> Result<Figure, PlotError> {
    let mut series = Vec::new();
    let mut top = 0.0_f64;
    for c in curves {
        // before: right-aligned so that the last step before the change is x = −1
        let mut xs = Vec::new();
        let mut stats = Vec::new();
        for back in (1..=shown_before).rev() {
            let v: Vec<f64> =
                c.before.iter().filter_map(|r| r.len().checked_sub(back).map(|i| r[i])).collect();
            if !v.is_empty() {
                xs.push(-(back as f64));
                stats.push(MeanStd::of(&v));
            }
        }
        let after = MeanStd::per_index(&c.after);
        xs.extend((0..after.len()).map(|i| i as f64));
        stats.extend(after);
        top = stats
            .iter()
            .map(|m| m.mean + m.std.max(0.0))
            .filter(|v| v.is_finite())
            .fold(top, f64::max);
        series.push(BandSeries {
            name: c.name.clone(),
            x: xs,
            mean: stats.iter().map(|m| m.mean).collect(),
            std: stats.iter().map(|m| m.std).collect(),
            dashed: c.dashed,
        });
    }
    series.push(BandSeries {
        name: "change".into(),
        x: vec![-0.5, -0.5],
        mean: vec![0.0, top.max(1.0)],
        std: Vec::new(),
        dashed: true,
    });
    let p = LinePlot {
        title: title.into(),
        x_label: "training step after the change (negative: before it)".into(),
        y_label: "MSE (px²)".into(),
        series,
        y_from_zero: true,
        markers: true,
    };
    let files = plot::line_bands(&p, &base(dir, file), PlotSize::default())?;
    Ok(Figure::from_plot(
        &files,
        dir,
        format!("{title}: MSE per step, mean ± std over runs, aligned at the change (dashed line)"),
    ))
}

/// One condition's values at each Adam rate ([`versus_rate`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RateSeries {
    /// Condition name (legend).
    pub name: String,
    /// Adam rates (> 0).
    pub rates: Vec<f64>,
    /// The value at each rate (e.g. mean best MSE over runs); NaN: not run.
    pub values: Vec<f64>,
    /// Its ±band (e.g. std over runs); empty or NaN: none.
    pub std: Vec<f64>,
    /// Dashed line (e.g. a baseline such as the MLP alone).
    pub dashed: bool,
}

/// A quantity per condition against the Adam rate on a log axis (x = log₁₀ rate): the
/// `thesis-sensitivity` figures (best MSE vs rate, best step vs rate).
pub fn versus_rate(
    dir: &Path,
    file: &str,
    title: &str,
    y_label: &str,
    series: &[RateSeries],
) -> Result<Figure, PlotError> {
    let p = LinePlot {
        title: title.into(),
        x_label: "log₁₀ Adam learning rate".into(),
        y_label: y_label.into(),
        series: series
            .iter()
            .map(|s| BandSeries {
                name: s.name.clone(),
                x: s.rates.iter().map(|r| r.log10()).collect(),
                mean: s.values.clone(),
                std: s.std.clone(),
                dashed: s.dashed,
            })
            .collect(),
        y_from_zero: true,
        markers: true,
    };
    let files = plot::line_bands(&p, &base(dir, file), PlotSize::default())?;
    Ok(Figure::from_plot(&files, dir, format!("{title} (x: log₁₀ of the Adam rate)")))
}

/// Best RMSE per run (√ of the run's lowest MSE), mean ± std over runs per condition, in px.
pub fn best_rmse(dir: &Path, conditions: &[ConditionCurves]) -> Result<Figure, PlotError> {
    let stats: Vec<MeanStd> = conditions
        .iter()
        .map(|c| MeanStd::of(&c.best_per_run().iter().map(|m| m.sqrt()).collect::<Vec<_>>()))
        .collect();
    let p = BarPlot {
        title: "Best RMSE per condition (mean ± std over runs)".into(),
        y_label: "best RMSE (px; 1 px ≈ 0.087 cm)".into(),
        categories: conditions.iter().map(|c| c.name.clone()).collect(),
        groups: vec![BarGroup {
            name: String::new(),
            values: stats.iter().map(|m| m.mean).collect(),
            errors: stats.iter().map(|m| m.std).collect(),
        }],
        value_labels: true,
    };
    let files = plot::bars(&p, &base(dir, "best_rmse"), PlotSize::default())?;
    let ns: Vec<String> = stats.iter().map(|m| m.n.to_string()).collect();
    Ok(Figure::from_plot(
        &files,
        dir,
        format!(
            "Best RMSE per condition, mean ± std over runs (n = {}; thesis Fig. 5.5b)",
            ns.join(", ")
        ),
    ))
}

/// One movement against the target, with error lines between corresponding points.
pub fn trajectory_vs_target(
    dir: &Path,
    file: &str,
    title: &str,
    target: &[Pixel],
    actual: &[Pixel],
) -> Result<Figure, PlotError> {
    let p = TrajectoryPlot {
        title: title.into(),
        target: target.to_vec(),
        tracks: vec![Track { name: "achieved".into(), points: actual.to_vec(), error_lines: true }],
        spread: None,
        markers: true,
    };
    let files = plot::trajectory(&p, &base(dir, file), PlotSize::new(900, 700))?;
    Ok(Figure::from_plot(
        &files,
        dir,
        format!("{title}: achieved (blue) vs target (dashed), error lines join the same tick"),
    ))
}

fn split_loops(movement: &[Pixel], loop_len: usize) -> Result<usize, PlotError> {
    if loop_len == 0 || movement.is_empty() || !movement.len().is_multiple_of(loop_len) {
        return Err(PlotError::Length {
            plot: "loops",
            what: format!("movement (loops of {loop_len})"),
            found: movement.len(),
            expected: (movement.len() / loop_len.max(1)).max(1) * loop_len.max(1),
        });
    }
    Ok(movement.len() / loop_len)
}

/// The loops of one movement (e.g. the best training step), one colour each, against one
/// loop of the target.
pub fn loops(
    dir: &Path,
    file: &str,
    title: &str,
    target_loop: &[Pixel],
    movement: &[Pixel],
    loop_len: usize,
) -> Result<Figure, PlotError> {
    let k = split_loops(movement, loop_len)?;
    let tracks = (0..k)
        .map(|i| Track {
            name: format!("loop {}", i + 1),
            points: movement[i * loop_len..(i + 1) * loop_len].to_vec(),
            error_lines: false,
        })
        .collect();
    let p = TrajectoryPlot {
        title: title.into(),
        target: target_loop.to_vec(),
        tracks,
        spread: None,
        markers: false,
    };
    let files = plot::trajectory(&p, &base(dir, file), PlotSize::new(900, 700))?;
    Ok(Figure::from_plot(&files, dir, format!("{title}: the {k} loops against the target")))
}

/// Mean ± std per point over the loops of one movement, as circles, against the target loop;
/// optionally excluding the first loop (it starts from rest, Fig. 4.10c).
pub fn loop_mean_std(
    dir: &Path,
    file: &str,
    title: &str,
    target_loop: &[Pixel],
    movement: &[Pixel],
    loop_len: usize,
    exclude_first: bool,
) -> Result<Figure, PlotError> {
    split_loops(movement, loop_len)?;
    let stats = per_loop_stats(movement, loop_len, exclude_first)?;
    let label = if exclude_first {
        format!("mean ± std, loops 2–{}", stats.loops + 1)
    } else {
        format!("mean ± std, {} loops", stats.loops)
    };
    let p = TrajectoryPlot {
        title: title.into(),
        target: target_loop.to_vec(),
        tracks: vec![Track {
            name: "loop mean".into(),
            points: stats.mean.clone(),
            error_lines: true,
        }],
        spread: Some(SpreadCircles {
            name: label.clone(),
            mean: stats.mean,
            radius_px: stats.radius_px,
        }),
        markers: false,
    };
    let files = plot::trajectory(&p, &base(dir, file), PlotSize::new(900, 700))?;
    Ok(Figure::from_plot(
        &files,
        dir,
        format!("{title}: {label} per point (circle radius = √(σx² + σy²))"),
    ))
}

/// Commanded joint angles over the movement, one panel per joint, one line per series (e.g.
/// the MLP alone, a condition with and without its angle correction).
pub fn commanded_angles(
    dir: &Path,
    file: &str,
    title: &str,
    series: &[(String, Vec<Joints>)],
) -> Result<Figure, PlotError> {
    let lanes = (0..N_JOINTS)
        .map(|j| Lane {
            name: JOINT_NAMES[j].to_string(),
            series: series
                .iter()
                .map(|(name, a)| (name.clone(), a.iter().map(|q| q.0[j]).collect()))
                .collect(),
        })
        .collect();
    let p = TracesPlot {
        title: title.into(),
        x_label: "tick (30 Hz)".into(),
        y_label: "command (%)".into(),
        lanes,
        ..Default::default()
    };
    let files = plot::traces(&p, &base(dir, file), PlotSize::new(1000, 850))?;
    Ok(Figure::from_plot(&files, dir, format!("{title} (thesis Fig. 5.20)")))
}

/// MAFD per joint per condition (eq. 5.2), mean ± std over runs: `per_run[r][j]` is run r's
/// MAFD of joint j in % per tick.
pub fn mafd_per_joint(
    dir: &Path,
    file: &str,
    title: &str,
    conditions: &[(String, Vec<[f64; N_JOINTS]>)],
) -> Result<Figure, PlotError> {
    let groups = conditions
        .iter()
        .map(|(name, runs)| {
            let per_joint: Vec<MeanStd> = (0..N_JOINTS)
                .map(|j| MeanStd::of(&runs.iter().map(|r| r[j]).collect::<Vec<_>>()))
                .collect();
            BarGroup {
                name: name.clone(),
                values: per_joint.iter().map(|m| m.mean).collect(),
                errors: per_joint.iter().map(|m| m.std).collect(),
            }
        })
        .collect();
    let p = BarPlot {
        title: title.into(),
        y_label: "MAFD (% per tick)".into(),
        categories: JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
        groups,
        value_labels: false,
    };
    let files = plot::bars(&p, &base(dir, file), PlotSize::default())?;
    Ok(Figure::from_plot(
        &files,
        dir,
        format!(
            "{title}: mean absolute first-order difference per joint, mean ± std over runs (thesis Fig. 5.18)"
        ),
    ))
}

/// Reservoir outputs over the movement (T × M features), the first `max_modules` columns as
/// stacked lanes, each scaled to its own range.
pub fn reservoir_outputs(
    dir: &Path,
    file: &str,
    title: &str,
    features: &Matrix,
    max_modules: usize,
) -> Result<Figure, PlotError> {
    if features.data.len() != features.rows * features.cols {
        return Err(PlotError::Length {
            plot: "reservoir outputs",
            what: "features data".into(),
            found: features.data.len(),
            expected: features.rows * features.cols,
        });
    }
    let shown = features.cols.min(max_modules);
    let lanes = (0..shown)
        .map(|m| Lane { name: format!("{m}"), series: vec![(String::new(), features.col(m))] })
        .collect();
    let p = TracesPlot {
        title: title.into(),
        x_label: "tick (30 Hz)".into(),
        lanes,
        layout: TraceLayout::Stacked,
        ..Default::default()
    };
    let height = (300 + 14 * shown as u32).clamp(500, 1600);
    let files = plot::traces(&p, &base(dir, file), PlotSize::new(1000, height))?;
    Ok(Figure::from_plot(
        &files,
        dir,
        format!(
            "{title}: {shown} of {} outputs, each scaled to its range (thesis Fig. 5.11/5.12)",
            features.cols
        ),
    ))
}

/// FFT magnitude per frequency split by phase-bin share (the data as plain arrays, see
/// [`SpectrumPlot`]).
pub fn spectrum(dir: &Path, file: &str, plot_spec: &SpectrumPlot) -> Result<Figure, PlotError> {
    let files = plot::spectrum_bars(plot_spec, &base(dir, file), PlotSize::default())?;
    Ok(Figure::from_plot(
        &files,
        dir,
        format!(
            "{}: magnitude per frequency summed over modules, coloured by phase-bin share \
             (thesis Fig. 5.14/5.15)",
            plot_spec.title
        ),
    ))
}

/// The Fig. 5.14/5.15 bars from a band summary given as plain arrays (the shape of
/// `purkinje_analysis::spectrum::SpectrumSummary`): `band_edges_hz` (bands + 1 edges; each bar
/// is labelled with its band's lower edge), the cumulative magnitude per band, and per band the
/// share of phases in each of K equal phase bins starting at −180°.
pub fn spectrum_bands<R: AsRef<[f64]>>(
    dir: &Path,
    file: &str,
    title: &str,
    band_edges_hz: &[f64],
    cumulative_magnitude: &[f64],
    phase_share: &[R],
) -> Result<Figure, PlotError> {
    let bands = cumulative_magnitude.len();
    if band_edges_hz.len() != bands + 1 {
        return Err(PlotError::Length {
            plot: "spectrum plot",
            what: "band edges".into(),
            found: band_edges_hz.len(),
            expected: bands + 1,
        });
    }
    let share = Matrix::from_rows(phase_share).ok_or_else(|| PlotError::Length {
        plot: "spectrum plot",
        what: "phase-share rows (unequal lengths)".into(),
        found: phase_share.iter().map(|r| r.as_ref().len()).min().unwrap_or(0),
        expected: phase_share.iter().map(|r| r.as_ref().len()).max().unwrap_or(0),
    })?;
    let k = share.cols.max(1);
    let width = 360.0 / k as f64;
    let phase_bins = (0..share.cols)
        .map(|b| {
            let lo = -180.0 + b as f64 * width;
            format!("{lo:.0}° … {:.0}°", lo + width)
        })
        .collect();
    let spec = SpectrumPlot {
        title: title.into(),
        y_label: "cumulative magnitude".into(),
        frequencies_hz: band_edges_hz[..bands].to_vec(),
        magnitude: cumulative_magnitude.to_vec(),
        phase_share: share,
        phase_bins,
    };
    spectrum(dir, file, &spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_file_safe() {
        assert_eq!(slug("reBASICS, both paths (κ = 1)"), "rebasics-both-paths-1");
        assert_eq!(slug("///"), "figure");
        assert_eq!(slug("mse_per_step"), "mse-per-step");
    }
}
