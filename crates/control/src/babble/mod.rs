//! Motor babbling on any [`Robot`]: gather (joint command → end-effector pixel) samples.
//!
//! Four [`BabbleMode`]s:
//!
//! - [`BabbleMode::Uniform`], Algorithm 1 (thesis §4.2): every joint gets a uniform random
//!   command in 5–95 %, held for 2 s (60 ticks); the sample is the last valid detection of
//!   the final second (a sample whose ball was never seen is kept, marked invalid); every 50
//!   samples the robot goes home and rests 5 s.
//! - [`BabbleMode::Step`], Tan et al. 2022's step-limited exploration: each joint moves by a
//!   random 3–10 % of its range (random sign) from the previous sample's command, reflected
//!   at the 5/95 % limits; same hold, reading and rests as Algorithm 1.
//! - [`BabbleMode::Continuous`] (the thesis's future work): every joint follows smooth
//!   random movements between uniform random waypoints (a cosine ease over 1–3 s per
//!   segment, so the arm never settles), and every tick is recorded; the same home-and-rest
//!   every 50 × 60 ticks (100 s). The samples are consecutive ticks, the sequences the
//!   open/closed-loop mappings (eq. 2.2–2.3) need.
//! - [`BabbleMode::Goal`], goal babbling (Rolf, Steil & Gienger 2010): goals move along
//!   straight paths `x*_i = x*_s + (i/L)(x*_e − x*_s)` between points drawn uniformly in a
//!   goal box in the image; the command is the online inverse estimate plus a slowly varying
//!   linear perturbation, `q = clamp(g(x*) + e₀ + A(2u* − 1), min_pct, max_pct)`, where `g`
//!   is a local-linear map on radial-basis units over the box; each reached pixel `x`
//!   trains `g(x) ← g(x) + η w (q − g(x))` with the weight
//!   `w = ½(1 + cos ∠(Δx*, Δx)) · r/(r + r̄)`, `r = ‖Δx‖/‖Δq‖` (direction times
//!   efficiency); every few paths one sample commands home, learned with `w = 1` as the
//!   anchor. Same hold, reading and rests as Algorithm 1, so equal sample counts are equal
//!   robot time. The equations in full are in [`goal`].

use rand::RngExt as _;

use purkinje_core::seed::{ChaCha8Rng, derive_seed, rng};
use purkinje_core::units::TICK_S;
use purkinje_core::{HoldTiming, Joints, N_JOINTS, Observation, Robot, RobotError, hold_and_read};

use crate::dataset::{Dataset, Provenance, Sample};

pub(crate) mod config;
pub mod goal;

pub use config::{BabbleConfig, BabbleConfigError, BabbleMode, ParseModeError};

