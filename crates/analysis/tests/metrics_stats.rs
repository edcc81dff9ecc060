//! Invariants of the movement metrics and of Welch's t-test, over random inputs.

use proptest::prelude::*;
use purkinje_analysis::metrics::{
    BestSoFar, MeanStd, mafd, mean_distance_px, movement_mse_px2, mse_per_loop, per_loop_stats,
};
use purkinje_analysis::stats::welch_t_test;
use purkinje_core::Pixel;

fn pixels(n: usize) -> impl Strategy<Value = Vec<Pixel>> {
    prop::collection::vec((-500.0..500.0f64, -500.0..500.0f64), n)
        .prop_map(|v| v.into_iter().map(|(x, y)| Pixel::new(x, y)).collect())
}

proptest! {
    #[test]
    fn mse_is_nonnegative_symmetric_and_zero_on_self(a in pixels(24), d in pixels(24)) {
        let m = movement_mse_px2(&a, &d);
        prop_assert!(m >= 0.0);
        prop_assert_eq!(m, movement_mse_px2(&d, &a));
        prop_assert_eq!(movement_mse_px2(&a, &a), 0.0);
        // the mean distance never exceeds √(2·MSE) = RMS distance (Jensen)
        prop_assert!(mean_distance_px(&a, &d) <= (2.0 * m).sqrt() * (1.0 + 1e-12) + 1e-9);
    }

    #[test]
    fn constant_offset_gives_its_square(a in pixels(12), dx in -50.0..50.0f64, dy in -50.0..50.0f64) {
        let shifted: Vec<Pixel> = a.iter().map(|p| Pixel::new(p.x + dx, p.y + dy)).collect();
        let m = movement_mse_px2(&shifted, &a);
        prop_assert!((m - (dx * dx + dy * dy) / 2.0).abs() <= 1e-9 * (1.0 + m));
    }

    #[test]
    fn loop_mses_average_to_the_movement_mse(a in pixels(30), d in pixels(30)) {
        let per = mse_per_loop(&a, &d, 6).expect("5 loops of 6");
        let mean = per.iter().sum::<f64>() / per.len() as f64;
        let m = movement_mse_px2(&a, &d);
        prop_assert!((mean - m).abs() <= 1e-9 * (1.0 + m));
    }

    #[test]
    fn loop_mean_is_within_the_loops_bounds(a in pixels(20)) {
        let s = per_loop_stats(&a, 4, false).expect("5 loops of 4");
        for i in 0..4 {
            let xs: Vec<f64> = (0..5).map(|k| a[k * 4 + i].x).collect();
            let lo = xs.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            prop_assert!(s.mean[i].x >= lo - 1e-9 && s.mean[i].x <= hi + 1e-9);
            prop_assert!(s.radius_px[i] >= 0.0);
        }
    }

    #[test]
    fn mafd_is_shift_invariant_and_scales(v in prop::collection::vec(-100.0..100.0f64, 2..50),
                                          c in -10.0..10.0f64, k in 0.1..10.0f64) {
        let m = mafd(&v);
        let shifted: Vec<f64> = v.iter().map(|x| x + c).collect();
        let scaled: Vec<f64> = v.iter().map(|x| x * k).collect();
        prop_assert!((mafd(&shifted) - m).abs() <= 1e-9 * (1.0 + m));
        prop_assert!((mafd(&scaled) - k * m).abs() <= 1e-9 * (1.0 + k * m));
    }

    #[test]
    fn mean_std_is_shift_equivariant(v in prop::collection::vec(-100.0..100.0f64, 2..20), c in -50.0..50.0f64) {
        let a = MeanStd::of(&v);
        let shifted: Vec<f64> = v.iter().map(|x| x + c).collect();
        let b = MeanStd::of(&shifted);
        prop_assert!((b.mean - a.mean - c).abs() < 1e-9);
        prop_assert!((b.std - a.std).abs() < 1e-9);
    }

    #[test]
    fn running_min_is_monotone(v in prop::collection::vec(-100.0..100.0f64, 0..30)) {
        let r = BestSoFar::running_min(&v);
        prop_assert!(r.windows(2).all(|w| w[1] <= w[0]));
        for (i, m) in r.iter().enumerate() {
            prop_assert!(v[..=i].iter().any(|x| x == m));
        }
    }

    #[test]
    fn welch_p_is_a_probability_and_antisymmetric(a in prop::collection::vec(0.0..10.0f64, 2..8),
                                                  b in prop::collection::vec(0.0..10.0f64, 2..8)) {
        if let Ok(w) = welch_t_test(&a, &b) {
            prop_assert!((0.0..=1.0).contains(&w.p_two_sided));
            prop_assert!(w.df >= 1.0 - 1e-9);
            let r = welch_t_test(&b, &a).expect("same samples swapped");
            prop_assert_eq!(r.t, -w.t);
        }
    }
}
