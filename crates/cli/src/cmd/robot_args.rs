//! `--robot sim|affetto`, `--robot-config FILE`, `--robot-seed N`: which robot a command
//! drives. Flatten [`RobotArgs`] into a command's arguments and call [`RobotArgs::open`].
//!
//! - `sim` (default): the simulated arm, seeded by `--robot-seed`; `--robot-config` is an
//!   optional TOML file of `SimArmParams` (missing keys keep their defaults).
//! - `affetto`: a real (or virtual) Affetto over UDP; `--robot-config` is the TOML robot
//!   config (`purkinje affetto config` prints the default). Ctrl-C sends the safe pressures
//!   and stops the run with "run interrupted by the user"; a second Ctrl-C exits at once.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock};

use anyhow::Context as _;
use purkinje_affetto::{AbortHandle, AffettoConfig, AffettoRobot, CameraKind};
use purkinje_arm::SimArm;
use purkinje_core::Robot;

use super::arm_args::ArmArg;

/// Robot seed used when `--robot-seed` is not given and the caller has none of its own.
pub const DEFAULT_ROBOT_SEED: u64 = 0;

/// Which robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RobotKind {
    /// The simulated Affetto arm (in process, as fast as the CPU allows).
    Sim,
    /// Affetto over its UDP protocol (real time), real or `purkinje affetto serve`.
    Affetto,
}

/// Robot selection arguments (flatten into a command).
#[derive(Debug, Clone, clap::Args)]
pub struct RobotArgs {
    /// Robot to drive: the simulated arm, or Affetto over UDP.
    #[arg(long, value_enum, default_value_t = RobotKind::Sim)]
    pub robot: RobotKind,
    /// Robot config (TOML): Affetto's addresses, joints, PID and safety limits for
    /// `--robot affetto`; simulator parameters for `--robot sim`.
    #[arg(long, value_name = "FILE")]
    pub robot_config: Option<PathBuf>,
    /// Seed of the simulated robot (its parameters and noise); ignored by `affetto`.
    #[arg(long, value_name = "N")]
    pub robot_seed: Option<u64>,
    /// The simulated arm (`--robot sim`).
    #[command(flatten)]
    pub arm: ArmArg,
}

impl RobotArgs {
    /// Opens the robot with `--robot-seed` or [`DEFAULT_ROBOT_SEED`].
    pub fn open(&self) -> anyhow::Result<Box<dyn Robot + Send>> {
        self.open_seeded(DEFAULT_ROBOT_SEED)
    }

    /// Opens the robot; `default_seed` is the simulator's seed unless `--robot-seed` is given
    /// (for commands that derive the robot seed from an experiment seed).
    pub fn open_seeded(&self, default_seed: u64) -> anyhow::Result<Box<dyn Robot + Send>> {
        match self.robot {
            RobotKind::Sim => {
                let params = match (&self.robot_config, &self.arm.arm) {
                    (Some(_), Some(_)) => anyhow::bail!(
                        "--arm and --robot-config both describe the simulated arm: give one \
                         (--arm takes a complete arm file, --robot-config a partial one)"
                    ),
                    (Some(path), None) => {
                        purkinje_affetto::config::sim_params_from_toml_file(path)?
                    }
                    (None, _) => self.arm.params()?,
                };
                let seed = self.robot_seed.unwrap_or(default_seed);
                let arm = SimArm::new(params, seed).context("invalid simulator parameters")?;
                Ok(Box::new(arm))
            }
            RobotKind::Affetto => Ok(Box::new(self.open_affetto_tracked()?)),
        }
    }

    /// Connects to Affetto for a command that needs the end-effector pixel (babbling, IK
    /// evaluation, the cerebellar loop): a robot config without a camera is refused before
    /// anything moves.
    pub fn open_affetto_tracked(&self) -> anyhow::Result<AffettoRobot> {
        let config = self.affetto_config()?;
        anyhow::ensure!(
            config.camera.kind != CameraKind::None,
            "this command needs the end-effector pixel, but the robot config's [camera] kind is \
             \"none\": set kind = \"udp\" with listen = ADDR (a tracker sending `x y r` lines, \
             e.g. `purkinje affetto serve --camera-to ADDR`) or kind = \"csv\" with path = FILE"
        );
        connect(&config)
    }

    /// The Affetto config: `--robot-config` or the default.
    pub fn affetto_config(&self) -> anyhow::Result<AffettoConfig> {
        match &self.robot_config {
            Some(path) => Ok(AffettoConfig::from_toml_file(path)?),
            None => Ok(AffettoConfig::default()),
        }
    }

    /// Connects to Affetto (validating the config first) and routes Ctrl-C to it.
    pub fn open_affetto(&self) -> anyhow::Result<AffettoRobot> {
        connect(&self.affetto_config()?)
    }
}

fn connect(config: &AffettoConfig) -> anyhow::Result<AffettoRobot> {
    let robot = AffettoRobot::connect(config)
        .with_context(|| format!("cannot connect to Affetto at {}", config.robot))?;
    abort_on_ctrl_c(robot.abort_handle());
    Ok(robot)
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static HANDLES: Mutex<Vec<AbortHandle>> = Mutex::new(Vec::new());
static INSTALLED: OnceLock<bool> = OnceLock::new();

/// Installs (once per process) the Ctrl-C handler: the first Ctrl-C aborts every registered
/// robot (each sends its safe pressures) and sets [`interrupted`]; a second one exits with
/// status 130. Returns false when another handler was installed first.
pub fn install_ctrl_c() -> bool {
    *INSTALLED.get_or_init(|| {
        ctrlc::try_set_handler(|| {
            if INTERRUPTED.swap(true, Ordering::SeqCst) {
                eprintln!("error: interrupted twice, exiting");
                std::process::exit(130);
            }
            eprintln!("interrupted: stopping the robot (Ctrl-C again to exit at once)");
            let handles = HANDLES.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            for h in handles.iter() {
                h.abort();
            }
        })
        .is_ok()
    })
}

/// Registers a robot's abort handle with the Ctrl-C handler (installing it if needed).
pub fn abort_on_ctrl_c(handle: AbortHandle) {
    if !install_ctrl_c() {
        eprintln!(
            "warning: a Ctrl-C handler is already installed; Ctrl-C will not stop the robot safely"
        );
    }
    if INTERRUPTED.load(Ordering::SeqCst) {
        handle.abort();
    }
    HANDLES.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(handle);
}

/// True once Ctrl-C was pressed (after [`install_ctrl_c`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}