/// Why babbling stopped.
#[derive(Debug, thiserror::Error)]
pub enum BabbleError {
    /// The config breaks a rule.
    #[error("invalid babbling config: {0}")]
    Config(#[from] BabbleConfigError),
    /// The robot failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

fn sample_from(command: Joints, obs: &Observation, seen: bool) -> Sample {
    Sample {
        tick: obs.tick,
        time_s: obs.tick as f64 * TICK_S,
        commanded: command,
        achieved: obs.joints_pct,
        pixel: if seen { obs.pixel } else { None },
        depth_mm: if seen { obs.depth_mm } else { None },
    }
}

/// Reflects `v` into `[lo, hi]` (mirror at the limits).
fn reflect(mut v: f64, lo: f64, hi: f64) -> f64 {
    for _ in 0..4 {
        if v > hi {
            v = 2.0 * hi - v;
        } else if v < lo {
            v = 2.0 * lo - v;
        } else {
            break;
        }
    }
    v.clamp(lo, hi)
}

/// Babbles `config.points` samples on `robot`, seeded; `progress(done, total)` is called after
/// every sample. Same robot state, config and seed give the same commands.
pub fn babble<R: Robot + ?Sized>(
    robot: &mut R,
    config: &BabbleConfig,
    seed: u64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Dataset, BabbleError> {
    config.check()?;
    let mut r = rng(derive_seed(seed, "babble", 0));
    let samples = match config.mode {
        BabbleMode::Uniform | BabbleMode::Step => held(robot, config, &mut r, progress)?,
        BabbleMode::Continuous => continuous(robot, config, &mut r, progress)?,
        BabbleMode::Goal => goal::goal(robot, config, &mut r, progress)?,
    };
    Ok(Dataset {
        samples,
        provenance: Some(Provenance {
            robot: robot.name().to_string(),
            config: config.clone(),
            seed,
        }),
    })
}

/// Algorithm 1 and the step-limited mode: a command per sample, held and read.
fn held<R: Robot + ?Sized>(
    robot: &mut R,
    config: &BabbleConfig,
    r: &mut ChaCha8Rng,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<Sample>, RobotError> {
    let (total, timing) = (config.points, config.timing);
    let (lo, hi) = (config.min_pct, config.max_pct);
    let mut samples = Vec::with_capacity(total);
    let mut command = Joints::home();
    for i in 0..total {
        rest_if_due(robot, &timing, i)?;
        for j in 0..N_JOINTS {
            command[j] = match config.mode {
                BabbleMode::Step => {
                    let size = r.random_range(config.step_min_pct..=config.step_max_pct);
                    let sign = if r.random_bool(0.5) { 1.0 } else { -1.0 };
                    reflect(command[j] + sign * size, lo, hi)
                }
                _ => r.random_range(lo..=hi),
            };
        }
        samples.push(hold_sample(robot, command.clamped_command(), &timing)?.0);
        progress(i + 1, total);
    }
    Ok(samples)
}

/// Algorithm 1's rest: home and `rest_ticks` of rest before every `rest_every`-th sample.
fn rest_if_due<R: Robot + ?Sized>(
    robot: &mut R,
    timing: &HoldTiming,
    i: usize,
) -> Result<(), RobotError> {
    if i > 0 && timing.rest_every > 0 && (i as u64).is_multiple_of(timing.rest_every) {
        robot.home(timing.rest_ticks.max(1))?;
    }
    Ok(())
}

/// One held sample (Algorithm 1): `command` held and read; the sample, and the observation it
/// was read from when the ball was seen.
fn hold_sample<R: Robot + ?Sized>(
    robot: &mut R,
    command: Joints,
    timing: &HoldTiming,
) -> Result<(Sample, Option<Observation>), RobotError> {
    let reading = hold_and_read(robot, command, timing)?;
    let sample = match &reading.seen {
        Some(obs) => sample_from(command, obs, true),
        None => sample_from(command, &reading.last, false),
    };
    Ok((sample, reading.seen))
}

/// Continuous babbling: smooth random segments per joint, every tick a sample.
fn continuous<R: Robot + ?Sized>(
    robot: &mut R,
    config: &BabbleConfig,
    r: &mut ChaCha8Rng,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<Sample>, RobotError> {
    let (total, timing) = (config.points, config.timing);
    let (lo, hi) = (config.min_pct, config.max_pct);
    let mut samples = Vec::with_capacity(total);
    let rest_period = timing.rest_every.saturating_mul(timing.hold_ticks);
    // per joint: segment start, end, length and position in it
    let mut from = Joints::home();
    let mut to = Joints::home();
    let mut len = [1u64; N_JOINTS];
    let mut at = [1u64; N_JOINTS];
    let mut since_rest = 0u64;
    for i in 0..total {
        if rest_period > 0 && since_rest == rest_period {
            robot.home(timing.rest_ticks.max(1))?;
            since_rest = 0;
            from = Joints::home();
            to = Joints::home();
            at = len;
        }
        let mut command = Joints::home();
        for j in 0..N_JOINTS {
            if at[j] >= len[j] {
                from[j] = to[j];
                to[j] = r.random_range(lo..=hi);
                len[j] = r.random_range(config.segment_min_ticks..=config.segment_max_ticks);
                at[j] = 0;
            }
            at[j] += 1;
            let s = at[j] as f64 / len[j] as f64;
            let ease = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
            command[j] = from[j] + (to[j] - from[j]) * ease;
        }
        let command = command.clamped_command();
        let obs = robot.step(command)?;
        since_rest += 1;
        samples.push(sample_from(command, &obs, true));
        progress(i + 1, total);
    }
    Ok(samples)
}

#[cfg(test)]
mod tests {
    use super::*;
    use purkinje_core::{HoldTiming, Pixel};

    /// A 2-link planar arm whose joints jump to the command; J3, J4 do not move the hand.
    /// Every 7th tick the camera misses the ball.
    struct Planar {
        tick: u64,
        last: Joints,
        blind: bool,
    }

    impl Robot for Planar {
        fn step(&mut self, command: Joints) -> Result<Observation, RobotError> {
            self.last = command.clamped_command();
            self.tick += 1;
            let (a, b) = (self.last[0].to_radians() * 1.8, self.last[1].to_radians() * 1.8);
            let p = Pixel::new(
                300.0 + 150.0 * a.cos() + 100.0 * (a + b).cos(),
                300.0 + 150.0 * a.sin() + 100.0 * (a + b).sin(),
            );
            let seen = !self.blind && !self.tick.is_multiple_of(7);
            Ok(Observation {
                tick: self.tick,
                joints_pct: self.last,
                pixel: seen.then_some(p),
                depth_mm: None,
            })
        }
        fn tick(&self) -> u64 {
            self.tick
        }
        fn last_command(&self) -> Joints {
            self.last
        }
        fn name(&self) -> &str {
            "planar"
        }
    }

    fn planar() -> Planar {
        Planar { tick: 0, last: Joints::home(), blind: false }
    }

    #[test]
    fn uniform_follows_algorithm_1_timing() {
        let mut robot = planar();
        let config = BabbleConfig { points: 120, ..BabbleConfig::default() };
        let mut calls = 0;
        let ds = babble(&mut robot, &config, 3, &mut |done, total| {
            calls += 1;
            assert_eq!(total, 120);
            assert_eq!(done, calls);
        })
        .unwrap();
        assert_eq!(ds.len(), 120);
        // 120 holds of 60 ticks, rests before samples 50 and 100
        assert_eq!(robot.tick(), 120 * 60 + 2 * 150);
        for s in &ds.samples {
            assert!(s.commanded.0.iter().all(|v| (5.0..=95.0).contains(v)));
        }
        // sample 0 is read in ticks 31..=60 (60 is seen: 60 % 7 != 0)
        assert_eq!(ds.samples[0].tick, 60);
        assert_eq!(ds.valid_count(), 120);
        assert_eq!(ds.provenance.as_ref().unwrap().robot, "planar");
    }

    #[test]
    fn unseen_samples_are_kept_and_marked_invalid() {
        let mut robot = Planar { blind: true, ..planar() };
        let ds = babble(
            &mut robot,
            &BabbleConfig { points: 5, ..BabbleConfig::default() },
            1,
            &mut |_, _| {},
        )
        .unwrap();
        assert_eq!((ds.len(), ds.valid_count()), (5, 0));
        assert_eq!(ds.valid_xy().0.rows, 0);
    }

    #[test]
    fn step_mode_moves_each_joint_by_3_to_10_percent() {
        let mut robot = planar();
        let config =
            BabbleConfig { mode: BabbleMode::Step, points: 300, ..BabbleConfig::default() };
        let ds = babble(&mut robot, &config, 5, &mut |_, _| {}).unwrap();
        let mut prev = Joints::home();
        for s in &ds.samples {
            for j in 0..N_JOINTS {
                let d = (s.commanded[j] - prev[j]).abs();
                // reflection can shorten a step, never lengthen it
                assert!(d <= 10.0 + 1e-9, "step {d}");
                assert!((5.0..=95.0).contains(&s.commanded[j]));
            }
            prev = s.commanded;
        }
        let steps: Vec<f64> =
            ds.samples.windows(2).map(|w| (w[1].commanded[0] - w[0].commanded[0]).abs()).collect();
        assert!(steps.iter().filter(|&&d| d >= 3.0 - 1e-9).count() > steps.len() * 8 / 10);
    }

    #[test]
    fn continuous_records_every_tick_smoothly() {
        let mut robot = planar();
        let config =
            BabbleConfig { mode: BabbleMode::Continuous, points: 400, ..BabbleConfig::default() };
        let ds = babble(&mut robot, &config, 9, &mut |_, _| {}).unwrap();
        assert_eq!(ds.len(), 400);
        assert_eq!(robot.tick(), 400);
        let mut max_jump: f64 = 0.0;
        for w in ds.samples.windows(2) {
            assert_eq!(w[1].tick, w[0].tick + 1);
            max_jump = max_jump.max(w[1].commanded.max_abs_diff(&w[0].commanded));
        }
        // 90 % in 30 ticks with a cosine ease: at most 90 * pi / 2 / 30 ≈ 4.7 % per tick
        assert!(max_jump < 4.8, "{max_jump}");
        assert!(ds.valid_count() < 400 && ds.valid_count() > 300);
    }

    #[test]
    fn same_seed_same_dataset() {
        let config = BabbleConfig { mode: BabbleMode::Step, points: 30, ..BabbleConfig::default() };
        let a = babble(&mut planar(), &config, 11, &mut |_, _| {}).unwrap();
        let b = babble(&mut planar(), &config, 11, &mut |_, _| {}).unwrap();
        let c = babble(&mut planar(), &config, 12, &mut |_, _| {}).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.samples, c.samples);
    }

    #[test]
    fn rules_of_the_config() {
        let d = BabbleConfig::default();
        assert!(d.check().is_ok());
        assert!(matches!(
            BabbleConfig { points: 0, ..d.clone() }.check(),
            Err(BabbleConfigError::NoPoints)
        ));
        assert!(matches!(
            BabbleConfig { min_pct: 0.0, ..d.clone() }.check(),
            Err(BabbleConfigError::Range { .. })
        ));
        assert!(matches!(
            BabbleConfig { step_min_pct: 12.0, ..d.clone() }.check(),
            Err(BabbleConfigError::Steps { .. })
        ));
        let timing = HoldTiming { read_window_ticks: 61, ..HoldTiming::default() };
        assert!(matches!(
            BabbleConfig { timing, ..d.clone() }.check(),
            Err(BabbleConfigError::Hold { .. })
        ));
        assert!(matches!(
            BabbleConfig { segment_min_ticks: 0, ..d.clone() }.check(),
            Err(BabbleConfigError::Segments { .. })
        ));
        assert_eq!("STEP".parse::<BabbleMode>().unwrap(), BabbleMode::Step);
        assert!("random".parse::<BabbleMode>().is_err());
    }

    #[test]
    fn reflect_stays_in_range() {
        assert_eq!(reflect(97.0, 5.0, 95.0), 93.0);
        assert_eq!(reflect(2.0, 5.0, 95.0), 8.0);
        assert_eq!(reflect(50.0, 5.0, 95.0), 50.0);
    }
}
