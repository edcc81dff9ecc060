//! `purkinje sim ...` (placeholder until its issue lands).

use crate::output::Output;

/// Subcommands of `purkinje sim`.
#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Placeholder.
    Placeholder,
}

/// Runs `purkinje sim ...`.
pub fn run(_command: SimCommand, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje sim' is not implemented yet")
}
