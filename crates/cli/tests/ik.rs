//! `purkinje babble` and `purkinje ik train|cv|eval` end to end on the simulated arm.

use std::path::Path;
use std::process::{Command, Output};

fn purkinje(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_purkinje")).args(args).output().expect("run purkinje")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn babble_into(dir: &Path, points: &str) -> serde_json::Value {
    let d = dir.to_str().expect("utf-8 path");
    json(&purkinje(&["--json", "-q", "babble", "--points", points, "--out", d, "--seed", "4"]))
}

#[test]
fn babble_train_cv_eval() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = tmp.path().join("data");
    let summary = babble_into(&data, "120");
    assert_eq!(summary["points"], 120);
    assert!(summary["valid"].as_u64().expect("valid") > 90);
    assert!(data.join("dataset.csv").exists() && data.join("dataset.npy").exists());
    let d = data.to_str().expect("utf-8");

    let model = tmp.path().join("model.json");
    let m = model.to_str().expect("utf-8");
    let t = json(&purkinje(&["--json", "ik", "train", "--data", d, "--epochs", "40", "--out", m]));
    assert_eq!(t["hidden"], "10");
    assert!(t["train_mse"].as_f64().expect("train_mse").is_finite());
    assert!(model.exists());

    let cv = json(&purkinje(&[
        "--json", "ik", "cv", "--data", d, "--folds", "3", "--hidden", "3,20x10", "--epochs", "20",
    ]));
    let rows = cv.as_array().expect("a list");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["hidden"], "20x10");
    assert!(rows[0]["mse_mean"].as_f64().expect("mse_mean") > 0.0);
    assert!(rows[0]["mse_std"].as_f64().expect("mse_std") >= 0.0);

    let pairs = tmp.path().join("pairs.csv");
    let p = pairs.to_str().expect("utf-8");
    let e = json(&purkinje(&[
        "--json",
        "-q",
        "ik",
        "eval",
        "--model",
        m,
        "--targets",
        "6",
        "--pairs",
        p,
    ]));
    let px = e["mean_error_px"].as_f64().expect("mean_error_px");
    let cm = e["mean_error_cm"].as_f64().expect("mean_error_cm");
    assert!(px > 0.0 && (cm - px * 0.087).abs() < 1e-9, "{e}");
    assert!(e["std_error_px"].as_f64().expect("std").is_finite());
    let text = std::fs::read_to_string(&pairs).expect("pairs file");
    assert!(text.starts_with("target_x,target_y,reached_x,reached_y"));
    assert_eq!(text.lines().count(), 1 + 6);

    let e = json(&purkinje(&[
        "--json",
        "-q",
        "ik",
        "eval",
        "--model",
        m,
        "--targets",
        "4",
        "--from-training",
        "--data",
        d,
        "--pairs",
        p,
    ]));
    assert_eq!(e["targets"], 4);
    assert_eq!(e["from_training"], true);
}

#[test]
fn bad_arguments_and_files_give_clear_errors() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = tmp.path().join("data");
    babble_into(&data, "8");
    let d = data.to_str().expect("utf-8");
    let m = tmp.path().join("m.json");
    let m = m.to_str().expect("utf-8");

    let out = purkinje(&["ik", "train", "--data", d, "--hidden", "ten", "--out", m]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ten"));

    let out = purkinje(&["ik", "train", "--data", d, "--batch", "0", "--out", m]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("batch"));

    let out = purkinje(&["babble", "--points", "5", "--mode", "spiral", "--out", d]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("spiral"));

    // a corrupted dataset: the error names the file and line
    let csv = data.join("dataset.csv");
    let text = std::fs::read_to_string(&csv).expect("csv");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[3] = lines[3].replacen(',', ",oops,", 1);
    std::fs::write(&csv, lines.join("\n")).expect("write");
    let out = purkinje(&["ik", "train", "--data", d, "--out", m]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success());
    assert!(err.contains("dataset.csv") && err.contains("line 4"), "{err}");

    let out = purkinje(&["ik", "eval", "--model", m, "--from-training"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(err.contains("--data"), "{err}");
    let out = purkinje(&["ik", "eval", "--model", m]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success());
    assert!(err.contains("m.json") && !err.contains("panicked"), "{err}");
}
