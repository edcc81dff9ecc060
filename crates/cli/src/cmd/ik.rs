//! `purkinje ik train|cv|eval`: train the MLP inverse-kinematics model on a babbling dataset,
//! cross-validate hidden-layer sizes (Figure 4.7), and measure static reaching on a robot
//! (Figures 4.5–4.6).

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use purkinje_control::babble::{BabbleConfig, babble};
use purkinje_control::dataset::Dataset;
use purkinje_core::seed::derive_seed;
use purkinje_core::{HoldTiming, Matrix, Pixel};
use purkinje_ik::{
    Activation, IkModel, Loss, Mapping, MlpConfig, constant_baseline_mse, cross_validate,
    hidden_label, parse_hidden, static_reaching,
};
use serde::Serialize;

use super::robot_args::RobotArgs;
use crate::output::Output;

/// Subcommands of `purkinje ik`.
#[derive(Debug, clap::Subcommand)]
pub enum IkCommand {
    /// Train an MLP on a babbling dataset and save it (JSON with config and normalisation).
    Train(TrainArgs),
    /// k-fold cross-validation of hidden-layer sizes: held-out MSE in %², mean ± std.
    Cv(CvArgs),
    /// Command a robot with a model's output for target pixels (Algorithm 1 timing) and
    /// report the reached–desired distance in px and cm.
    Eval(EvalArgs),
}

/// Training settings shared by `train` and `cv` (defaults: the thesis's).
#[derive(Debug, Clone, clap::Args)]
pub struct MlpArgs {
    /// Hidden activation: relu or tanh.
    #[arg(long, value_name = "NAME", default_value = "relu")]
    pub activation: Activation,
    /// Loss: mse or mae.
    #[arg(long, value_name = "NAME", default_value = "mse")]
    pub loss: Loss,
    /// Mapping: static (y -> θ, the thesis's), open-loop (eq. 2.2), closed-loop (eq. 2.3).
    #[arg(long, value_name = "NAME", default_value = "static")]
    pub mapping: Mapping,
    /// Most epochs.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub epochs: usize,
    /// Early-stopping patience in epochs (0: off).
    #[arg(long, value_name = "N", default_value_t = 20)]
    pub patience: usize,
    /// Batch size.
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, value_name = "LR", default_value_t = 1e-3)]
    pub lr: f64,
    /// Validation fraction for early stopping.
    #[arg(long, value_name = "F", default_value_t = 0.1)]
    pub validation: f64,
    /// Seed (weights, shuffling, splits).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
}

impl MlpArgs {
    fn config(&self, hidden: Vec<usize>) -> anyhow::Result<MlpConfig> {
        let c = MlpConfig {
            hidden,
            activation: self.activation,
            loss: self.loss,
            learning_rate: self.lr,
            batch_size: self.batch,
            max_epochs: self.epochs,
            patience: self.patience,
            validation_fraction: self.validation,
            ..MlpConfig::default()
        };
        c.check().context("invalid MLP settings")?;
        Ok(c)
    }
}

/// `purkinje ik train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Dataset folder (from `purkinje babble`).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Hidden layers: "10", or "20x10" for two layers.
    #[arg(long, value_name = "SPEC", default_value = "10")]
    pub hidden: String,
    /// Model file to write (JSON).
    #[arg(long, value_name = "MODEL")]
    pub out: PathBuf,
    #[command(flatten)]
    pub mlp: MlpArgs,
}

/// `purkinje ik cv`.
#[derive(Debug, clap::Args)]
pub struct CvArgs {
    /// Dataset folder (from `purkinje babble`).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    /// Number of folds.
    #[arg(long, value_name = "K", default_value_t = 10)]
    pub folds: usize,
    /// Hidden-layer sizes to compare, comma-separated ("20x10" is two layers).
    #[arg(long, value_name = "LIST", default_value = "3,5,10,20,30,40,60,20x10")]
    pub hidden: String,
    #[command(flatten)]
    pub mlp: MlpArgs,
}

