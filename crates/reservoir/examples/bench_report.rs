//! Wall-clock timings of the same hot paths as `benches/reservoir.rs`, in one quick run (for
//! BENCHMARKS.md when a full criterion build does not fit): per reBASICS candidate (build,
//! eigenvalues, run), 1000-neuron module build/run, a streaming-read bandwidth probe, and the
//! full ensembles when asked (`-- full`).
//!
//!     cargo run --release -p purkinje-reservoir --example bench_report [-- full]

use std::hint::black_box;
use std::time::Instant;

use purkinje_core::seed::rng;
use purkinje_reservoir::eigen::{eigenvalues_faer, eigenvalues_hqr};
use purkinje_reservoir::module::EsnModule;
use purkinje_reservoir::rebasics::{candidate_seed, thesis_candidate};
use purkinje_reservoir::{EsnEnsemble, EsnEnsembleConfig, Rebasics, RebasicsConfig};
use rand::RngExt as _;

fn random(n: usize, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n * n).map(|_| r.random::<f64>() - 0.5).collect()
}

fn per<T>(reps: usize, mut f: impl FnMut(usize) -> T) -> f64 {
    let t = Instant::now();
    for i in 0..reps {
        black_box(f(i));
    }
    t.elapsed().as_secs_f64() / reps as f64
}

fn main() {
    let full = std::env::args().any(|a| a == "full");
    let mats: Vec<Vec<f64>> = (0..50).map(|s| random(100, s)).collect();
    let hqr = per(200, |i| eigenvalues_hqr(100, &mats[i % 50]));
    let faer = per(200, |i| eigenvalues_faer(100, &mats[i % 50]));
    println!("eig 100: hqr {:.3} ms, faer {:.3} ms", hqr * 1e3, faer * 1e3);

    let cfg = RebasicsConfig::default();
    let n_c = 400;
    let build = per(n_c, |a| {
        EsnModule::draw(&mut rng(candidate_seed(0, "rebasics", 0, a as u32)), 100, 1, 1.0, 1.2, 0.5)
    });
    let mut accepted = 0;
    let mut settled = 0;
    let total = per(n_c, |a| {
        let c = thesis_candidate(&cfg, &mut rng(candidate_seed(0, "rebasics", 0, a as u32)))
            .expect("candidate");
        accepted += usize::from(c.accepted);
        settled += usize::from(c.settled_at.is_some());
    });
    println!(
        "rebasics candidate: build {:.3} ms, build+run {:.3} ms (run {:.3} ms); accepted {accepted}/{n_c}, settled early {settled}",
        build * 1e3,
        total * 1e3,
        (total - build) * 1e3
    );
    for tol in [1e-12, 1e-9] {
        let fast_cfg = RebasicsConfig { settle_tolerance: tol, ..cfg.clone() };
        let (mut same, mut settled_fast, mut settle_step) = (0, 0, 0);
        let t_fast = per(n_c, |a| {
            let seed = candidate_seed(0, "rebasics", 0, a as u32);
            let c = thesis_candidate(&fast_cfg, &mut rng(seed)).expect("candidate");
            settled_fast += usize::from(c.settled_at.is_some());
            settle_step += c.settled_at.unwrap_or(708);
            c.accepted
        });
        for a in 0..n_c {
            let seed = candidate_seed(0, "rebasics", 0, a as u32);
            let exact = thesis_candidate(&cfg, &mut rng(seed)).expect("candidate");
            let fast = thesis_candidate(&fast_cfg, &mut rng(seed)).expect("candidate");
            same += usize::from(exact.accepted == fast.accepted);
        }
        println!(
            "settle_tolerance {tol:e}: build+run {:.3} ms, settled {settled_fast}/{n_c} (mean step {}), same decision {same}/{n_c}",
            t_fast * 1e3,
            settle_step / n_c
        );
    }
    let m = EsnModule::draw(&mut rng(5), 100, 1, 1.0, 1.2, 0.5).expect("module");
    let run100 = per(300, |_| m.run_readout(708, |t| vec![if t < 26 { 5.0 } else { 0.0 }]));
    println!("run 100 x 708 steps (no early stop): {:.3} ms", run100 * 1e3);

    let e_faer = per(2, |i| eigenvalues_faer(1000, &random(1000, i as u64)));
    println!("eig 1000 faer (incl. drawing): {:.3} s", e_faer);
    let b1000 = per(2, |i| EsnModule::draw(&mut rng(i as u64), 1000, 2, 1.0, 0.9, 0.5));
    let m = EsnModule::draw(&mut rng(7), 1000, 2, 1.0, 0.9, 0.5).expect("module");
    let r1000 = per(3, |_| {
        m.run_readout(
            608,
            |t| if t < 8 { vec![0.0, 0.0] } else { vec![(t as f64 / 30.0).sin(), 0.5] },
        )
    });
    let stream = per(3, |_| {
        let mut acc = [0.0f64; 8];
        for _ in 0..608 {
            for ch in black_box(&m.w_t).chunks_exact(8) {
                for k in 0..8 {
                    acc[k] += ch[k];
                }
            }
        }
        acc.iter().sum::<f64>()
    });
    println!(
        "esn 1000: build {:.3} s, run 608 steps {:.3} s, stream 608 x 8 MB {:.3} s ({:.1} GB/s)",
        b1000,
        r1000,
        stream,
        608.0 * 8e6 / stream / 1e9
    );
    if full {
        let t = Instant::now();
        let r = Rebasics::build(&RebasicsConfig::default(), 0).expect("rebasics");
        println!(
            "full reBASICS 800 x 100: {:.1} s, {} candidates redrawn",
            t.elapsed().as_secs_f64(),
            r.resampled()
        );
        let t = Instant::now();
        let e = EsnEnsemble::build(&EsnEnsembleConfig::default(), 0).expect("esn");
        let b = t.elapsed().as_secs_f64();
        let input = purkinje_core::Matrix::zeros(600, 2);
        let t = Instant::now();
        let _ = e.features(&input).expect("features");
        println!("full ESN 80 x 1000: build {b:.1} s, features {:.1} s", t.elapsed().as_secs_f64());
    }
}
