//! The readout's ridge solve against faer's: the Gram matrix G = R̃ᵀR̃/T of a 600 × 801
//! feature matrix (reBASICS's 800 modules and a bias) and the Cholesky factor of G + λI with
//! one solve, purkinje's own loops (`readout::Gram`, `readout::Cholesky`) beside faer's
//! matrix product and LLᵀ. Both are computed once per run and condition (G again at every
//! step only for the θ-driven ESN), so the question is whether the own code costs a run
//! anything worth its bits; BENCHMARKS.md has the numbers.

use criterion::{Criterion, criterion_group, criterion_main};
use faer::linalg::solvers::Solve as _;
use faer::{Mat, Side};
use purkinje_control::readout::{Cholesky, Gram};
use purkinje_core::Matrix;

fn features(t: usize, m: usize) -> Matrix {
    let mut f = Matrix::zeros(t, m);
    for i in 0..t {
        for j in 0..m {
            f.set(i, j, ((i * 7 + j * 13) as f64 * 0.01).sin() / (m as f64).sqrt());
        }
    }
    f
}

fn bench(c: &mut Criterion) {
    let (t, m) = (600, 801);
    let r = features(t, m);
    let lambda = 1e-4;
    let mut g = c.benchmark_group("ridge_600x801");
    g.sample_size(10);
    g.bench_function("gram_own", |b| b.iter(|| Gram::new(&r, false)));
    let rf = Mat::<f64>::from_fn(t, m, |i, j| r.get(i, j));
    g.bench_function("gram_faer", |b| {
        b.iter(|| {
            let mut gm = rf.transpose() * &rf;
            gm *= faer::Scale(1.0 / t as f64);
            gm
        })
    });
    let gram = Gram::new(&r, false);
    let mut a = gram.g.clone();
    (0..m).for_each(|i| a[i * m + i] += lambda);
    let rhs: Vec<f64> = (0..m).map(|i| (i as f64 * 0.3).cos()).collect();
    g.bench_function("cholesky_solve_own", |b| {
        b.iter(|| Cholesky::new(&a, m).expect("positive definite").solve(&rhs))
    });
    let af = Mat::<f64>::from_fn(m, m, |i, j| a[i * m + j]);
    let bf = Mat::<f64>::from_fn(m, 1, |i, _| rhs[i]);
    g.bench_function("cholesky_solve_faer", |b| {
        b.iter(|| af.llt(Side::Lower).expect("positive definite").solve(&bf))
    });
    g.finish();
    // the two agree
    let own = Cholesky::new(&a, m).expect("pd").solve(&rhs);
    let fa = af.llt(Side::Lower).expect("pd").solve(&bf);
    let err = (0..m).map(|i| (own[i] - fa[(i, 0)]).abs()).fold(0.0, f64::max);
    let scale = own.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(err <= 1e-8 * scale.max(1.0), "own and faer solves differ by {err}");
}

criterion_group!(benches, bench);
criterion_main!(benches);
