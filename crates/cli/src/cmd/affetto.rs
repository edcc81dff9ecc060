//! `purkinje affetto ...` (placeholder until its issue lands).

use crate::output::Output;

/// Subcommands of `purkinje affetto`.
#[derive(Debug, clap::Subcommand)]
pub enum AffettoCommand {
    /// Placeholder.
    Placeholder,
}

/// Runs `purkinje affetto ...`.
pub fn run(_command: AffettoCommand, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje affetto' is not implemented yet")
}