/// `purkinje ik eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Model file (from `purkinje ik train`).
    #[arg(long, value_name = "MODEL")]
    pub model: PathBuf,
    /// Number of target pixels.
    #[arg(long, value_name = "N", default_value_t = 50)]
    pub targets: usize,
    /// Take the targets from the training data (`--data`), as the thesis's Figure 4.6 did,
    /// instead of fresh ones (pixels reached by new random commands on the robot).
    #[arg(long)]
    pub from_training: bool,
    /// Dataset folder the targets come from with `--from-training`.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Seed choosing the targets.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub seed: u64,
    /// CSV of (target, reached) pairs to write (default: beside the model, `<model>.pairs.csv`).
    #[arg(long, value_name = "FILE")]
    pub pairs: Option<PathBuf>,
    #[command(flatten)]
    pub robot: RobotArgs,
}

/// Runs `purkinje ik ...`.
pub fn run(command: IkCommand, out: &Output) -> anyhow::Result<()> {
    match command {
        IkCommand::Train(a) => train_cmd(a, out),
        IkCommand::Cv(a) => cv_cmd(a, out),
        IkCommand::Eval(a) => eval_cmd(a, out),
    }
}

fn load_xy(dir: &Path, mapping: Mapping) -> anyhow::Result<(Dataset, Matrix, Matrix)> {
    let ds =
        Dataset::load(dir).with_context(|| format!("cannot load the dataset {}", dir.display()))?;
    let (x, y) = ds.mapping_xy(mapping);
    if x.rows < 2 {
        bail!(
            "{}: {} usable samples for the {mapping} mapping ({} valid of {}), expected at least 2",
            dir.display(),
            x.rows,
            ds.valid_count(),
            ds.len()
        );
    }
    Ok((ds, x, y))
}

#[derive(Serialize)]
struct TrainSummary {
    out: PathBuf,
    mapping: Mapping,
    hidden: String,
    samples: usize,
    epochs_run: usize,
    best_epoch: usize,
    stopped_early: bool,
    train_mse: f64,
    val_mse: f64,
    baseline_mse: f64,
}

fn train_cmd(args: TrainArgs, out: &Output) -> anyhow::Result<()> {
    let config = args.mlp.config(parse_hidden(&args.hidden)?)?;
    let (_, x, y) = load_xy(&args.data, args.mlp.mapping)?;
    let (model, report) = IkModel::train(&config, args.mlp.mapping, &x, &y, args.mlp.seed)?;
    model
        .save(&args.out)
        .with_context(|| format!("cannot save the model to {}", args.out.display()))?;
    let s = TrainSummary {
        out: args.out,
        mapping: args.mlp.mapping,
        hidden: config.hidden_label(),
        samples: x.rows,
        epochs_run: report.epochs_run,
        best_epoch: report.best_epoch,
        stopped_early: report.stopped_early,
        train_mse: report.train_mse,
        val_mse: report.val_mse,
        baseline_mse: constant_baseline_mse(&y),
    };
    if out.json {
        return out.json(&s);
    }
    out.text(format!(
        "trained {} MLP ({} mapping) on {} samples: {} epochs (best {}{}), MSE train {:.1} / validation {:.1} %² (constant prediction {:.1} %²) -> {}",
        s.hidden,
        s.mapping,
        s.samples,
        s.epochs_run,
        s.best_epoch,
        if s.stopped_early { ", stopped early" } else { "" },
        s.train_mse,
        s.val_mse,
        s.baseline_mse,
        s.out.display()
    ));
    Ok(())
}

#[derive(Serialize)]
struct CvRow {
    hidden: String,
    mse_mean: f64,
    mse_std: f64,
}

fn cv_cmd(args: CvArgs, out: &Output) -> anyhow::Result<()> {
    let sizes: Vec<Vec<usize>> = args
        .hidden
        .split(',')
        .map(parse_hidden)
        .collect::<Result<_, _>>()
        .context("invalid --hidden list")?;
    let configs: Vec<MlpConfig> =
        sizes.into_iter().map(|h| args.mlp.config(h)).collect::<Result<_, _>>()?;
    let (_, x, y) = load_xy(&args.data, args.mlp.mapping)?;
    let bar = out.progress(configs.len() as u64, format!("{}-fold CV", args.folds));
    let mut rows = Vec::new();
    for c in &configs {
        bar.set_message(format!("{}-fold CV, hidden {}", args.folds, hidden_label(&c.hidden)));
        let cv = cross_validate(c, &x, &y, args.folds, args.mlp.seed)?;
        rows.push(CvRow { hidden: cv.hidden, mse_mean: cv.mse_mean, mse_std: cv.mse_std });
        bar.inc(1);
    }
    bar.finish_and_clear();
    if out.json {
        return out.json(&rows);
    }
    out.text(format!(
        "{}-fold cross-validation on {} samples ({} mapping); held-out MSE in %² (constant prediction {:.1}):",
        args.folds,
        x.rows,
        args.mlp.mapping,
        constant_baseline_mse(&y)
    ));
    out.text(format!("{:>8}  {:>10}  {:>8}", "hidden", "mse_mean", "mse_std"));
    for r in &rows {
        out.text(format!("{:>8}  {:>10.2}  {:>8.2}", r.hidden, r.mse_mean, r.mse_std));
    }
    Ok(())
}

