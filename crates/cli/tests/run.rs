//! `purkinje run`, `purkinje experiment`, `purkinje config` end to end on a small config.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::Path;
use std::process::Command;

const SMALL: &str = r#"
name = "small"
noise_floor_repeats = 1
mlp_only_repeats = 1
runs = 1
[babble]
points = 120
[reservoirs.rebasics]
modules = 12
neurons = 30
[[conditions]]
name = "thesis"
reservoir = "rebasics"
[conditions.loop]
units = "raw"
init = "glorot_uniform"
bias = true
adam = { learning_rate = 1e-3, epsilon = 1e-7, epsilon_hat = true }
max_steps = 3
timing = { settle_ticks = 30, rest_ticks = 30 }
[[conditions]]
name = "recommended"
reservoir = "rebasics"
[conditions.loop]
paths = "input"
auto_lead = true
kappa = 0.5
max_steps = 3
timing = { settle_ticks = 30, rest_ticks = 30 }
"#;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_purkinje"))
}

fn run_small(dir: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, SMALL).unwrap();
    bin()
        .args(["--quiet", "run", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(out)
        .arg("--no-cache")
        .args(extra)
        .output()
        .unwrap()
}

/// Every file under `dir` (relative path, bytes), sorted by path; summary.json without its
/// `seconds` (the command's wall-clock time, the one value that may differ between two runs).
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                let mut bytes = std::fs::read(&p).unwrap();
                if rel == "summary.json" {
                    let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                    assert!(v["seconds"].is_number(), "summary.json lacks seconds");
                    v.as_object_mut().unwrap().remove("seconds");
                    bytes = serde_json::to_vec(&v).unwrap();
                }
                out.push((rel, bytes));
            }
        }
    }
    out.sort();
    out
}

/// Asserts that two results directories hold the same files, byte for byte.
fn assert_same_files(a: &Path, b: &Path, what: &str) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{what}: not the same files");
    for ((name, ba), (_, bb)) in fa.iter().zip(&fb) {
        assert!(ba == bb, "{what}: {name} differs");
    }
    // what is compared: the results, the report and its plots
    for name in ["summary.json", "report.md", "runs/thesis/run-0/steps.csv"] {
        assert!(fa.iter().any(|(n, _)| n == name), "{what}: no {name} to compare");
    }
}

