//! `--arm ARM.toml`: which simulated arm a command builds (default: purkinje's default arm).

use std::path::PathBuf;

use purkinje_arm::{ArmFile, SimArm, SimArmParams};

/// The arm-description argument (flatten into a command's arguments).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ArmArg {
    /// Arm description (TOML, every parameter; `purkinje config --arm` prints the default,
    /// `purkinje sim fit --out` writes a fitted one). Default: the built-in arm.
    #[arg(long, value_name = "ARM.toml")]
    pub arm: Option<PathBuf>,
}

impl ArmArg {
    /// The arm's parameters: the file's, or the default.
    pub fn params(&self) -> anyhow::Result<SimArmParams> {
        match &self.arm {
            Some(path) => Ok(ArmFile::read(path)?.arm),
            None => Ok(SimArmParams::default()),
        }
    }

    /// A simulated arm with these parameters, seeded by `seed`.
    pub fn build(&self, seed: u64) -> anyhow::Result<SimArm> {
        Ok(SimArm::new(self.params()?, seed)?)
    }
}
