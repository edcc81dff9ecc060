//! `purkinje sim step|sines|workspace`: exercise the simulated Affetto arm.

use std::path::PathBuf;

use anyhow::Context as _;
use purkinje_arm::SimArm;
use purkinje_arm::step::{StepConfig, step_response};
use purkinje_arm::target::{Closing, TargetConfig, record_target, replay_mse};
use purkinje_arm::workspace::{Extent, sample_workspace};
use purkinje_core::io::Table;
use purkinje_core::units::seconds_to_ticks;
use purkinje_core::{HoldTiming, Robot};
use serde::Serialize;

use crate::output::Output;

/// Subcommands of `purkinje sim`.
#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Step response of one joint: hold --from until settled, command --to, and report the
    /// time until within 10 % of range of the target, the time until settled (true speed
    /// below 1 %/s) and the final error. Other joints are held at 50 %.
    Step(StepArgs),
    /// Play the thesis's joint sines (§4.6), record the last of the loops as the target,
    /// close it, extend it to 600 points, then replay the sines and report each replay's
    /// MSE (px²) against the target.
    Sines(SinesArgs),
    /// Babble uniform 5–95 % commands with Algorithm 1's timing and report the bounding box
    /// of the seen end-effector pixels (px and cm).
    Workspace(WorkspaceArgs),
}