#[test]
fn run_writes_summary_and_refuses_an_existing_dir_and_is_thread_count_independent() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let o = run_small(dir.path(), &a, &["--threads", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(a.join("summary.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "mlp_only_mse_px2",
        "best_mse_px2",
        "best_step",
        "steps",
        "rmse_cm",
        "conditions",
        "degree_of_correlation",
        "noise_floor_mse_px2",
        "seconds",
    ] {
        assert!(v.get(key).is_some(), "summary.json lacks {key}: {text}");
    }
    let conds = v["conditions"].as_array().unwrap();
    assert_eq!(conds.len(), 2);
    for c in conds {
        assert!(
            c["name"].is_string() && c["best_mse_px2"].is_number() && c["best_step"].is_number()
        );
    }
    assert!(v["best_mse_px2"].as_f64().unwrap() <= v["mlp_only_mse_px2"].as_f64().unwrap());
    assert!(a.join("report.md").exists() && a.join("report.html").exists());
    let report = std::fs::read_to_string(a.join("report.md")).unwrap();
    assert!(!report.contains("could not be drawn"), "{report}");
    assert!(report.contains("| the angle path alone improves fast, then degrades |"), "{report}");
    for plot in [
        "mse-per-step",
        "best-rmse",
        "trajectory-mlp-alone",
        "trajectory-thesis",
        "trajectory-recommended",
        "loops-best",
        "loop-mean-mlp-alone",
        "loop-mean-best",
        "commanded-angles",
        "mafd",
        "reservoir-rebasics",
        "spectrum-rebasics",
    ] {
        for ext in ["png", "svg"] {
            let f = a.join("plots").join(format!("{plot}.{ext}"));
            assert!(f.metadata().is_ok_and(|m| m.len() > 1000), "{} missing or empty", f.display());
        }
        assert!(report.contains(&format!("plots/{plot}.png")), "report lacks {plot}");
    }
    assert!(a.join("config.toml").exists());

    // an existing directory is refused without --resume / --force
    let o = run_small(dir.path(), &a, &[]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--resume") && err.contains("--force"), "{err}");

    // --resume of a finished directory gives the same files
    let before = dir.path().join("before-resume");
    copy_dir(&a, &before);
    let o = run_small(dir.path(), &a, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_files(&before, &a, "--resume of a finished run");

    // the same seeds with 2 threads: bit-identical files
    let b = dir.path().join("b");
    let o = run_small(dir.path(), &b, &["--threads", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_files(&a, &b, "1 and 2 threads");
}

/// Copies the files of `from` into `to` (created).
fn copy_dir(from: &Path, to: &Path) {
    for (rel, _) in files(from) {
        let (src, dst) = (from.join(&rel), to.join(&rel));
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        std::fs::copy(&src, &dst).unwrap();
    }
}

#[test]
fn killed_run_resumes_to_identical_results() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full");
    assert!(run_small(dir.path(), &full, &[]).status.success());
    // killed after training step 1 (steps 0 and 1 done), then resumed: step 2 onward
    let cut = dir.path().join("cut");
    let o = run_small(dir.path(), &cut, &["--stop-after-steps", "2"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("stopped after 2 training steps"));
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(cut.join("runs/thesis/run-0/state.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(state["step"].as_u64(), Some(2));
    let o = run_small(dir.path(), &cut, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_files(&full, &cut, "a killed run resumed");
}

#[test]
fn config_default_prints_a_config_that_parses_and_bad_keys_are_named() {
    let o = bin().args(["config", "--default"]).output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("[[conditions]]") && text.contains("recommended"), "{text}");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.toml");
    std::fs::write(&p, &text).unwrap();
    let o = bin().arg("config").arg(&p).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    std::fs::write(&p, SMALL.replace("kappa = 0.5", "kappa = -0.5")).unwrap();
    let o = bin()
        .args(["run", "--config"])
        .arg(&p)
        .arg("--out")
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("conditions[1].loop.kappa"), "{err}");

    std::fs::write(&p, SMALL.replace("kappa = 0.5", "kapa = 0.5")).unwrap();
    let o = bin()
        .args(["run", "--config"])
        .arg(&p)
        .arg("--out")
        .arg(dir.path().join("y"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("kapa"));

    let o = bin().args(["experiment", "nonsense"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("neither a preset"));
}

#[test]
fn robot_seed_and_sim_params_go_into_the_saved_config() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("sim.toml");
    std::fs::write(&params, "[camera]\npixel_noise_px = 0.25\n").unwrap();
    let out = dir.path().join("out");
    let o = run_small(
        dir.path(),
        &out,
        &["--robot", "sim", "--robot-seed", "77", "--robot-config", params.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let saved = std::fs::read_to_string(out.join("config.toml")).unwrap();
    let saved: toml::Value = toml::from_str(&saved).unwrap();
    assert_eq!(saved["seeds"]["robot"].as_integer(), Some(77));
    assert_eq!(saved["sim"]["camera"]["pixel_noise_px"].as_float(), Some(0.25));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["robot"], "simulated arm");
}

#[test]
fn loopback_run_on_an_absent_or_lost_affetto_stops_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let free = || std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let (host, robot, camera) = (free(), free(), free());
    let cfg = dir.path().join("robot.toml");
    let base = format!("listen = \"{host}\"\nrobot = \"{robot}\"\nwatchdog_ms = 200\n");
    let affetto = ["--robot", "affetto", "--robot-config", cfg.to_str().unwrap()];

    // no camera in the robot config: refused, naming the fix
    std::fs::write(&cfg, &base).unwrap();
    let o = run_small(dir.path(), &dir.path().join("blind"), &affetto);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("[camera] kind is \"none\""), "{err}");

    std::fs::write(&cfg, format!("{base}[camera]\nkind = \"udp\"\nlisten = \"{camera}\"\n"))
        .unwrap();
    // nobody there: refused before anything is written
    let out = dir.path().join("absent");
    let o = run_small(dir.path(), &out, &affetto);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cannot connect to Affetto") && err.contains("no sensory packets"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists());

    // a virtual Affetto that goes away after 2 s, during babbling: the watchdog stops the run
    let mut server = bin()
        .args(["--quiet", "affetto", "serve", "--seconds", "2"])
        .args(["--listen", &robot.to_string(), "--sensory-to", &host.to_string()])
        .args(["--camera-to", &camera.to_string()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let out = dir.path().join("lost");
    let o = run_small(dir.path(), &out, &affetto);
    let _ = server.kill();
    let _ = server.wait();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("babbling") && err.contains("no sensory packet"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // the resolved config was saved, so the run can be resumed once the robot is back
    assert!(out.join("config.toml").exists());
}

/// `config --preset variants` was refused ("expected thesis, full or run") though
/// `experiment variants` ran it: the two commands now share one list of presets.
#[test]
fn regression_config_prints_every_preset_experiment_accepts() {
    let dir = tempfile::tempdir().unwrap();
    for name in purkinje_experiment::config::PRESETS {
        let o = bin().args(["config", "--preset", name]).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        // what it prints is a config that checks
        let file = dir.path().join(format!("{name}.toml"));
        std::fs::write(&file, &o.stdout).unwrap();
        let back = bin().arg("config").arg(&file).output().unwrap();
        assert!(back.status.success(), "{name}: {}", String::from_utf8_lossy(&back.stderr));
        assert_eq!(back.stdout, o.stdout, "{name} round-trips");
    }
    let o = bin().args(["config", "--preset", "nonsense"]).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&purkinje_experiment::config::PRESETS.join(", ")), "{err}");
}
