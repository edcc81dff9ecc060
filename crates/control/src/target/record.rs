//! Recording the thesis's target movement (§4.6) on any [`Robot`].
//!
//! [`sine_commands`] gives the joint sines (120 commands per 4 s loop; J1 a cosine from 95 %,
//! J2 a sine from 50 %, one period per loop, 90° apart; J3 and J4 two sine periods per loop
//! from 50 %; amplitude 45 % around 50 %). [`record_target`] settles at the first command,
//! plays the loops, keeps the last loop's pixels, closes the loop (§4.6: the last 5 points
//! moved toward the start by 1, 2, … 5 px on both axes, or a smooth blend) and extends it to
//! 5 loops = 600 points. [`replay_mse`] replays the sines and scores each replay with numpy's
//! `mean((y_a − y_d)²)` over the 600 × 2 array.

use purkinje_core::metrics::mse_px2;
use purkinje_core::{Joints, Pixel, Robot, RobotError};
use serde::{Deserialize, Serialize};

/// Commands per loop (4 s at 30 Hz).
pub const COMMANDS_PER_LOOP: usize = 120;
/// Amplitude of every joint sine, in %.
pub const SINE_AMPLITUDE_PCT: f64 = 45.0;
/// Centre of every joint sine, in %.
pub const SINE_CENTRE_PCT: f64 = 50.0;

/// The §4.6 joint commands for `loops` loops (120 commands each).
pub fn sine_commands(loops: usize) -> Vec<Joints> {
    (0..loops * COMMANDS_PER_LOOP)
        .map(|k| {
            sine_pose(
                std::f64::consts::TAU * (k % COMMANDS_PER_LOOP) as f64 / COMMANDS_PER_LOOP as f64,
            )
        })
        .collect()
}

/// The §4.6 pose at loop phase `phase` (rad): J1 a cosine, J2 a sine, J3 and J4 two periods.
pub(crate) fn sine_pose(phase: f64) -> Joints {
    let (a, c) = (SINE_AMPLITUDE_PCT, SINE_CENTRE_PCT);
    Joints([
        c + a * phase.cos(),
        c + a * phase.sin(),
        c + a * (2.0 * phase).sin(),
        c + a * (2.0 * phase).sin(),
    ])
}

/// How the recorded loop is closed so that it repeats seamlessly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Closing {
    /// §4.6: the last `points` points each moved toward the first point by 1, 2, …, `points`
    /// px on both axes (never past it).
    Thesis,
    /// A smooth blend: the last `points` points shifted by a smoothstep fraction of the gap,
    /// so the last point lands one typical step before the first.
    Blend,
    /// Leave the loop as recorded.
    None,
}

/// How [`record_target`] records the target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// Ticks to settle at the first command before playing (default 150 = 5 s).
    pub settle_ticks: u64,
    /// Loops played while recording; the last one becomes the target (default 5).
    pub loops_played: usize,
    /// Loops in the extended target (default 5 → 600 points).
    pub loops_extended: usize,
    /// How the recorded loop is closed (default the thesis's).
    pub closing: Closing,
    /// Points changed by the closing (default 5).
    pub closing_points: usize,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            settle_ticks: 150,
            loops_played: 5,
            loops_extended: 5,
            closing: Closing::Thesis,
            closing_points: 5,
        }
    }
}

/// Why the target could not be recorded or replayed on the robot.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The robot stopped.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A count that must be at least one is zero.
    #[error("{field} must be at least 1, got 0")]
    Zero {
        /// Which setting.
        field: &'static str,
    },
    /// The closing changes more points than a loop has.
    #[error("closing_points {points} must be below the loop length {loop_len}")]
    ClosingTooLong {
        /// Points requested.
        points: usize,
        /// Points per loop.
        loop_len: usize,
    },
    /// The camera never saw the ball during a movement.
    #[error("the camera never saw the ball during the {what}")]
    NeverSeen {
        /// Which movement.
        what: &'static str,
    },
    /// The target and the commands do not have the same length.
    #[error("target has {target} points but {commands} commands")]
    LengthMismatch {
        /// Target points.
        target: usize,
        /// Commands.
        commands: usize,
    },
}

