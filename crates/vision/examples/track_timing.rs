//! Wall-clock and CPU time per tracked 640 × 480 frame, on one thread.
//!
//! `cargo run --release -p purkinje-vision --example track_timing [FRAMES]`. On a machine
//! shared with other jobs the wall time includes waiting for a core; the thread's CPU time
//! (from /proc/thread-self/stat, Linux only, 10 ms ticks) is what one core spends.

use std::time::Instant;

use purkinje_core::seed::rng;
use purkinje_vision::synth::random_view;
use purkinje_vision::{Scene, SceneConfig, TrackerConfig};

/// utime + stime of this thread in seconds, if /proc provides them.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(300);
    let config = SceneConfig::default();
    let Ok(scene) = Scene::new(config, 1) else { return };
    let mut r = rng(2);
    let frames: Vec<_> = (0..20)
        .map(|_| scene.render(Some(&random_view(&config, 1300.0..1700.0, &mut r)), &mut r).rgb)
        .collect();
    let Ok(mut tracker) = TrackerConfig::default().build() else { return };
    let mut seen = 0;
    let (wall0, cpu0) = (Instant::now(), thread_cpu_s());
    for i in 0..n {
        seen += usize::from(tracker.track(&frames[i % frames.len()]).is_some());
    }
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = thread_cpu_s().zip(cpu0).map(|(b, a)| b - a);
    println!("tracked {n} frames of 640x480 (ball seen in {seen})");
    println!("wall  {:.2} ms/frame", 1e3 * wall / n as f64);
    match cpu {
        Some(cpu) => {
            println!("cpu   {:.2} ms/frame (this thread's user+system time)", 1e3 * cpu / n as f64)
        }
        None => println!("cpu   unavailable (no /proc/thread-self/stat)"),
    }
}
