//! Movement metrics on one 600-tick movement, and Welch's test on 3 vs 3 runs (called once per
//! training step and per report; measured to confirm they are negligible next to a movement).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use purkinje_analysis::metrics::{movement_mse_px2, per_loop_stats};
use purkinje_analysis::stats::welch_t_test;
use purkinje_core::Pixel;

fn bench(c: &mut Criterion) {
    let a: Vec<Pixel> = (0..600).map(|i| Pixel::new(i as f64, (i as f64).sin())).collect();
    let d: Vec<Pixel> = (0..600).map(|i| Pixel::new(i as f64 + 1.0, (i as f64).cos())).collect();
    c.bench_function("movement_mse_600", |b| {
        b.iter(|| movement_mse_px2(black_box(&a), black_box(&d)))
    });
    c.bench_function("per_loop_stats_600_by_120", |b| {
        b.iter(|| per_loop_stats(black_box(&a), 120, true))
    });
    let (x, y) = ([1901.0, 1950.0, 1880.0], [1810.0, 1790.0, 1850.0]);
    c.bench_function("welch_3v3", |b| b.iter(|| welch_t_test(black_box(&x), black_box(&y))));
}

criterion_group!(benches, bench);
criterion_main!(benches);
