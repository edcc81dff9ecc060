//! `purkinje ik ...` (placeholder until its issue lands).

use crate::output::Output;

/// Subcommands of `purkinje ik`.
#[derive(Debug, clap::Subcommand)]
pub enum IkCommand {
    /// Placeholder.
    Placeholder,
}

/// Runs `purkinje ik ...`.
pub fn run(_command: IkCommand, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje ik' is not implemented yet")
}
