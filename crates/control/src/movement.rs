//! Playing one movement on any [`Robot`]: settle at the first command, play T commands at
//! 30 Hz recording y_a(t) and θ_a(t), then rest. A tick whose ball was not seen keeps the last
//! valid detection (counted in [`MovementRecord::lost_ticks`]).

use purkinje_core::{Joints, Observation, Pixel, Robot, RobotError};
use serde::{Deserialize, Serialize};

/// Timing around one movement, in 30 Hz ticks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MovementTiming {
    /// Ticks the first command is held before the movement starts, so the arm settles at the
    /// starting point (default 60 = 2 s, the babbling hold; §4.7 "allowed to settle").
    pub settle_ticks: u64,
    /// Ticks of rest after the movement, holding the last command (default 150 = 5 s, §4.7).
    pub rest_ticks: u64,
}

impl Default for MovementTiming {
    fn default() -> Self {
        Self { settle_ticks: 60, rest_ticks: 150 }
    }
}

/// What one movement recorded.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MovementRecord {
    /// The commands sent, one per tick, after clamping to 5–95 %.
    pub commands: Vec<Joints>,
    /// θ_a(t): measured joint angles at the end of each tick, in %.
    pub joints_pct: Vec<Joints>,
    /// y_a(t): end-effector pixel at the end of each tick (last valid detection when lost).
    pub pos_px: Vec<Pixel>,
    /// Ticks whose ball was not seen.
    pub lost_ticks: usize,
}

/// What drives one movement: the command of each tick, computed just before the tick (an
/// online learner changes it as it goes), and what each tick observed.
pub trait Policy {
    /// The command for tick `t` (clamped to 5–95 % before it is sent). Tick 0's command is
    /// asked for once and also held during the settle.
    fn command(&mut self, t: usize) -> Joints;

    /// After tick `t`: the observation and the pixel actually used (a lost detection
    /// replaced by the last seen one).
    fn observed(&mut self, _t: usize, _obs: &Observation, _y_a: Pixel) {}
}

/// A fixed list of commands.
#[derive(Debug, Clone, Copy)]
pub struct Commands<'a>(pub &'a [Joints]);

impl Policy for Commands<'_> {
    fn command(&mut self, t: usize) -> Joints {
        self.0[t]
    }
}

/// Plays a movement of `ticks` ticks driven by `policy`.
///
/// The first command is computed once, held for `timing.settle_ticks`, then sent again as
/// tick 0. After the last tick the last command is held for `timing.rest_ticks`.
pub fn play_policy<R, P>(
    robot: &mut R,
    ticks: usize,
    timing: &MovementTiming,
    policy: &mut P,
) -> Result<MovementRecord, RobotError>
where
    R: Robot + ?Sized,
    P: Policy + ?Sized,
{
    let mut rec = MovementRecord {
        commands: Vec::with_capacity(ticks),
        joints_pct: Vec::with_capacity(ticks),
        pos_px: Vec::with_capacity(ticks),
        lost_ticks: 0,
    };
    if ticks == 0 {
        return Ok(rec);
    }
    let first = policy.command(0).clamped_command();
    let mut last_seen: Option<Pixel> = None;
    for _ in 0..timing.settle_ticks {
        let obs = robot.step(first)?;
        if obs.pixel.is_some() {
            last_seen = obs.pixel;
        }
    }
    for t in 0..ticks {
        let cmd = if t == 0 { first } else { policy.command(t).clamped_command() };
        let obs = robot.step(cmd)?;
        let px = match obs.pixel {
            Some(p) => {
                last_seen = Some(p);
                p
            }
            None => {
                rec.lost_ticks += 1;
                // never seen yet: the previous recorded point, else the origin (counted as lost)
                last_seen.or_else(|| rec.pos_px.last().copied()).unwrap_or_default()
            }
        };
        rec.commands.push(cmd);
        rec.joints_pct.push(obs.joints_pct);
        rec.pos_px.push(px);
        policy.observed(t, &obs, px);
    }
    if timing.rest_ticks > 0 {
        robot.rest(timing.rest_ticks)?;
    }
    Ok(rec)
}

