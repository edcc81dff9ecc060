//! Every way a `purkinje` process is asked to stop leaves the robot safe: Ctrl-C (SIGINT),
//! SIGTERM (`systemctl stop`, `docker stop`, `timeout`, Slurm) and SIGHUP (a dropped ssh
//! session), through the binary against a virtual Affetto on 127.0.0.1. A relay between the
//! binary and the virtual robot records every valve packet with its arrival time, so each test
//! checks what the robot last received and how soon after the signal. On the simulated arm,
//! SIGTERM during `run` saves the training step in progress and `--resume` continues.
//!
//! Tests that open sockets are named `loopback_*`, those that time the exit `realtime_*`
//! (nextest runs them one at a time).

#![cfg(unix)]
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::io::Read as _;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use purkinje_affetto::driver::SAFE_REPEATS;
use purkinje_affetto::protocol::{AFFETTO_DOF, kpa_to_code, parse_valve_command};
use purkinje_affetto::{VirtualAffetto, VirtualConfig};
use purkinje_arm::SimArm;

/// The robot config's safe pressures (not 0, so that a vented default cannot pass for them).
const SAFE_KPA: f64 = 120.0;
/// How soon after the signal the safe pressures must reach the robot.
const SAFE_WITHIN: Duration = Duration::from_millis(200);

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_purkinje"))
}

fn free_addr() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).unwrap()
}

/// One valve packet as the robot received it.
#[derive(Debug, Clone)]
struct Packet {
    at: Instant,
    safe: bool,
}

