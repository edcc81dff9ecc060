//! Draws every plot kind from synthetic data and a report that shows them:
//! `cargo run -p purkinje-report --example gallery -- OUT_DIR` (default `gallery/`).
//! The data are made up (sines and circles) — this shows the figures, not results.

use std::path::PathBuf;

use purkinje_analysis::metrics::{MeanStd, per_loop_stats};
use purkinje_core::{Matrix, Pixel};
use purkinje_report::doc::{Figure, Report, Thesis, VsTable};
use purkinje_report::plot::{
    self, BandSeries, BarGroup, BarPlot, Lane, LinePlot, PlotSize, SpectrumPlot, SpreadCircles,
    TraceLayout, TracesPlot, Track, TrajectoryPlot,
};

fn figure8(n: usize, wobble: f64, phase: f64) -> Vec<Pixel> {
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            Pixel::new(
                320.0 + 120.0 * a.sin() + wobble * (7.0 * a + phase).sin(),
                260.0 + 60.0 * (2.0 * a).sin() + wobble * (5.0 * a + phase).cos(),
            )
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "gallery".into()));
    let plots = out.join("plots");
    let size = PlotSize::default();
    let mut report = Report::new("purkinje-report gallery (synthetic data)");

    // 1. MSE per training step, mean ± std over 3 runs, with the MLP alone
    let runs: Vec<Vec<f64>> = (0..3)
        .map(|r| {
            (0..12)
                .map(|s| {
                    2500.0 * (-(s as f64) / 4.0).exp() + 900.0 + 40.0 * (r as f64 + s as f64).sin()
                })
                .collect()
        })
        .collect();
    let mut mlp = BandSeries::from_mean_std("MLP only", &MeanStd::per_index(&[vec![3400.0; 12]]));
    mlp.dashed = true;
    let lines = plot::line_bands(
        &LinePlot {
            title: "MSE per training step".into(),
            x_label: "training step".into(),
            y_label: "MSE (px²)".into(),
            series: vec![
                BandSeries::from_mean_std("reBASICS, both paths", &MeanStd::per_index(&runs)),
                mlp,
            ],
            y_from_zero: true,
            markers: true,
        },
        &plots.join("mse_per_step"),
        size,
    )?;

    // 2. bars
    let bars = plot::bars(
        &BarPlot {
            title: "MAFD of the commanded angles".into(),
            y_label: "MAFD (% per tick)".into(),
            categories: ["J1", "J2", "J3", "J4"].map(String::from).to_vec(),
            groups: vec![
                BarGroup {
                    name: "MLP feedback".into(),
                    values: vec![0.4, 0.6, 0.3, 0.8],
                    errors: vec![0.03, 0.05, 0.02, 0.06],
                },
                BarGroup {
                    name: "Angle feedback".into(),
                    values: vec![1.1, 1.6, 0.7, 2.0],
                    errors: vec![0.1, 0.2, 0.05, 0.1],
                },
            ],
            value_labels: true,
        },
        &plots.join("mafd"),
        size,
    )?;

    // 3. trajectories: five loops, target, error lines on loop 1, mean ± std circles
    let target = figure8(120, 0.0, 0.0);
    let movement: Vec<Pixel> =
        (0..5).flat_map(|k| figure8(120, 6.0 + k as f64, k as f64)).collect();
    let stats = per_loop_stats(&movement, 120, true)?;
    let tracks = (0..5)
        .map(|k| Track {
            name: format!("loop {}", k + 1),
            points: movement[k * 120..(k + 1) * 120].to_vec(),
            error_lines: k == 0,
        })
        .collect();
    let traj = plot::trajectory(
        &TrajectoryPlot {
            title: "Five loops against the target".into(),
            target,
            tracks,
            spread: Some(SpreadCircles {
                name: "mean ± std (loops 2–5)".into(),
                mean: stats.mean,
                radius_px: stats.radius_px,
            }),
            markers: false,
        },
        &plots.join("loops"),
        size,
    )?;

    // 4. traces, both layouts
    let lanes = (0..4)
        .map(|j| Lane {
            name: format!("J{}", j + 1),
            series: vec![
                (
                    "MLP only".into(),
                    (0..600).map(|t| 50.0 + 20.0 * (t as f64 / 19.0 + j as f64).sin()).collect(),
                ),
                (
                    "angle path".into(),
                    (0..600)
                        .map(|t| 50.0 + 30.0 * (t as f64 / 19.0 + j as f64 + 0.2).sin())
                        .collect(),
                ),
            ],
        })
        .collect();
    let angles = plot::traces(
        &TracesPlot {
            title: "Commanded angles".into(),
            y_label: "%".into(),
            lanes,
            ..Default::default()
        },
        &plots.join("angles"),
        PlotSize::new(1000, 800),
    )?;
    let modules = (0..20)
        .map(|m| Lane {
            name: format!("module {m}"),
            series: vec![(
                String::new(),
                (0..600).map(|t| (t as f64 * (0.02 + 0.003 * m as f64)).sin().tanh()).collect(),
            )],
        })
        .collect();
    let stacked = plot::traces(
        &TracesPlot {
            title: "Reservoir outputs".into(),
            x_label: "time (s)".into(),
            x_step: 1.0 / 30.0,
            lanes: modules,
            layout: TraceLayout::Stacked,
            ..Default::default()
        },
        &plots.join("reservoir_outputs"),
        PlotSize::new(1000, 800),
    )?;

    // 5. spectrum
    let n = 30;
    let rows: Vec<Vec<f64>> =
        (0..n).map(|f| (0..4).map(|b| 1.0 + ((f * 3 + b) % 5) as f64).collect()).collect();
    let spectrum = plot::spectrum_bars(
        &SpectrumPlot {
            title: "FFT magnitude by phase".into(),
            y_label: "cumulative magnitude".into(),
            frequencies_hz: (0..n).map(|f| f as f64 * 30.0 / 600.0).collect(),
            magnitude: (0..n)
                .map(|f| if f % 6 == 0 { 80.0 } else { 10.0 / (1.0 + f as f64) })
                .collect(),
            phase_share: Matrix::from_rows(&rows).ok_or("rows")?,
            phase_bins: ["−π … −π/2", "−π/2 … 0", "0 … π/2", "π/2 … π"].map(String::from).to_vec(),
        },
        &plots.join("spectrum"),
        size,
    )?;

    // the same data through the `figures` layer (paths relative to the report's folder)
    let target_loop = figure8(120, 0.0, 0.0);
    let mean_std = purkinje_report::figures::loop_mean_std(
        &out,
        "loop_mean_std",
        "Loops 2–5",
        &target_loop,
        &movement,
        120,
        true,
    )?;
    report.section("Via the figures layer").figure(mean_std);

    let s = report.section("Figures");
    for (files, cap) in [
        (&lines, "MSE per training step (mean ± std over runs)"),
        (&bars, "MAFD per joint"),
        (&traj, "Trajectories"),
        (&angles, "Commanded angles"),
        (&stacked, "Reservoir outputs"),
        (&spectrum, "FFT / phase"),
    ] {
        s.figure(Figure::from_plot(files, &out, cap));
    }
    report.section("Thesis vs this run").table(
        VsTable::new("Example")
            .row(
                "best MSE, reBASICS both",
                Thesis::Value("1810 px²".into()),
                "— (synthetic)",
                "§5.1",
            )
            .row("MSE per step", Thesis::FigureOnly, "see figure", "Fig. 5.5a")
            .to_table(),
    );
    let files = report.write(&out)?;
    println!("{}\n{}", files.markdown.display(), files.html.display());
    Ok(())
}