/// Plays a fixed list of commands (see [`play_policy`]).
pub fn play<R: Robot + ?Sized>(
    robot: &mut R,
    commands: &[Joints],
    timing: &MovementTiming,
) -> Result<MovementRecord, RobotError> {
    play_policy(robot, commands.len(), timing, &mut Commands(commands))
}

/// The lag (in ticks, 0..=max_lag) that best aligns y_a with y_d: the δ minimising the mean of
/// ‖y_a(t+δ) − y_d(t)‖² over t with t+δ < T. A plant that trails the target by d ticks gives d.
pub fn estimate_lag_ticks(actual: &[Pixel], desired: &[Pixel], max_lag: usize) -> usize {
    let n = actual.len().min(desired.len());
    let mut best = (0, f64::INFINITY);
    for lag in 0..=max_lag.min(n.saturating_sub(1)) {
        let m = n - lag;
        let s: f64 = (0..m)
            .map(|t| {
                let (a, d) = (actual[t + lag], desired[t]);
                (a.x - d.x).powi(2) + (a.y - d.y).powi(2)
            })
            .sum::<f64>()
            / m as f64;
        if s < best.1 {
            best = (lag, s);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Joints jump to the command; the pixel is (J1, J2); every 3rd tick the ball is lost.
    struct Blink {
        tick: u64,
        last: Joints,
    }
    impl Robot for Blink {
        fn step(&mut self, c: Joints) -> Result<Observation, RobotError> {
            self.last = c.clamped_command();
            self.tick += 1;
            let pixel =
                (!self.tick.is_multiple_of(3)).then_some(Pixel::new(self.last[0], self.last[1]));
            Ok(Observation { tick: self.tick, joints_pct: self.last, pixel, depth_mm: None })
        }
        fn tick(&self) -> u64 {
            self.tick
        }
        fn last_command(&self) -> Joints {
            self.last
        }
        fn name(&self) -> &str {
            "blink"
        }
    }

    #[test]
    fn settles_plays_rests_and_keeps_last_detection() {
        let mut r = Blink { tick: 0, last: Joints::home() };
        let cmds: Vec<Joints> =
            (0..10).map(|i| Joints([10.0 + i as f64, 20.0, 50.0, 50.0])).collect();
        let timing = MovementTiming { settle_ticks: 4, rest_ticks: 5 };
        let rec = play(&mut r, &cmds, &timing).unwrap();
        assert_eq!(r.tick(), 4 + 10 + 5);
        assert_eq!(rec.commands, cmds);
        // movement ticks are robot ticks 5..=14; lost at 6, 9, 12
        assert_eq!(rec.lost_ticks, 3);
        assert_eq!(rec.pos_px[1], rec.pos_px[0]); // tick 6 lost: keeps tick 5's detection
        assert_eq!(rec.pos_px[2], Pixel::new(12.0, 20.0));
    }

    #[test]
    fn commands_are_clamped() {
        let mut r = Blink { tick: 0, last: Joints::home() };
        let rec = play(&mut r, &[Joints::splat(200.0)], &MovementTiming::default()).unwrap();
        assert_eq!(rec.commands[0], Joints::splat(95.0));
    }

    #[test]
    fn lag_estimate_finds_a_pure_delay() {
        let d: Vec<Pixel> = (0..300)
            .map(|t| Pixel::new((t as f64 * 0.1).sin() * 50.0, (t as f64 * 0.07).cos() * 30.0))
            .collect();
        let a: Vec<Pixel> = (0..300usize).map(|t| d[t.saturating_sub(7)]).collect();
        assert_eq!(estimate_lag_ticks(&a, &d, 20), 7);
        assert_eq!(estimate_lag_ticks(&d, &d, 20), 0);
    }
}