/// A recorded target movement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetRecording {
    /// The target y_d(t): the closed loop repeated `loops_extended` times, in px.
    pub target_px: Vec<Pixel>,
    /// The joint commands that produce it (the sines over `loops_extended` loops), in %.
    pub commands: Vec<Joints>,
    /// The last recorded loop before closing, in px.
    pub raw_loop_px: Vec<Pixel>,
    /// Distance from the recorded loop's last point to its first, before closing, in px.
    pub gap_before_px: f64,
    /// The same distance after closing (the gap left), in px.
    pub gap_after_px: f64,
    /// All pixels seen while recording (every loop played), in px.
    pub recorded_px: Vec<Pixel>,
}

/// Holds `commands[0]` for `settle_ticks`, then plays `commands` and returns one pixel per
/// command; ticks where the ball is not seen keep the last valid detection (the settle's
/// last detection before the first).
pub fn play_and_record<R: Robot + ?Sized>(
    robot: &mut R,
    commands: &[Joints],
    settle_ticks: u64,
) -> Result<Vec<Pixel>, RecordError> {
    let Some(first) = commands.first() else {
        return Ok(Vec::new());
    };
    let mut last: Option<Pixel> = None;
    for _ in 0..settle_ticks {
        let obs = robot.step(*first)?;
        if obs.pixel.is_some() {
            last = obs.pixel;
        }
    }
    let mut seen = Vec::with_capacity(commands.len());
    for c in commands {
        let obs = robot.step(*c)?;
        if obs.pixel.is_some() {
            last = obs.pixel;
        }
        seen.push(last);
    }
    // leading unseen ticks with no earlier detection take the first detection
    let Some(first_seen) = seen.iter().flatten().next().copied() else {
        return Err(RecordError::NeverSeen { what: "movement" });
    };
    Ok(seen.into_iter().map(|p| p.unwrap_or(first_seen)).collect())
}

/// Closes a loop: returns the changed loop.
pub fn close_loop(loop_px: &[Pixel], closing: Closing, points: usize) -> Vec<Pixel> {
    let mut out = loop_px.to_vec();
    let n = out.len();
    if n < 2 || points == 0 || points >= n {
        return out;
    }
    let start = out[0];
    match closing {
        Closing::None => {}
        Closing::Thesis => {
            for k in 1..=points {
                let i = n - points - 1 + k;
                let shift = k as f64;
                let p = &mut out[i];
                let dx = start.x - p.x;
                let dy = start.y - p.y;
                p.x += dx.signum() * shift.min(dx.abs());
                p.y += dy.signum() * shift.min(dy.abs());
            }
        }
        Closing::Blend => {
            let last = out[n - 1];
            // where the last point should be: one typical step before the first
            let step = Pixel::new(out[1].x - start.x, out[1].y - start.y);
            let want = Pixel::new(start.x - step.x, start.y - step.y);
            let gap = Pixel::new(want.x - last.x, want.y - last.y);
            for k in 1..=points {
                let i = n - points - 1 + k;
                let s = k as f64 / points as f64;
                let w = s * s * (3.0 - 2.0 * s);
                out[i].x += w * gap.x;
                out[i].y += w * gap.y;
            }
        }
    }
    out
}

