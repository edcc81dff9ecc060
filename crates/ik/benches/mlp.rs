//! MLP hot paths: one forward pass of 2 → 10 → 4, and training on 2000 samples for 200 epochs.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use purkinje_core::Matrix;
use purkinje_core::seed::rng;
use purkinje_ik::{Mlp, MlpConfig, Normalizer, train};
use rand::RngExt as _;

fn data(n: usize) -> (Matrix, Matrix) {
    let mut r = rng(1);
    let mut xs = Vec::with_capacity(n * 2);
    let mut ys = Vec::with_capacity(n * 4);
    for _ in 0..n {
        let (x, y): (f64, f64) = (r.random_range(150.0..450.0), r.random_range(100.0..400.0));
        xs.extend([x, y]);
        ys.extend([x / 5.0, y / 5.0, (x / 100.0).sin() * 40.0 + 50.0, 50.0]);
    }
    (Matrix::from_vec(n, 2, xs).expect("shape"), Matrix::from_vec(n, 4, ys).expect("shape"))
}

fn forward(c: &mut Criterion) {
    let mlp = Mlp::init(
        &MlpConfig::default(),
        Normalizer { mean: vec![300.0, 250.0], std: vec![80.0, 80.0] },
        Normalizer { mean: vec![50.0; 4], std: vec![26.0; 4] },
        &mut rng(2),
    );
    let mut out = [0.0; 4];
    c.bench_function("mlp_forward_2x10x4_predict_into", |b| {
        b.iter(|| mlp.predict_into(black_box(&[310.0, 240.0]), &mut out))
    });
    c.bench_function("mlp_forward_2x10x4_predict", |b| {
        b.iter(|| mlp.predict(black_box(&[310.0, 240.0])))
    });
}

fn training(c: &mut Criterion) {
    let (x, y) = data(2000);
    // patience 0: all 200 epochs run (the thesis's budget, worst case for early stopping)
    let config = MlpConfig { patience: 0, ..MlpConfig::default() };
    let mut g = c.benchmark_group("mlp_train");
    g.sample_size(10);
    g.bench_function("2000_samples_200_epochs_2x10x4", |b| b.iter(|| train(&config, &x, &y, 3)));
    g.finish();
}

criterion_group!(benches, forward, training);
criterion_main!(benches);
