//! Checks reBASICS's early rejection against the full simulation on many candidates: every
//! candidate is run both ways and the accept/reject decisions compared (and an accepted
//! candidate's readout bit for bit); prints one JSON line.
//!
//!     cargo run --release -p purkinje-reservoir --example rebasics_check -- [candidates] [master]
//!
//! Candidate i is attempt `i % 10000` of module `i / 10000` under the master seed (default
//! 12), so the sample is the candidates a build with that seed would draw first.

use std::time::Instant;

use purkinje_core::seed::rng;
use purkinje_reservoir::RebasicsConfig;
use purkinje_reservoir::rebasics::{candidate_seed, thesis_candidate};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: u32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let master: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(12);
    let fast_cfg = RebasicsConfig::default();
    let full_cfg = RebasicsConfig { early_reject: false, ..fast_cfg.clone() };
    let (mut same, mut accepted, mut early, mut steps, mut worst_ratio) =
        (0u32, 0u32, 0u32, 0usize, 0.0f64);
    let (mut t_fast, mut t_full) = (0.0, 0.0);
    for i in 0..n {
        let seed = candidate_seed(master, "rebasics", (i / 10_000) as usize, i % 10_000);
        let t = Instant::now();
        let fast = thesis_candidate(&fast_cfg, &mut rng(seed)).expect("candidate");
        t_fast += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let full = thesis_candidate(&full_cfg, &mut rng(seed)).expect("candidate");
        t_full += t.elapsed().as_secs_f64();
        let agree =
            fast.accepted == full.accepted && (!full.accepted || fast.output == full.output);
        same += u32::from(agree);
        accepted += u32::from(full.accepted);
        if let Some(at) = fast.rejected_at {
            early += 1;
            steps += at + 1;
            // how close the true std came to the bound (< 1: the bound held)
            worst_ratio = worst_ratio.max(full.measure / fast.measure);
        } else {
            steps += full_cfg.total_steps();
        }
    }
    println!(
        "{{\"candidates\": {n}, \"master\": {master}, \"same_decision\": {same}, \"accepted\": {accepted}, \"early_rejected\": {early}, \"mean_steps\": {:.1}, \"worst_std_over_bound\": {worst_ratio:.4}, \"ms_per_candidate_early\": {:.4}, \"ms_per_candidate_full\": {:.4}}}",
        steps as f64 / f64::from(n),
        1e3 * t_fast / f64::from(n),
        1e3 * t_full / f64::from(n)
    );
    if same != n {
        eprintln!("DECISIONS DIFFER for {} candidates", n - same);
        std::process::exit(1);
    }
}
