//! Integration tests of the MLP: learning, early stopping, persistence, determinism, errors.

use purkinje_core::seed::rng;
use purkinje_core::{Matrix, Pixel};
use purkinje_ik::{
    Activation, IkError, IkModel, Mapping, Mlp, MlpConfig, Normalizer, constant_baseline_mse,
    cross_validate, train,
};
use rand::RngExt as _;

/// A smooth 2 → 4 function on pixel-like inputs, with outputs in % like joint angles.
fn smooth(x: f64, y: f64) -> [f64; 4] {
    let (u, v) = ((x - 300.0) / 150.0, (y - 250.0) / 150.0);
    [
        50.0 + 30.0 * (1.2 * u).sin(),
        50.0 + 25.0 * v * u.cos(),
        40.0 + 20.0 * (u + v).tanh(),
        60.0 - 15.0 * (u * u + v * v),
    ]
}

fn smooth_data(n: usize, seed: u64, noise: f64) -> (Matrix, Matrix) {
    let mut r = rng(seed);
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for _ in 0..n {
        let (x, y) = (r.random_range(150.0..450.0), r.random_range(100.0..400.0));
        xs.push(vec![x, y]);
        ys.push(
            smooth(x, y).iter().map(|v| v + noise * r.random_range(-1.0..1.0)).collect::<Vec<_>>(),
        );
    }
    (Matrix::from_rows(&xs).expect("shape"), Matrix::from_rows(&ys).expect("shape"))
}

#[test]
fn learns_a_smooth_function_to_a_small_error() {
    let (x, y) = smooth_data(1500, 1, 0.0);
    let config = MlpConfig {
        hidden: vec![32],
        activation: Activation::Tanh,
        learning_rate: 1e-2,
        batch_size: 32,
        max_epochs: 150,
        ..MlpConfig::default()
    };
    let (mlp, report) = train(&config, &x, &y, 3).unwrap();
    let baseline = constant_baseline_mse(&y);
    let (tx, ty) = smooth_data(300, 2, 0.0);
    let test = mlp.mse(&tx, &ty).unwrap();
    // the function varies by ~±30 %; a fit within ~1 % RMS is "small"
    assert!(test < 1.0, "test MSE {test} %² (constant baseline {baseline} %²)");
    assert!(test < baseline / 100.0, "test MSE {test} vs baseline {baseline}");
    assert!(report.train_loss.last().unwrap() < &report.train_loss[0]);
}

#[test]
fn early_stopping_restores_the_best_epoch() {
    // few noisy samples, a wide net and a large step: the validation loss turns up
    let (x, y) = smooth_data(60, 4, 15.0);
    let config = MlpConfig {
        hidden: vec![60],
        learning_rate: 0.05,
        batch_size: 10,
        max_epochs: 400,
        patience: 15,
        validation_fraction: 0.3,
        normalize: false,
        ..MlpConfig::default()
    };
    let (mlp, report) = train(&config, &x, &y, 5).unwrap();
    assert!(report.stopped_early, "{report:?}");
    assert_eq!(report.epochs_run, report.best_epoch + config.patience);
    let best = report.val_loss[report.best_epoch - 1];
    let min = report.val_loss.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(best, min);
    assert!(report.val_loss.last().unwrap() > &best);
    // unnormalised MSE: the returned model's validation MSE is the best epoch's loss
    assert!((report.val_mse - best).abs() <= 1e-9 * best, "{} vs {best}", report.val_mse);
    assert!(mlp.config().patience == 15);
}

#[test]
fn without_patience_all_epochs_run_and_the_last_weights_stay() {
    let (x, y) = smooth_data(100, 6, 1.0);
    let config = MlpConfig { max_epochs: 7, patience: 0, normalize: false, ..MlpConfig::default() };
    let (_, report) = train(&config, &x, &y, 1).unwrap();
    assert_eq!((report.epochs_run, report.best_epoch, report.stopped_early), (7, 7, false));
    assert!((report.val_mse - report.val_loss[6]).abs() <= 1e-9 * report.val_mse);
}

#[test]
fn save_load_gives_identical_predictions() {
    let dir = tempfile::tempdir().unwrap();
    let (x, y) = smooth_data(300, 7, 1.0);
    let config = MlpConfig { hidden: vec![20, 10], max_epochs: 20, ..MlpConfig::default() };
    let (model, _) = IkModel::train(&config, Mapping::Static, &x, &y, 9).unwrap();
    let path = dir.path().join("model.json");
    model.save(&path).unwrap();
    let back = IkModel::load(&path).unwrap();
    assert_eq!(back, model);
    for p in [Pixel::new(200.0, 150.0), Pixel::new(400.0, 380.0), Pixel::new(-50.0, 9e3)] {
        let (a, b) = (model.joints(p), back.joints(p));
        assert_eq!(a.0.map(f64::to_bits), b.0.map(f64::to_bits));
    }
    let mlp_path = dir.path().join("mlp.json");
    model.mlp().save(&mlp_path).unwrap();
    assert_eq!(&Mlp::load(&mlp_path).unwrap(), model.mlp());
}