/// Arguments of `purkinje sim step`.
#[derive(Debug, clap::Args)]
pub struct StepArgs {
    /// Joint to step, 1-4 (J1 shoulder lift … J4 elbow bend).
    #[arg(long, value_name = "J")]
    pub joint: usize,
    /// Start command, in % (5-95).
    #[arg(long, value_name = "PCT", allow_negative_numbers = true)]
    pub from: f64,
    /// Target command, in % (5-95).
    #[arg(long, value_name = "PCT", allow_negative_numbers = true)]
    pub to: f64,
    /// Seconds recorded after the step.
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Seed of the simulated robot.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the trace (one row per 30 Hz tick) to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Arguments of `purkinje sim sines`.
#[derive(Debug, clap::Args)]
pub struct SinesArgs {
    /// Loops played while recording the target (the last one is kept), and loops in the
    /// extended target (5 → 600 points).
    #[arg(long, default_value_t = 5)]
    pub loops: usize,
    /// Replays of the sines scored against the target.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// How the recorded loop is closed: the thesis's 1..5 px shifts, a smooth blend, or none.
    #[arg(long, value_enum, default_value_t = ClosingArg::Thesis)]
    pub closing: ClosingArg,
    /// Seconds settled at the first command before recording and before every replay.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub settle_seconds: f64,
    /// Seed of the simulated robot.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// `--closing` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClosingArg {
    /// §4.6: the last 5 points moved toward the start by 1, 2, … 5 px on both axes.
    Thesis,
    /// A smooth blend of the last 5 points into the start.
    Blend,
    /// Keep the loop as recorded.
    None,
}

/// Arguments of `purkinje sim workspace`.
#[derive(Debug, clap::Args)]
pub struct WorkspaceArgs {
    /// Babbled postures.
    #[arg(long, default_value_t = 2000)]
    pub points: usize,
    /// Seed of the simulated robot and of the commands.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `purkinje sim ...`.
pub fn run(command: SimCommand, out: &Output) -> anyhow::Result<()> {
    match command {
        SimCommand::Step(a) => step(a, out),
        SimCommand::Sines(a) => sines(a, out),
        SimCommand::Workspace(a) => workspace(a, out),
    }
}

#[derive(Serialize)]
struct StepSummary {
    joint: usize,
    from_pct: f64,
    to_pct: f64,
    start_pct: f64,
    time_within_10pct_s: Option<f64>,
    settle_time_s: Option<f64>,
    final_error_pct: f64,
    final_error_observed_pct: f64,
    seed: u64,
}

fn step(a: StepArgs, out: &Output) -> anyhow::Result<()> {
    let config = StepConfig {
        joint: a.joint,
        from_pct: a.from,
        to_pct: a.to,
        seconds: a.seconds,
        ..StepConfig::default()
    };
    config.validate().context("invalid step")?;
    let mut arm = SimArm::default_with_seed(a.seed);
    let r = step_response(&mut arm, &config)?;
    if let Some(path) = &a.out {
        let mut table = Table::new([
            "t_s",
            "command_pct",
            "true_pct",
            "observed_pct",
            "velocity_pct_s",
            "pa_kpa",
            "pb_kpa",
        ]);
        for s in &r.trace {
            table.rows.push(vec![
                s.t_s,
                s.command_pct,
                s.true_pct,
                s.observed_pct,
                s.velocity_pct_s,
                s.pa_kpa,
                s.pb_kpa,
            ]);
        }
        table.write_csv(path).with_context(|| format!("writing {}", path.display()))?;
        out.info(format!("trace written to {}", path.display()));
    }
    let summary = StepSummary {
        joint: a.joint,
        from_pct: a.from,
        to_pct: a.to,
        start_pct: r.start_pct,
        time_within_10pct_s: r.time_within_10pct_s,
        settle_time_s: r.settle_time_s,
        final_error_pct: r.final_error_pct,
        final_error_observed_pct: r.final_error_observed_pct,
        seed: a.seed,
    };
    if out.json {
        return out.json(&summary);
    }
    let opt = |v: Option<f64>| v.map_or_else(|| "never".to_string(), |s| format!("{s:.2} s"));
    out.text(format!(
        "J{} step {:.1} -> {:.1} % (started at {:.1} %)",
        a.joint, a.from, a.to, r.start_pct
    ));
    out.text(format!("  within 10 % of range: {}", opt(r.time_within_10pct_s)));
    out.text(format!("  settled (< 1 %/s):    {}", opt(r.settle_time_s)));
    out.text(format!(
        "  final error:          {:.2} % (observed {:.2} %)",
        r.final_error_pct, r.final_error_observed_pct
    ));
    Ok(())
}

#[derive(Serialize)]
struct SinesSummary {
    replay_mse_px2: Vec<f64>,
    mean_mse_px2: f64,
    gap_before_px: f64,
    gap_after_px: f64,
    target_points: usize,
    seed: u64,
}

fn sines(a: SinesArgs, out: &Output) -> anyhow::Result<()> {
    anyhow::ensure!(a.loops >= 1, "--loops must be at least 1, got {}", a.loops);
    anyhow::ensure!(a.repeats >= 1, "--repeats must be at least 1, got {}", a.repeats);
    anyhow::ensure!(
        a.settle_seconds.is_finite() && a.settle_seconds >= 0.0,
        "--settle-seconds must be a non-negative number of seconds, got {}",
        a.settle_seconds
    );
    let settle_ticks = seconds_to_ticks(a.settle_seconds);
    let config = TargetConfig {
        settle_ticks,
        loops_played: a.loops,
        loops_extended: a.loops,
        closing: match a.closing {
            ClosingArg::Thesis => Closing::Thesis,
            ClosingArg::Blend => Closing::Blend,
            ClosingArg::None => Closing::None,
        },
        ..TargetConfig::default()
    };
    let mut arm = SimArm::default_with_seed(a.seed);
    arm.home(150)?;
    out.info(format!("recording the target ({} loops)", a.loops));
    let target = record_target(&mut arm, &config)?;
    let mut mse = Vec::with_capacity(a.repeats);
    let bar = out.progress(a.repeats as u64, "replaying the sines");
    for _ in 0..a.repeats {
        mse.extend(replay_mse(&mut arm, &target, 1, settle_ticks)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let summary = SinesSummary {
        mean_mse_px2: mse.iter().sum::<f64>() / mse.len() as f64,
        replay_mse_px2: mse,
        gap_before_px: target.gap_before_px,
        gap_after_px: target.gap_after_px,
        target_points: target.target_px.len(),
        seed: a.seed,
    };
    if out.json {
        return out.json(&summary);
    }
    out.text(format!(
        "target: {} points; loop gap {:.1} px before closing, {:.1} px left",
        summary.target_points, summary.gap_before_px, summary.gap_after_px
    ));
    for (i, m) in summary.replay_mse_px2.iter().enumerate() {
        out.text(format!("  replay {}: MSE {:.1} px²", i + 1, m));
    }
    out.text(format!("  mean:     MSE {:.1} px²", summary.mean_mse_px2));
    Ok(())
}

#[derive(Serialize)]
struct WorkspaceSummary {
    points: usize,
    seen: usize,
    width_px: f64,
    height_px: f64,
    width_cm: f64,
    height_cm: f64,
    extent: Extent,
    seed: u64,
}

fn workspace(a: WorkspaceArgs, out: &Output) -> anyhow::Result<()> {
    anyhow::ensure!(a.points >= 1, "--points must be at least 1, got {}", a.points);
    let mut arm = SimArm::default_with_seed(a.seed);
    out.info(format!("babbling {} postures (Algorithm 1 timing)", a.points));
    let samples = sample_workspace(&mut arm, a.points, &HoldTiming::default(), a.seed)?;
    let extent = Extent::of(samples.iter().filter_map(|s| s.pixel))
        .context("the camera never saw the ball")?;
    let summary = WorkspaceSummary {
        points: a.points,
        seen: samples.iter().filter(|s| s.pixel.is_some()).count(),
        width_px: extent.width_px,
        height_px: extent.height_px,
        width_cm: extent.width_cm,
        height_cm: extent.height_cm,
        extent,
        seed: a.seed,
    };
    if out.json {
        return out.json(&summary);
    }
    out.text(format!(
        "workspace of {} postures ({} seen): {:.0} x {:.0} px = {:.1} x {:.1} cm",
        summary.points,
        summary.seen,
        summary.width_px,
        summary.height_px,
        summary.width_cm,
        summary.height_cm
    ));
    Ok(())
}
