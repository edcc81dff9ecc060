//! Time to draw and write the report's figures (PNG + SVG), which the main job pays once per
//! report: a 600-tick trajectory with error lines, and an MSE-per-step plot.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use purkinje_core::Pixel;
use purkinje_report::plot::{self, BandSeries, LinePlot, PlotSize, Track, TrajectoryPlot};

fn circle(n: usize, r: f64) -> Vec<Pixel> {
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU * 5.0;
            Pixel::new(320.0 + r * a.cos(), 240.0 + r * a.sin())
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tempdir");
    let traj = TrajectoryPlot {
        title: "600 ticks".into(),
        target: circle(600, 80.0),
        tracks: vec![Track {
            name: "achieved".into(),
            points: circle(600, 75.0),
            error_lines: true,
        }],
        spread: None,
        markers: true,
    };
    c.bench_function("trajectory_600_png_svg_900x700", |b| {
        b.iter(|| {
            plot::trajectory(black_box(&traj), &dir.path().join("t"), PlotSize::new(900, 700))
        })
    });
    let lines = LinePlot {
        series: (0..6)
            .map(|k| BandSeries {
                name: format!("condition {k}"),
                mean: (0..30).map(|s| 2500.0 / (1.0 + s as f64 + k as f64)).collect(),
                std: vec![50.0; 30],
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    };
    c.bench_function("mse_lines_6x30_png_svg_1000x600", |b| {
        b.iter(|| plot::line_bands(black_box(&lines), &dir.path().join("l"), PlotSize::default()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
