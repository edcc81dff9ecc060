//! Scratch: how rejected candidates behave (max state change at the end, measure).
use purkinje_core::seed::rng;
use purkinje_reservoir::RebasicsConfig;
use purkinje_reservoir::rebasics::{candidate_seed, thesis_candidate};
fn main() {
    let cfg = RebasicsConfig { settle_tolerance: -1.0, ..Default::default() };
    let mut acc = 0;
    let mut hist = [0usize; 8];
    for a in 0..300 {
        let c = thesis_candidate(&cfg, &mut rng(candidate_seed(0, "rebasics", 0, a))).unwrap();
        acc += usize::from(c.accepted);
        let o = &c.output;
        let last: f64 = (o[599] - o[598]).abs();
        let b = if last == 0.0 { 0 } else { ((-last.log10()).floor() as usize / 2).min(7) };
        hist[b] += 1;
        if a < 15 {
            println!("a={a} std={:.4} last_change={last:e}", c.measure);
        }
    }
    println!(
        "accepted {acc}/300; readout last-step change histogram (0: exact, then 1e-0..)
{hist:?}"
    );
}