#[derive(Serialize)]
struct EvalSummary {
    mean_error_px: f64,
    std_error_px: f64,
    mean_error_cm: f64,
    std_error_cm: f64,
    targets: usize,
    seen: usize,
    lost: usize,
    from_training: bool,
    pairs: PathBuf,
}

fn eval_cmd(args: EvalArgs, out: &Output) -> anyhow::Result<()> {
    if args.targets == 0 {
        bail!("--targets must be at least 1");
    }
    if args.from_training && args.data.is_none() {
        bail!("--from-training needs --data DIR (the training dataset)");
    }
    let model = IkModel::load(&args.model)
        .with_context(|| format!("cannot load the model {}", args.model.display()))?;
    let pairs_path = args.pairs.clone().unwrap_or_else(|| args.model.with_extension("pairs.csv"));
    let timing = HoldTiming::default();
    let mut robot = args.robot.open()?;
    let targets: Vec<Pixel> = if args.from_training {
        let Some(dir) = &args.data else {
            bail!("--from-training needs --data DIR (the training dataset)")
        };
        let ds = Dataset::load(dir)
            .with_context(|| format!("cannot load the dataset {}", dir.display()))?;
        let pixels =
            ds.sample_valid_pixels(args.targets, derive_seed(args.seed, "ik.eval.targets", 0));
        if pixels.is_empty() {
            bail!("{}: no valid samples to take targets from", dir.display());
        }
        pixels
    } else {
        // fresh targets: pixels the robot reaches with new random commands (so every target
        // is reachable), then home and rest before the evaluation
        let config =
            BabbleConfig { points: args.targets + args.targets / 5 + 5, ..BabbleConfig::default() };
        let bar = out.progress(config.points as u64, "choosing targets");
        let seed = derive_seed(args.seed, "ik.eval.targets", 1);
        let ds = babble(&mut robot, &config, seed, &mut |d, _| bar.set_position(d as u64))?;
        bar.finish_and_clear();
        robot.home(timing.rest_ticks)?;
        let mut pixels = ds.valid_pixels();
        pixels.truncate(args.targets);
        if pixels.is_empty() {
            bail!("the robot's camera never saw the ball while choosing targets");
        }
        pixels
    };
    let bar = out.progress(targets.len() as u64, "reaching");
    let report = static_reaching(&mut robot, &model, &targets, &timing, &mut |d, _| {
        bar.set_position(d as u64)
    })?;
    bar.finish_and_clear();
    report
        .write_csv(&pairs_path)
        .with_context(|| format!("cannot write {}", pairs_path.display()))?;
    let s = EvalSummary {
        mean_error_px: report.mean_error_px,
        std_error_px: report.std_error_px,
        mean_error_cm: report.mean_error_cm,
        std_error_cm: report.std_error_cm,
        targets: targets.len(),
        seen: report.seen,
        lost: report.lost,
        from_training: args.from_training,
        pairs: pairs_path,
    };
    if out.json {
        return out.json(&s);
    }
    out.text(format!(
        "static reaching on {} over {} {} targets: {:.1} ± {:.1} px = {:.2} ± {:.2} cm ({} not seen); pairs -> {}",
        robot.name(),
        s.targets,
        if s.from_training { "training" } else { "fresh" },
        s.mean_error_px,
        s.std_error_px,
        s.mean_error_cm,
        s.std_error_cm,
        s.lost,
        s.pairs.display()
    ));
    Ok(())
}
