//! Wall-clock timings of the same hot paths as `benches/reservoir.rs`, in one quick run (for
//! BENCHMARKS.md when a full criterion build does not fit, and for the side-by-side runs
//! against the numpy reference, `bench/numpy/side_by_side.sh`): per reBASICS candidate
//! (build, eigenvalues, run; with and without early rejection), 1000-neuron module build
//! (Arnoldi and dense) and run (f64 and f32), a streaming-read bandwidth probe, and the full
//! ensembles when asked (`-- full`). Prints one JSON object.
//!
//!     cargo run --release -p purkinje-reservoir --example bench_report [-- CANDIDATES [full]]

use std::hint::black_box;
use std::time::Instant;

use purkinje_analysis::correlation::degree_of_correlation;
use purkinje_core::seed::rng;
use purkinje_reservoir::eigen::{eigenvalues_dense, eigenvalues_hqr};
use purkinje_reservoir::module::EsnModule;
use purkinje_reservoir::rebasics::{candidate_seed, thesis_candidate};
use purkinje_reservoir::{Dtype, EsnEnsemble, EsnEnsembleConfig, Rebasics, RebasicsConfig};
use rand::RngExt as _;

fn random(n: usize, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n * n).map(|_| r.random::<f64>() - 0.5).collect()
}

/// This thread's CPU time in seconds (Linux: /proc/thread-self/schedstat, ns), NaN elsewhere;
/// on a shared machine it is inflated far less than wall time by waiting for a core.
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

/// Mean wall seconds per call.
fn per<T>(reps: usize, mut f: impl FnMut(usize) -> T) -> f64 {
    per_cpu(reps, &mut f).0
}

