//! Static reaching (thesis §4.4, Figures 4.5–4.6): command the model's joint angles for each
//! target pixel with Algorithm 1's timing and measure how far the reached pixel lies from the
//! target.

use std::path::Path;

use serde::{Deserialize, Serialize};

use purkinje_core::io::{IoError, Table};
use purkinje_core::units::CM_PER_PX;
use purkinje_core::{HoldTiming, Joints, Pixel, Robot, RobotError, hold_and_read};

use crate::model::{IkContext, IkModel};

/// One target and what the robot reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReachPair {
    /// The desired pixel.
    pub target: Pixel,
    /// The command sent (the model's output, clamped to 5–95 %).
    pub command: Joints,
    /// The last valid detection of the hold's read window (`None`: the ball was not seen).
    pub reached: Option<Pixel>,
    /// Distance reached–target in px (`None` when not seen).
    pub error_px: Option<f64>,
}

/// Static reaching errors over all targets whose end-effector was seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReachReport {
    /// Every target in order.
    pub pairs: Vec<ReachPair>,
    /// Targets whose reached position was seen.
    pub seen: usize,
    /// Targets whose reached position was never seen in the read window.
    pub lost: usize,
    /// Mean distance reached–target, px.
    pub mean_error_px: f64,
    /// Standard deviation of that distance (ddof 0), px.
    pub std_error_px: f64,
    /// Mean distance in cm (× 0.087 cm/px).
    pub mean_error_cm: f64,
    /// Standard deviation in cm.
    pub std_error_cm: f64,
}

impl ReachReport {
    /// Writes the pairs as CSV (`target_x,target_y,reached_x,reached_y,error_px,cmd_j1..4`;
    /// NaN where the ball was not seen), for a plot like Figure 4.6.
    pub fn write_csv(&self, path: &Path) -> Result<(), IoError> {
        let mut t = Table::new([
            "target_x",
            "target_y",
            "reached_x",
            "reached_y",
            "error_px",
            "cmd_j1",
            "cmd_j2",
            "cmd_j3",
            "cmd_j4",
        ]);
        for p in &self.pairs {
            let r = p.reached.unwrap_or(Pixel::new(f64::NAN, f64::NAN));
            let mut row = vec![p.target.x, p.target.y, r.x, r.y, p.error_px.unwrap_or(f64::NAN)];
            row.extend_from_slice(&p.command.0);
            t.rows.push(row);
        }
        t.write_csv(path)
    }
}

/// Commands `model`'s output for every target (holding each `timing.hold_ticks`, going home
/// and resting every `timing.rest_every` targets, as Algorithm 1) and reports the distances.
/// `progress(done, total)` is called after each target.
pub fn static_reaching<R: Robot + ?Sized>(
    robot: &mut R,
    model: &IkModel,
    targets: &[Pixel],
    timing: &HoldTiming,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ReachReport, RobotError> {
    let mut pairs = Vec::with_capacity(targets.len());
    let mut prev_pixel = targets.first().copied().unwrap_or_default();
    for (i, &target) in targets.iter().enumerate() {
        if i > 0 && timing.rest_every > 0 && (i as u64).is_multiple_of(timing.rest_every) {
            robot.home(timing.rest_ticks.max(1))?;
        }
        let ctx = IkContext { prev_joints: robot.last_command(), prev_pixel };
        let command = model.joints_given(target, &ctx).clamped_command();
        let reading = hold_and_read(robot, command, timing)?;
        let reached = reading.seen.and_then(|o| o.pixel);
        if let Some(p) = reached {
            prev_pixel = p;
        }
        pairs.push(ReachPair {
            target,
            command,
            reached,
            error_px: reached.map(|p| p.distance(&target)),
        });
        progress(i + 1, targets.len());
    }
    let errors: Vec<f64> = pairs.iter().filter_map(|p| p.error_px).collect();
    let n = errors.len();
    let (mean, std) = if n == 0 {
        (f64::NAN, f64::NAN)
    } else {
        let mean = errors.iter().sum::<f64>() / n as f64;
        (mean, (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n as f64).sqrt())
    };
    Ok(ReachReport {
        seen: n,
        lost: pairs.len() - n,
        pairs,
        mean_error_px: mean,
        std_error_px: std,
        mean_error_cm: mean * CM_PER_PX,
        std_error_cm: std * CM_PER_PX,
    })
}