#[test]
fn loading_a_bad_model_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    std::fs::write(&path, "{\"format\": \"something-else\"}").unwrap();
    let err = IkModel::load(&path).unwrap_err().to_string();
    assert!(err.contains("m.json"), "{err}");
    let err = IkModel::load(&dir.path().join("missing.json")).unwrap_err().to_string();
    assert!(err.contains("missing.json"), "{err}");
    // a model trained for another mapping does not wrap
    let (x, y) = smooth_data(50, 1, 0.0);
    let (mlp, _) = train(&MlpConfig { max_epochs: 1, ..MlpConfig::default() }, &x, &y, 1).unwrap();
    assert!(matches!(IkModel::new(Mapping::OpenLoop, mlp), Err(IkError::Shape { .. })));
}

#[test]
fn same_seed_same_model_other_seed_other_model() {
    let (x, y) = smooth_data(250, 8, 2.0);
    let config = MlpConfig { max_epochs: 15, ..MlpConfig::default() };
    let (a, ra) = train(&config, &x, &y, 42).unwrap();
    let (b, rb) = train(&config, &x, &y, 42).unwrap();
    let (c, _) = train(&config, &x, &y, 43).unwrap();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    assert_ne!(a, c);
}

#[test]
fn bad_data_is_rejected_with_what_is_wrong() {
    let (x, y) = smooth_data(20, 1, 0.0);
    let short = Matrix::zeros(19, 4);
    assert!(matches!(train(&MlpConfig::default(), &x, &short, 1), Err(IkError::Shape { .. })));
    let mut nan = x.clone();
    nan.set(3, 1, f64::NAN);
    let err = train(&MlpConfig::default(), &nan, &y, 1).unwrap_err();
    assert!(matches!(err, IkError::NonFinite { matrix: "x", row: 3, col: 1, .. }), "{err}");
    let bad = MlpConfig { batch_size: 0, ..MlpConfig::default() };
    assert!(matches!(train(&bad, &x, &y, 1), Err(IkError::Config(_))));
    assert!(matches!(
        cross_validate(&MlpConfig::default(), &x, &y, 1, 1),
        Err(IkError::Folds { .. })
    ));
    assert!(matches!(
        cross_validate(&MlpConfig::default(), &x, &y, 21, 1),
        Err(IkError::Folds { .. })
    ));
    let one = Matrix::zeros(1, 2);
    assert!(matches!(
        train(&MlpConfig::default(), &one, &Matrix::zeros(1, 4), 1),
        Err(IkError::TooFewSamples { .. })
    ));
}

#[test]
fn cross_validation_holds_out_every_row_once() {
    let (x, y) = smooth_data(203, 10, 3.0);
    let config = MlpConfig { max_epochs: 30, ..MlpConfig::default() };
    let cv = cross_validate(&config, &x, &y, 5, 3).unwrap();
    assert_eq!(cv.hidden, "10");
    assert_eq!(cv.folds.len(), 5);
    assert_eq!(cv.folds.iter().map(|f| f.test_samples).sum::<usize>(), 203);
    assert!(cv.folds.iter().all(|f| f.train_samples + f.test_samples == 203));
    let mean = cv.folds.iter().map(|f| f.mse).sum::<f64>() / 5.0;
    assert!((cv.mse_mean - mean).abs() < 1e-9 && cv.mse_std >= 0.0);
    // better than the constant, worse than nothing (noise of ±3 % has variance 3)
    assert!(cv.mse_mean < constant_baseline_mse(&y) && cv.mse_mean > 1.0, "{cv:?}");
    assert_eq!(cross_validate(&config, &x, &y, 5, 3).unwrap(), cv);
}

mod invariants {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn normalizer_round_trips(vals in proptest::collection::vec(-1e4f64..1e4, 3..40)) {
            let m = Matrix::from_vec(vals.len(), 1, vals.clone()).unwrap();
            let rows: Vec<usize> = (0..m.rows).collect();
            let norm = Normalizer::fit(&m, &rows);
            for v in &vals {
                let mut z = [0.0];
                norm.forward(&[*v], &mut z);
                norm.inverse_in_place(&mut z);
                prop_assert!((z[0] - v).abs() <= 1e-9 * (1.0 + v.abs()));
            }
        }

        #[test]
        fn predictions_are_finite_for_finite_inputs(x in -1e6f64..1e6, y in -1e6f64..1e6, seed in 0u64..50) {
            let mut r = rng(seed);
            let mlp = Mlp::init(&MlpConfig::default(), Normalizer::identity(2), Normalizer::identity(4), &mut r);
            let out = mlp.predict(&[x, y]);
            prop_assert!(out.iter().all(|v| v.is_finite()));
        }
    }
}