fn per_cpu<T>(reps: usize, mut f: impl FnMut(usize) -> T) -> (f64, f64) {
    let (t, c) = (Instant::now(), cpu_s());
    for i in 0..reps {
        black_box(f(i));
    }
    (t.elapsed().as_secs_f64() / reps as f64, (cpu_s() - c) / reps as f64)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let full = args.iter().any(|a| a == "full");
    let n_c: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(400);
    let mats: Vec<Vec<f64>> = (0..50).map(|s| random(100, s)).collect();
    let hqr = per(200, |i| eigenvalues_hqr(100, &mats[i % 50]));

    let cfg = RebasicsConfig::default();
    let full_cfg = RebasicsConfig { early_reject: false, ..cfg.clone() };
    let seed = |a: usize| candidate_seed(0, "rebasics", 0, a as u32);
    let build = per(n_c, |a| EsnModule::draw(&mut rng(seed(a)), 100, 1, 1.0, 1.2, 0.5));
    let mut accepted = 0;
    let (early, early_cpu) = per_cpu(n_c, |a| {
        let c = thesis_candidate(&cfg, &mut rng(seed(a))).expect("candidate");
        accepted += usize::from(c.accepted);
    });
    let (exact, exact_cpu) =
        per_cpu(n_c, |a| thesis_candidate(&full_cfg, &mut rng(seed(a))).map(|c| c.accepted));
    let m = EsnModule::draw(&mut rng(5), 100, 1, 1.0, 1.2, 0.5).expect("module");
    let run100 = per(300, |_| m.run_readout(708, |t| vec![if t < 26 { 5.0 } else { 0.0 }]));

    let (b1000, b1000_cpu) =
        per_cpu(3, |i| EsnModule::draw(&mut rng(i as u64), 1000, 2, 1.0, 0.9, 0.5));
    let faer1000 = per(2, |i| eigenvalues_dense(1000, &random(1000, i as u64)));
    let m = EsnModule::draw(&mut rng(7), 1000, 2, 1.0, 0.9, 0.5).expect("module");
    let drive = |t: usize| if t < 8 { vec![0.0, 0.0] } else { vec![(t as f64 / 30.0).sin(), 0.5] };
    let (r1000, r1000_cpu) = per_cpu(3, |_| m.run_readout(608, drive));
    let m32 = m.clone().into_f32();
    let (r1000_32, r1000_32_cpu) = per_cpu(3, |_| m32.run_readout(608, drive));
    let stream = per(3, |_| {
        let mut acc = [0.0f64; 8];
        for _ in 0..608 {
            for ch in black_box(m.w.as_slice()).chunks_exact(8) {
                for k in 0..8 {
                    acc[k] += ch[k];
                }
            }
        }
        acc.iter().sum::<f64>()
    });
    println!("{{");
    println!("  \"threads\": {},", rayon::current_num_threads());
    println!("  \"eig100_hqr_ms\": {:.4},", hqr * 1e3);
    println!("  \"rebasics_candidates\": {n_c},");
    println!("  \"rebasics_accepted\": {accepted},");
    println!("  \"rebasics_build_ms\": {:.4},", build * 1e3);
    println!("  \"rebasics_candidate_ms\": {:.4},", early * 1e3);
    println!("  \"rebasics_candidate_cpu_ms\": {:.4},", early_cpu * 1e3);
    println!("  \"rebasics_candidate_no_early_reject_ms\": {:.4},", exact * 1e3);
    println!("  \"rebasics_candidate_no_early_reject_cpu_ms\": {:.4},", exact_cpu * 1e3);
    println!("  \"run100_708_ms\": {:.4},", run100 * 1e3);
    println!("  \"esn1000_build_s\": {b1000:.4},");
    println!("  \"esn1000_build_cpu_s\": {b1000_cpu:.4},");
    println!("  \"esn1000_dense_eig_s\": {faer1000:.4},");
    println!("  \"esn1000_run608_f64_s\": {r1000:.4},");
    println!("  \"esn1000_run608_f64_cpu_s\": {r1000_cpu:.4},");
    println!("  \"esn1000_run608_f32_s\": {r1000_32:.4},");
    println!("  \"esn1000_run608_f32_cpu_s\": {r1000_32_cpu:.4},");
    println!("  \"stream_608x8mb_s\": {stream:.4}");
    if full {
        let t = Instant::now();
        let r = Rebasics::build(&RebasicsConfig::default(), 0).expect("rebasics");
        let rb = t.elapsed().as_secs_f64();
        let cands = r.resampled() + r.attempts.len();
        let doc = degree_of_correlation(r.features());
        println!(
            "  ,\"full_rebasics_800_s\": {rb:.2}, \"full_rebasics_candidates\": {cands}, \"full_rebasics_ms_per_candidate\": {:.4}, \"full_rebasics_degree_of_correlation\": {:.4}",
            rb * 1e3 / cands as f64,
            doc.raw
        );
        // `reservoir inspect`'s default ESN input: a 600-step circle in (−1, 1).
        let rows: Vec<Vec<f64>> = (0..600)
            .map(|t| {
                let ph = 2.0 * std::f64::consts::PI * t as f64 / 120.0;
                vec![ph.cos(), ph.sin()]
            })
            .collect();
        let input = purkinje_core::Matrix::from_rows(&rows).expect("input");
        let mut f64_features = None;
        for dtype in [Dtype::F64, Dtype::F32] {
            let c = EsnEnsembleConfig { dtype, ..Default::default() };
            let t = Instant::now();
            let e = EsnEnsemble::build(&c, 0).expect("esn");
            let b = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let f = e.features(&input).expect("features");
            let run_s = t.elapsed().as_secs_f64();
            let doc = degree_of_correlation(&f);
            let diff = f64_features.as_ref().map_or(0.0, |g: &purkinje_core::Matrix| {
                g.data.iter().zip(&f.data).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
            });
            println!("  ,\"full_esn_max_abs_diff_vs_f64_{}\": {diff:.3e}", dtype.as_str());
            if dtype == Dtype::F64 {
                f64_features = Some(f.clone());
            }
            println!(
                "  ,\"full_esn_80x1000_{}\": {{\"build_s\": {b:.2}, \"features_s\": {run_s:.2}, \"degree_of_correlation\": {:.4}, \"centred\": {:.4}}}",
                dtype.as_str(),
                doc.raw,
                doc.centred
            );
        }
    }
    println!("}}");
}
