//! Babbling on the simulated arm, and the MLP trained on it (issue 4's integration tests).

use purkinje_arm::SimArm;
use purkinje_control::babble::{BabbleConfig, BabbleMode, babble};
use purkinje_control::dataset::Dataset;
use purkinje_core::units::CM_PER_PX;
use purkinje_core::{HoldTiming, Matrix, Robot, hold_and_read};
use purkinje_ik::{IkModel, Mapping, MlpConfig, constant_baseline_mse, static_reaching};

fn babbled(points: usize, robot_seed: u64, seed: u64) -> Dataset {
    let mut arm = SimArm::default_with_seed(robot_seed);
    let config = BabbleConfig { points, ..BabbleConfig::default() };
    babble(&mut arm, &config, seed, &mut |_, _| {}).expect("babbling on the simulator")
}

fn rows(m: &Matrix, range: std::ops::Range<usize>) -> Matrix {
    let data = range.clone().flat_map(|r| m.row(r).to_vec()).collect();
    Matrix::from_vec(range.len(), m.cols, data).expect("shape")
}

#[test]
fn babbling_on_the_simulator_is_seeded_and_follows_algorithm_1() {
    let a = babbled(60, 0, 1);
    let b = babbled(60, 0, 1);
    assert_eq!(a, b);
    assert_eq!(a.len(), 60);
    // 60 holds of 60 ticks and one rest of 150 ticks (before sample 50)
    let last = a.samples.last().expect("samples").tick;
    assert!(last <= 60 * 60 + 150 && last > 59 * 60 + 150, "last tick {last}");
    assert!(a.valid_count() >= 50, "{} of 60 valid", a.valid_count());
    for s in &a.samples {
        assert!(s.commanded.0.iter().all(|v| (5.0..=95.0).contains(v)));
        assert!(s.achieved.is_finite());
    }
    let dir = tempfile::tempdir().expect("tempdir");
    a.save(dir.path()).expect("save");
    assert_eq!(Dataset::load(dir.path()).expect("load"), a);
}

#[test]
fn step_and_continuous_babbling_run_on_the_simulator() {
    let mut arm = SimArm::default_with_seed(0);
    let config =
        BabbleConfig { mode: BabbleMode::Continuous, points: 300, ..BabbleConfig::default() };
    let ds = babble(&mut arm, &config, 2, &mut |_, _| {}).expect("continuous");
    assert_eq!(ds.len(), 300);
    assert!(ds.mapping_xy(Mapping::ClosedLoop).0.rows > 200);
    let config = BabbleConfig { mode: BabbleMode::Step, points: 30, ..BabbleConfig::default() };
    let ds = babble(&mut arm, &config, 2, &mut |_, _| {}).expect("step");
    assert_eq!(ds.len(), 30);
}

/// The trained model beats the best constant by a wide margin, yet is imperfect: babbling on
/// a redundant, hysteretic arm averages incompatible joint solutions for the same pixel.
#[test]
fn mlp_on_babbled_data_beats_the_constant_but_is_imperfect() {
    let ds = babbled(700, 0, 3);
    let (x, y) = ds.valid_xy();
    let n = x.rows;
    let split = n * 4 / 5;
    let (tx, ty) = (rows(&x, 0..split), rows(&y, 0..split));
    let (vx, vy) = (rows(&x, split..n), rows(&y, split..n));
    let (model, _) =
        IkModel::train(&MlpConfig::default(), Mapping::Static, &tx, &ty, 1).expect("train");
    let held_out = model.mlp().mse(&vx, &vy).expect("mse");
    let baseline = constant_baseline_mse(&vy);
    eprintln!("joint MSE held out {held_out:.1} %², constant {baseline:.1} %²");
    assert!(held_out < baseline, "held-out MSE {held_out} vs constant {baseline}");

    // static reaching on the same arm (a fresh one with the robot seed) with Algorithm 1 timing
    let targets: Vec<_> = babbled(30, 0, 77).valid_pixels();
    let mut arm = SimArm::default_with_seed(0);
    let timing = HoldTiming::default();
    let reach =
        static_reaching(&mut arm, &model, &targets, &timing, &mut |_, _| {}).expect("reach");
    // the best constant command: the mean training command, reached once
    let mean: Vec<f64> = (0..4).map(|j| ty.col(j).iter().sum::<f64>() / ty.rows as f64).collect();
    let command = purkinje_core::Joints([mean[0], mean[1], mean[2], mean[3]]);
    let reached = hold_and_read(&mut arm, command, &timing).expect("hold").seen.expect("seen");
    let p0 = reached.pixel.expect("pixel");
    let constant = targets.iter().map(|t| t.distance(&p0)).sum::<f64>() / targets.len() as f64;
    eprintln!(
        "static reaching {:.1} ± {:.1} px ({:.2} cm) vs constant command {constant:.1} px ({} targets, {} lost)",
        reach.mean_error_px,
        reach.std_error_px,
        reach.mean_error_cm,
        targets.len(),
        reach.lost
    );
    assert!(
        reach.mean_error_px < 0.6 * constant,
        "{} px vs constant {constant} px",
        reach.mean_error_px
    );
    assert!(reach.mean_error_cm > 0.5, "suspiciously perfect: {} cm", reach.mean_error_cm);
    assert!((reach.mean_error_cm - reach.mean_error_px * CM_PER_PX).abs() < 1e-9);
    assert!(arm.tick() > 0);
}
