//! `purkinje sim step|sines|workspace`: JSON keys scripts depend on, traces, bad input.

use std::process::{Command, Output};

fn purkinje(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_purkinje")).args(args).output().expect("run purkinje")
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = purkinje(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

#[test]
fn step_reports_the_three_keys_and_writes_the_trace() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trace.csv");
    let csv_arg = csv.to_str().unwrap();
    let v = json(&[
        "--json",
        "--quiet",
        "sim",
        "step",
        "--joint",
        "2",
        "--from",
        "25",
        "--to",
        "75",
        "--seconds",
        "3",
        "--seed",
        "4",
        "--out",
        csv_arg,
    ]);
    let reach = v["time_within_10pct_s"].as_f64().unwrap();
    let settle = v["settle_time_s"].as_f64().unwrap();
    let err = v["final_error_pct"].as_f64().unwrap();
    assert!(reach > 0.0 && reach <= settle && settle <= 3.0, "{v}");
    assert!((0.0..=10.0).contains(&err), "{v}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_s,command_pct,true_pct,observed_pct,velocity_pct_s,pa_kpa,pb_kpa"
    );
    assert_eq!(lines.count(), 90);
    // same seed, same numbers
    let again = json(&[
        "--json",
        "--quiet",
        "sim",
        "step",
        "--joint",
        "2",
        "--from",
        "25",
        "--to",
        "75",
        "--seconds",
        "3",
        "--seed",
        "4",
    ]);
    assert_eq!(v["settle_time_s"], again["settle_time_s"]);
    assert_eq!(v["final_error_pct"], again["final_error_pct"]);
}

#[test]
fn sines_reports_one_mse_per_replay() {
    let v = json(&["--json", "--quiet", "sim", "sines", "--loops", "2", "--repeats", "2"]);
    let mse = v["replay_mse_px2"].as_array().unwrap();
    assert_eq!(mse.len(), 2);
    assert!(mse.iter().all(|m| m.as_f64().unwrap() > 0.0), "{v}");
    assert_eq!(v["target_points"], 240);
}

#[test]
fn workspace_reports_the_box_in_px_and_cm() {
    let v = json(&["--json", "--quiet", "sim", "workspace", "--points", "60"]);
    let w = v["width_px"].as_f64().unwrap();
    let h = v["height_px"].as_f64().unwrap();
    assert!(w > 50.0 && h > 50.0, "{v}");
    assert!((v["width_cm"].as_f64().unwrap() - w * 0.087).abs() < 1e-9);
    assert!((v["height_cm"].as_f64().unwrap() - h * 0.087).abs() < 1e-9);
}

#[test]
fn text_output_is_readable() {
    let out = purkinje(&["--quiet", "sim", "step", "--joint", "4", "--from", "25", "--to", "75"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("within 10 % of range"), "{text}");
}

#[test]
fn bad_values_give_a_clear_error_and_a_non_zero_exit() {
    let cases: &[(&[&str], &str)] = &[
        (&["sim", "step", "--joint", "5", "--from", "25", "--to", "75"], "joint must be 1..=4"),
        (&["sim", "step", "--joint", "0", "--from", "25", "--to", "75"], "joint must be 1..=4"),
        (
            &["sim", "step", "--joint", "1", "--from", "2", "--to", "75"],
            "from must be a command within 5-95",
        ),
        (
            &["sim", "step", "--joint", "1", "--from", "25", "--to", "101"],
            "to must be a command within 5-95",
        ),
        (
            &["sim", "step", "--joint", "1", "--from", "25", "--to", "75", "--seconds", "-1"],
            "seconds must be a positive",
        ),
        (&["sim", "sines", "--repeats", "0"], "--repeats must be at least 1"),
        (&["sim", "sines", "--settle-seconds", "-2"], "--settle-seconds must be a non-negative"),
        (&["sim", "workspace", "--points", "0"], "--points must be at least 1"),
    ];
    for (args, message) in cases {
        let out = purkinje(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // a value clap cannot parse is rejected too
    let out = purkinje(&["sim", "step", "--joint", "-1", "--from", "25", "--to", "75"]);
    assert!(!out.status.success());
}
