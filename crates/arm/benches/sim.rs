//! Simulator speed: simulated seconds per wall second for one arm.
//!
//! One iteration simulates 10 s (300 ticks of the PID + 12 000 fine plant steps + 300 camera
//! frames); criterion's time per iteration T gives the real-time factor 10 s / T.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use purkinje_arm::SimArm;
use purkinje_control::target::sine_commands;
use purkinje_core::Robot;

fn bench_sim(c: &mut Criterion) {
    let commands = sine_commands(3); // 3 loops = 360 ticks, 300 used
    let mut group = c.benchmark_group("sim_arm");
    group.throughput(Throughput::Elements(300));
    group.bench_function("10_s_of_sines_with_camera", |b| {
        let mut arm = SimArm::default_with_seed(1);
        b.iter(|| {
            for cmd in &commands[..300] {
                black_box(arm.step(*cmd).ok());
            }
        })
    });
    group.bench_function("10_s_plant_only", |b| {
        let mut arm = SimArm::default_with_seed(1);
        let valves = [[450.0, 350.0], [350.0, 450.0], [420.0, 380.0], [380.0, 420.0]];
        b.iter(|| {
            for k in 0..300u32 {
                let v = if k % 60 < 30 { valves } else { valves.map(|[a, b]| [b, a]) };
                arm.advance_with_valves(black_box(v), 40);
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