/// Sits where the robot's address is: records each valve packet, forwards it to the virtual
/// Affetto.
struct Relay {
    addr: SocketAddr,
    log: Arc<Mutex<Vec<Packet>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Relay {
    fn start(to: SocketAddr) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.set_read_timeout(Some(Duration::from_millis(10))).unwrap();
        let addr = socket.local_addr().unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let safe_code = kpa_to_code(SAFE_KPA);
        let thread = {
            let (log, stop) = (Arc::clone(&log), Arc::clone(&stop));
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while !stop.load(Ordering::SeqCst) {
                    let Ok((n, _)) = socket.recv_from(&mut buf) else { continue };
                    let at = Instant::now();
                    let codes = parse_valve_command(&buf[..n], AFFETTO_DOF).unwrap();
                    let safe = codes.iter().flatten().all(|&c| c == safe_code);
                    log.lock().unwrap().push(Packet { at, safe });
                    let _ = socket.send_to(&buf[..n], to);
                }
            })
        };
        Self { addr, log, stop, thread: Some(thread) }
    }

    fn packets(&self) -> Vec<Packet> {
        self.log.lock().unwrap().clone()
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A virtual Affetto (with a camera) behind a relay, and a robot config pointing at them.
struct Lab {
    relay: Relay,
    _virt: VirtualAffetto,
    config: std::path::PathBuf,
    _dir: tempfile::TempDir,
}

impl Lab {
    fn new() -> Self {
        let (host, camera) = (free_addr(), free_addr());
        let virt = VirtualAffetto::spawn(
            &VirtualConfig {
                listen: "127.0.0.1:0".into(),
                sensory_to: host.to_string(),
                camera_to: Some(camera.to_string()),
                ..VirtualConfig::default()
            },
            SimArm::default_with_seed(2),
        )
        .unwrap();
        let relay = Relay::start(virt.listen_addr());
        let dir = tempfile::tempdir().unwrap();
        let config = dir.path().join("robot.toml");
        std::fs::write(
            &config,
            format!(
                "listen = \"{host}\"\nrobot = \"{}\"\nsafe_pressure_kpa = [{SAFE_KPA}, {SAFE_KPA}]\n\
                 [camera]\nkind = \"udp\"\nlisten = \"{camera}\"\n",
                relay.addr
            ),
        )
        .unwrap();
        Self { relay, _virt: virt, config, _dir: dir }
    }

    /// Starts `purkinje ARGS --robot affetto --robot-config FILE`, stderr collected.
    fn spawn(&self, args: &[&str]) -> Running {
        let mut cmd = bin();
        cmd.args(args).arg("--robot").arg("affetto").arg("--robot-config").arg(&self.config);
        Running::spawn(cmd)
    }

    /// Waits until the binary has been driving the robot for a while (PID commands going out).
    fn wait_for_driving(&self, child: &mut Running) {
        let start = Instant::now();
        loop {
            let p = self.relay.packets();
            if p.len() >= 15 && p.last().is_some_and(|p| !p.safe) {
                return;
            }
            if let Some(status) = child.child.try_wait().unwrap() {
                panic!("exited ({status}) before driving: {}", child.stderr());
            }
            assert!(start.elapsed() < Duration::from_secs(20), "never drove: {}", child.stderr());
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// A running binary whose stderr is read on a thread.
struct Running {
    child: Child,
    stderr: Arc<Mutex<String>>,
}

impl Running {
    fn spawn(mut cmd: Command) -> Self {
        let mut child =
            cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let mut pipe = child.stderr.take().unwrap();
        let stderr = Arc::new(Mutex::new(String::new()));
        {
            let stderr = Arc::clone(&stderr);
            std::thread::spawn(move || {
                let mut buf = [0u8; 1024];
                while let Ok(n) = pipe.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    stderr.lock().unwrap().push_str(&String::from_utf8_lossy(&buf[..n]));
                }
            });
        }
        Self { child, stderr }
    }

    fn signal(&self, signal: Signal) -> Instant {
        let at = Instant::now();
        kill(Pid::from_raw(i32::try_from(self.child.id()).unwrap()), signal).unwrap();
        at
    }

    fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// Waits (at most `limit`) for stderr to hold `text`.
    fn wait_for_stderr(&mut self, text: &str, limit: Duration) {
        let start = Instant::now();
        while !self.stderr().contains(text) {
            assert!(start.elapsed() < limit, "no {text:?} on stderr: {}", self.stderr());
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits (at most `limit`) for the exit; kills the process and fails past it.
    fn wait(&mut self, limit: Duration) -> (ExitStatus, Duration) {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                // let the stderr reader drain the pipe
                std::thread::sleep(Duration::from_millis(20));
                return (status, start.elapsed());
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                panic!("still running {limit:?} after the signal: {}", self.stderr());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// What the robot received around a signal sent at `at`: the safe pressures arrived within
/// [`SAFE_WITHIN`], at least [`SAFE_REPEATS`] times, and nothing else after them. Returns the
/// delay from the signal to the first safe packet.
fn assert_safe_after(packets: &[Packet], at: Instant) -> Duration {
    let before = packets.iter().filter(|p| p.at < at).count();
    assert!(
        packets[..before].iter().any(|p| !p.safe),
        "no PID command before the signal: the test proves nothing"
    );
    let Some(first) = packets[before..].iter().position(|p| p.safe).map(|i| before + i) else {
        panic!("no safe pressures after the signal ({} packets after it)", packets.len() - before);
    };
    let delay = packets[first].at - at;
    assert!(delay <= SAFE_WITHIN, "the safe pressures came {delay:?} after the signal");
    let after = &packets[first..];
    assert!(
        after.iter().all(|p| p.safe),
        "a PID command followed the safe pressures: {:?}",
        after.iter().map(|p| p.safe).collect::<Vec<_>>()
    );
    assert!(after.len() >= SAFE_REPEATS, "safe pressures sent {} times", after.len());
    delay
}

/// Drives the robot, sends `signal`, and checks the robot was left safe and the exit.
fn signal_mid_drive(signal: Signal, args: &[&str]) -> String {
    let lab = Lab::new();
    let mut run = lab.spawn(args);
    lab.wait_for_driving(&mut run);
    let at = run.signal(signal);
    let (status, took) = run.wait(Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(150)); // anything sent late still arrives
    let delay = assert_safe_after(&lab.relay.packets(), at);
    let err = run.stderr();
    eprintln!("{signal}: safe pressures {delay:?} after the signal, exit {status} after {took:?}");
    assert_eq!(status.code(), Some(1), "a clean non-zero exit, not death by signal: {err}");
    assert!(err.contains(signal.as_str()) && err.contains("stopping the robot"), "{err}");
    assert!(err.contains("error: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

const DRIVE: &[&str] = &["affetto", "drive", "--to", "70,35,60,40", "--ticks", "900"];

/// The bug: SIGTERM mid-drive killed the process at once (status -15) and the robot was left
/// holding the last PID command, with no host PID any more.
#[test]
fn loopback_regression_sigterm_left_the_robot_at_the_last_pid_command() {
    let err = signal_mid_drive(Signal::SIGTERM, DRIVE);
    assert!(err.contains("terminated (SIGTERM)"), "{err}");
}

#[test]
fn loopback_sigint_mid_drive_sends_the_safe_pressures() {
    let err = signal_mid_drive(Signal::SIGINT, DRIVE);
    assert!(err.contains("interrupted (Ctrl-C, SIGINT)"), "{err}");
}

/// A dropped ssh session: SIGHUP takes the same path.
#[test]
fn loopback_sighup_mid_drive_sends_the_safe_pressures() {
    let err = signal_mid_drive(Signal::SIGHUP, DRIVE);
    assert!(err.contains("hung up (SIGHUP"), "{err}");
}

/// Babbling (any command that drives the robot takes the same path).
#[test]
fn loopback_sigterm_mid_babble_sends_the_safe_pressures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("data");
    let err = signal_mid_drive(
        Signal::SIGTERM,
        &["babble", "--points", "200", "--hold-ticks", "10", "--out", out.to_str().unwrap()],
    );
    assert!(err.contains("babbling failed"), "{err}");
    assert!(!out.exists(), "no partial dataset");
}

/// `affetto record`: the lab's data collection.
#[test]
fn loopback_sigterm_mid_record_sends_the_safe_pressures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("logs");
    signal_mid_drive(
        Signal::SIGTERM,
        &["affetto", "record", "--files", "1", "--seconds", "30", "--out", out.to_str().unwrap()],
    );
    assert!(!out.join("motion_data_000.csv").exists(), "no partial recording");
}

/// `run --robot affetto`: the robot is stopped and the message says how to continue.
#[test]
fn loopback_sigterm_mid_run_on_affetto_stops_the_robot_and_names_resume() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("small.toml");
    std::fs::write(&cfg, "runs = 1\n[babble]\npoints = 200\n").unwrap();
    let out = dir.path().join("out");
    let err = signal_mid_drive(
        Signal::SIGTERM,
        &["run", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-cache"],
    );
    assert!(err.contains("stopped by SIGTERM") && err.contains("--resume"), "{err}");
    assert!(out.join("config.toml").exists());
}

/// Starts a simulated `run` whose babbling (where no step boundary comes) takes far longer
/// than the test, once its stop-signal handler is in place (config.toml written after it).
fn start_long_babbling(dir: &Path) -> Running {
    let cfg = dir.join("babble.toml");
    std::fs::write(&cfg, LONG.replace("points = 120", "points = 50000")).unwrap();
    let out = dir.join("out");
    let mut cmd = bin();
    cmd.args(["--quiet", "run", "--config"]).arg(&cfg).arg("--out").arg(&out).arg("--no-cache");
    let mut run = Running::spawn(cmd);
    let start = Instant::now();
    while !out.join("config.toml").exists() {
        assert!(run.child.try_wait().unwrap().is_none(), "ended early: {}", run.stderr());
        assert!(start.elapsed() < Duration::from_secs(30), "{}", run.stderr());
        std::thread::sleep(Duration::from_millis(2));
    }
    run
}

/// A second signal exits at once, with status 128 + its number, while the first was still
/// waiting for a step boundary.
#[test]
fn realtime_a_second_signal_exits_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = start_long_babbling(dir.path());
    run.signal(Signal::SIGTERM);
    run.wait_for_stderr("finishing the training steps in progress", Duration::from_secs(2));
    std::thread::sleep(Duration::from_millis(300));
    assert!(run.child.try_wait().unwrap().is_none(), "one SIGTERM ended it: {}", run.stderr());
    run.signal(Signal::SIGINT);
    let (status, took) = run.wait(Duration::from_secs(2));
    let err = run.stderr();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("SIGINT after SIGTERM: exiting at once"), "{err}");
    assert!(took < Duration::from_secs(1), "{took:?}");
}

/// One signal never leaves the process running for longer than the grace period: where no
/// step boundary comes, it exits after it, saying that the step in progress is discarded.
#[test]
fn realtime_a_stop_signal_exits_after_the_grace_period_at_most() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = start_long_babbling(dir.path());
    run.signal(Signal::SIGTERM);
    let (status, took) = run.wait(Duration::from_secs(15));
    let err = run.stderr();
    assert_eq!(status.code(), Some(143), "{err}");
    assert!(err.contains("still running 5 s after SIGTERM: exiting now"), "{err}");
    assert!(err.contains("resume with --resume"), "{err}");
    assert!(took >= Duration::from_millis(4900) && took < Duration::from_secs(10), "{took:?}");
}

/// Under `nohup` a hang-up is ignored, as the user asked: the run goes on; Ctrl-C still stops
/// it safely.
#[test]
fn loopback_under_nohup_sighup_is_ignored_and_ctrl_c_still_stops() {
    let lab = Lab::new();
    let mut cmd = Command::new("nohup");
    cmd.arg(env!("CARGO_BIN_EXE_purkinje"))
        .args(DRIVE)
        .args(["--robot", "affetto", "--robot-config"])
        .arg(&lab.config);
    let mut run = Running::spawn(cmd);
    lab.wait_for_driving(&mut run);
    run.signal(Signal::SIGHUP);
    std::thread::sleep(Duration::from_millis(300));
    assert!(run.child.try_wait().unwrap().is_none(), "SIGHUP stopped it: {}", run.stderr());
    let p = lab.relay.packets();
    assert!(p.last().is_some_and(|p| !p.safe), "still driving after SIGHUP");
    let at = run.signal(Signal::SIGINT);
    let (status, _) = run.wait(Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(150));
    assert_safe_after(&lab.relay.packets(), at);
    assert_eq!(status.code(), Some(1), "{}", run.stderr());
}

/// The simulated arm: SIGTERM during `run` lets the training step in progress finish and be
/// saved, exits with the `--resume` hint, and `--resume` then ends exactly as a run that was
/// never stopped (so a preempted cluster job loses nothing it had saved).
#[test]
fn sigterm_during_a_simulated_run_saves_the_step_in_progress_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("long.toml");
    std::fs::write(&cfg, LONG).unwrap();
    let run_to = |out: &Path, extra: &[&str]| {
        let mut cmd = bin();
        cmd.args(["--quiet", "run", "--config"]).arg(&cfg).arg("--out").arg(out);
        cmd.args(["--no-cache", "--threads", "1"]).args(extra);
        cmd
    };
    let full = dir.path().join("full");
    let o = run_to(&full, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let cut = dir.path().join("cut");
    let mut run = Running::spawn(run_to(&cut, &[]));
    let state = cut.join("runs/steady/run-0/state.json");
    let start = Instant::now();
    let steps = |p: &Path| -> u64 {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["step"].as_u64())
            .unwrap_or(0)
    };
    while steps(&state) < 2 {
        assert!(run.child.try_wait().unwrap().is_none(), "ended early: {}", run.stderr());
        assert!(start.elapsed() < Duration::from_secs(60), "{}", run.stderr());
        std::thread::sleep(Duration::from_millis(2));
    }
    let saved_before = steps(&state);
    run.signal(Signal::SIGTERM);
    let (status, took) = run.wait(Duration::from_secs(10));
    let err = run.stderr();
    eprintln!("exit {status} {took:?} after SIGTERM: {err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("finishing the training steps in progress"), "{err}");
    assert!(err.contains("stopped by SIGTERM: stopped after"), "{err}");
    assert!(err.contains("resume with --resume"), "{err}");
    // every started step was finished and saved: state.json counts them, no partial step left
    let saved = steps(&state);
    assert!(saved >= saved_before && saved < 40, "saved {saved} steps");
    let run_dir = cut.join("runs/steady/run-0");
    for k in 0..saved {
        assert!(run_dir.join(format!("step-{k:03}/commands.npy")).exists(), "step {k}");
    }
    assert!(!run_dir.join(format!("step-{saved:03}")).exists(), "a partial step was kept");

    let o = run_to(&cut, &["--resume"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in ["runs/steady/run-0/state.json", "runs/steady/run-0/steps.csv"] {
        let (a, b) = (std::fs::read(full.join(name)).unwrap(), std::fs::read(cut.join(name)));
        assert!(b.is_ok_and(|b| a == b), "{name} differs after SIGTERM and --resume");
    }
}

/// One condition that trains for 40 steps (no early stop).
const LONG: &str = r#"
name = "long"
noise_floor_repeats = 1
mlp_only_repeats = 1
runs = 1
[babble]
points = 120
[reservoirs.rebasics]
modules = 12
neurons = 30
[[conditions]]
name = "steady"
reservoir = "rebasics"
[conditions.loop]
paths = "input"
kappa = 0.5
max_steps = 39
patience = 1000
timing = { settle_ticks = 30, rest_ticks = 30 }
"#;
