//! The babbled workspace (Algorithm 1's timing over uniform random commands), generic over any
//! [`Robot`]: `purkinje sim workspace` and the workspace/redundancy calibration.
//!
//! Babbling proper (datasets, modes) lives in the control crate; this is the small loop the
//! simulator needs to be measured.

use purkinje_core::seed::rng_for;
use purkinje_core::units::{CM_PER_PX, CMD_MAX_PCT, CMD_MIN_PCT};
use purkinje_core::{HoldTiming, Joints, N_JOINTS, Pixel, Robot, RobotError, hold_and_read};
use rand::RngExt as _;
use serde::{Deserialize, Serialize};

/// One babbled posture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorkspaceSample {
    /// The command held, in %.
    pub command: Joints,
    /// The joint reading at the end of the hold, in %.
    pub achieved: Joints,
    /// The last valid detection of the read window (`None`: never seen).
    pub pixel: Option<Pixel>,
}

/// Bounding box of the seen pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extent {
    /// Smallest x, in px.
    pub min_x_px: f64,
    /// Largest x, in px.
    pub max_x_px: f64,
    /// Smallest y, in px.
    pub min_y_px: f64,
    /// Largest y, in px.
    pub max_y_px: f64,
    /// max − min of x, in px.
    pub width_px: f64,
    /// max − min of y, in px.
    pub height_px: f64,
    /// Width in cm (× 0.087 cm/px).
    pub width_cm: f64,
    /// Height in cm.
    pub height_cm: f64,
}

impl Extent {
    /// The bounding box of `pixels` (`None` when empty).
    pub fn of(pixels: impl IntoIterator<Item = Pixel>) -> Option<Extent> {
        let mut it = pixels.into_iter();
        let p0 = it.next()?;
        let (mut x0, mut x1, mut y0, mut y1) = (p0.x, p0.x, p0.y, p0.y);
        for p in it {
            x0 = x0.min(p.x);
            x1 = x1.max(p.x);
            y0 = y0.min(p.y);
            y1 = y1.max(p.y);
        }
        Some(Extent {
            min_x_px: x0,
            max_x_px: x1,
            min_y_px: y0,
            max_y_px: y1,
            width_px: x1 - x0,
            height_px: y1 - y0,
            width_cm: (x1 - x0) * CM_PER_PX,
            height_cm: (y1 - y0) * CM_PER_PX,
        })
    }
}

/// Uniform 5–95 % commands, held with Algorithm 1's timing: `points` samples, homing and
/// resting every `timing.rest_every` samples. Commands are drawn from stream
/// `"sim.workspace"` of `seed`.
pub fn sample_workspace<R: Robot + ?Sized>(
    robot: &mut R,
    points: usize,
    timing: &HoldTiming,
    seed: u64,
) -> Result<Vec<WorkspaceSample>, RobotError> {
    let mut rng = rng_for(seed, "sim.workspace", 0);
    let mut out = Vec::with_capacity(points);
    for k in 0..points {
        if k > 0 && timing.rest_every > 0 && (k as u64).is_multiple_of(timing.rest_every) {
            robot.home(timing.rest_ticks.max(1))?;
        }
        let mut command = Joints::home();
        for i in 0..N_JOINTS {
            command[i] = rng.random_range(CMD_MIN_PCT..=CMD_MAX_PCT);
        }
        let reading = hold_and_read(robot, command, timing)?;
        out.push(WorkspaceSample {
            command,
            achieved: reading.last.joints_pct,
            pixel: reading.seen.and_then(|o| o.pixel),
        });
    }
    Ok(out)
}

/// Pairs of samples whose pixels lie within `max_px` of each other while some joint differs
/// by more than `min_joint_diff_pct` (achieved angles): the arm's redundancy.
pub fn redundant_pairs(samples: &[WorkspaceSample], max_px: f64, min_joint_diff_pct: f64) -> usize {
    let seen: Vec<(Pixel, Joints)> =
        samples.iter().filter_map(|s| s.pixel.map(|p| (p, s.achieved))).collect();
    let mut count = 0;
    for (i, (p, q)) in seen.iter().enumerate() {
        for (p2, q2) in &seen[i + 1..] {
            if p.distance(p2) <= max_px && q.max_abs_diff(q2) > min_joint_diff_pct {
                count += 1;
            }
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extent_of_points() {
        let e = Extent::of([Pixel::new(1.0, 5.0), Pixel::new(11.0, 2.0)]).unwrap();
        assert_eq!((e.width_px, e.height_px), (10.0, 3.0));
        assert!((e.width_cm - 0.87).abs() < 1e-12);
        assert!(Extent::of(std::iter::empty()).is_none());
    }
}
