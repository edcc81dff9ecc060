//! `purkinje reservoir ...` (placeholder until its issue lands).

use crate::output::Output;

/// Subcommands of `purkinje reservoir`.
#[derive(Debug, clap::Subcommand)]
pub enum ReservoirCommand {
    /// Placeholder.
    Placeholder,
}

/// Runs `purkinje reservoir ...`.
pub fn run(_command: ReservoirCommand, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje reservoir' is not implemented yet")
}
