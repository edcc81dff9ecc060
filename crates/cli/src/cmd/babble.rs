//! `purkinje babble`: gather (joint command → end-effector pixel) samples on a robot and save
//! them as a dataset folder (CSV + `.npy`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use purkinje_control::babble::{BabbleConfig, BabbleMode, babble};
use purkinje_core::units::ticks_to_seconds;
use serde::Serialize;

use super::robot_args::RobotArgs;
use crate::output::Output;

/// Arguments of `purkinje babble`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Samples to record (the thesis used 2000; for `continuous`, ticks at 30 Hz).
    #[arg(long, value_name = "N", default_value_t = 2000)]
    pub points: usize,
    /// uniform: Algorithm 1 (random 5–95 %, hold 2 s, read the last second); step: Tan et
    /// al.'s 3–10 % steps; continuous: smooth random movement recorded every tick; goal: goal
    /// babbling (Rolf et al. 2010), goals along paths in the image, Algorithm 1's holds.
    #[arg(long, value_name = "MODE", default_value_t = BabbleMode::Uniform)]
    pub mode: BabbleMode,
    /// Dataset folder to write (dataset.csv, dataset.npy, babble.json).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Babbling seed (the random commands).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Ticks each command is held (default 60 = 2 s, Algorithm 1).
    #[arg(long, value_name = "TICKS")]
    pub hold_ticks: Option<u64>,
    #[command(flatten)]
    pub robot: RobotArgs,
}

#[derive(Serialize)]
struct Summary {
    out: PathBuf,
    robot: String,
    mode: BabbleMode,
    points: usize,
    valid: usize,
    simulated_s: f64,
    wall_s: f64,
}

/// Runs `purkinje babble`.
pub fn run(args: Args, out: &Output) -> anyhow::Result<()> {
    let mut config =
        BabbleConfig { mode: args.mode, points: args.points, ..BabbleConfig::default() };
    if let Some(h) = args.hold_ticks {
        config.timing.hold_ticks = h;
        config.timing.read_window_ticks = config.timing.read_window_ticks.min(h);
    }
    config.check().context("invalid babbling settings")?;
    let mut robot = args.robot.open()?;
    let start_tick = robot.tick();
    let bar = out.progress(config.points as u64, format!("babbling ({})", config.mode));
    let started = Instant::now();
    let dataset =
        babble(&mut robot, &config, args.seed, &mut |done, _| bar.set_position(done as u64))
            .context("babbling failed")?;
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    dataset
        .save(&args.out)
        .with_context(|| format!("cannot save the dataset to {}", args.out.display()))?;
    let summary = Summary {
        out: args.out,
        robot: robot.name().to_string(),
        mode: config.mode,
        points: dataset.len(),
        valid: dataset.valid_count(),
        simulated_s: ticks_to_seconds(robot.tick() - start_tick),
        wall_s,
    };
    if out.json {
        return out.json(&summary);
    }
    out.text(format!(
        "babbled {} samples ({} valid, {} mode) on {} in {:.1} s ({:.0} s of robot time) -> {}",
        summary.points,
        summary.valid,
        summary.mode,
        summary.robot,
        summary.wall_s,
        summary.simulated_s,
        summary.out.display()
    ));
    Ok(())
}
