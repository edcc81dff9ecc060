//! Hot paths of the real-robot driver: parsing one 13-joint sensory packet (100 Hz), filtering
//! it, and one control tick's PID + valve packet formatting (30 Hz). The budgets are the
//! protocol's periods: 10 ms per sensory packet, 33 ms per control tick.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use purkinje_affetto::filter::StateEstimator;
use purkinje_affetto::protocol::{
    AFFETTO_DOF, JointReading, SensoryPacket, format_sensory, format_valve_command, parse_sensory,
};
use purkinje_arm::AffettoPid;
use purkinje_core::Joints;

fn packet() -> String {
    format_sensory(&SensoryPacket {
        joints: (0..AFFETTO_DOF)
            .map(|i| JointReading {
                q_pct: 37.25 + i as f64,
                pa_kpa: 401.5 - i as f64,
                pb_kpa: 388.25 + i as f64,
            })
            .collect(),
    })
}

fn bench(c: &mut Criterion) {
    let text = packet();
    c.bench_function("parse_sensory_13_joints", |b| {
        b.iter(|| parse_sensory(black_box(text.as_bytes()), AFFETTO_DOF))
    });
    let parsed = parse_sensory(text.as_bytes(), AFFETTO_DOF).unwrap_or_default();
    let mut est = StateEstimator::new(AFFETTO_DOF, 5, 100.0);
    c.bench_function("filter_update_13_joints", |b| b.iter(|| est.update(black_box(&parsed))));
    let mut pid = AffettoPid::affetto_arm();
    let active = [2usize, 3, 4, 5];
    c.bench_function("control_tick_pid_and_format", |b| {
        b.iter(|| {
            let v = pid.update(
                black_box(&Joints([60.0, 40.0, 55.0, 45.0])),
                &Joints::splat(0.0),
                black_box(&Joints([50.0, 50.0, 50.0, 50.0])),
                &Joints::splat(0.0),
            );
            let mut all = [[0.0; 2]; AFFETTO_DOF];
            for (i, &j) in active.iter().enumerate() {
                all[j] = v[i];
            }
            format_valve_command(&all)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