/// Records the target movement on `robot` as §4.6 describes.
pub fn record_target<R: Robot + ?Sized>(
    robot: &mut R,
    config: &TargetConfig,
) -> Result<TargetRecording, RecordError> {
    if config.loops_played == 0 {
        return Err(RecordError::Zero { field: "loops_played" });
    }
    if config.loops_extended == 0 {
        return Err(RecordError::Zero { field: "loops_extended" });
    }
    if config.closing_points >= COMMANDS_PER_LOOP {
        return Err(RecordError::ClosingTooLong {
            points: config.closing_points,
            loop_len: COMMANDS_PER_LOOP,
        });
    }
    let commands = sine_commands(config.loops_played);
    let recorded = play_and_record(robot, &commands, config.settle_ticks)?;
    let raw_loop = recorded[recorded.len() - COMMANDS_PER_LOOP..].to_vec();
    let closed = close_loop(&raw_loop, config.closing, config.closing_points);
    let gap = |l: &[Pixel]| l[l.len() - 1].distance(&l[0]);
    let target_px: Vec<Pixel> =
        (0..config.loops_extended).flat_map(|_| closed.iter().copied()).collect();
    Ok(TargetRecording {
        gap_before_px: gap(&raw_loop),
        gap_after_px: gap(&closed),
        raw_loop_px: raw_loop,
        commands: sine_commands(config.loops_extended),
        target_px,
        recorded_px: recorded,
    })
}

/// Replays the target's commands `repeats` times (each time settling `settle_ticks` at the
/// first command, which doubles as the rest between movements) and returns each replay's
/// MSE against the target, in px².
pub fn replay_mse<R: Robot + ?Sized>(
    robot: &mut R,
    target: &TargetRecording,
    repeats: usize,
    settle_ticks: u64,
) -> Result<Vec<f64>, RecordError> {
    if target.target_px.len() != target.commands.len() {
        return Err(RecordError::LengthMismatch {
            target: target.target_px.len(),
            commands: target.commands.len(),
        });
    }
    let mut out = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let played = play_and_record(robot, &target.commands, settle_ticks)?;
        out.push(mse_px2(&played, &target.target_px));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sines_follow_section_4_6() {
        let c = sine_commands(2);
        assert_eq!(c.len(), 240);
        assert!((c[0][0] - 95.0).abs() < 1e-12);
        assert!(c[0].0[1..].iter().all(|v| (v - 50.0).abs() < 1e-12));
        // J2 peaks a quarter loop in, J3/J4 an eighth
        assert!((c[30][1] - 95.0).abs() < 1e-9);
        assert!((c[15][2] - 95.0).abs() < 1e-9);
        assert_eq!(c[5], c[125]);
        assert!(c.iter().all(|j| j.0.iter().all(|v| (5.0..=95.0).contains(v))));
    }

    #[test]
    fn thesis_closing_moves_the_last_points_toward_the_start() {
        let mut l: Vec<Pixel> = (0..20).map(|i| Pixel::new(i as f64, 0.0)).collect();
        l[19] = Pixel::new(40.0, 30.0);
        let closed = close_loop(&l, Closing::Thesis, 5);
        assert_eq!(closed[..14], l[..14]);
        assert_eq!(closed[19], Pixel::new(35.0, 25.0));
        assert_eq!(closed[15], Pixel::new(14.0, 0.0)); // 15 → 14 (1 px), y already at start
        assert!(closed[19].distance(&closed[0]) < l[19].distance(&l[0]));
    }

    #[test]
    fn blend_closing_ends_one_step_before_the_start() {
        let mut l: Vec<Pixel> = (0..20).map(|i| Pixel::new(i as f64, 0.0)).collect();
        l[19] = Pixel::new(40.0, 30.0);
        let closed = close_loop(&l, Closing::Blend, 5);
        assert!(closed[19].distance(&Pixel::new(-1.0, 0.0)) < 1e-9);
    }

    #[test]
    fn mse_is_numpy_mean_over_both_coordinates() {
        let a = [Pixel::new(0.0, 0.0), Pixel::new(1.0, 1.0)];
        let b = [Pixel::new(2.0, 0.0), Pixel::new(1.0, 3.0)];
        assert!((mse_px2(&a, &b) - 2.0).abs() < 1e-12);
    }
}
