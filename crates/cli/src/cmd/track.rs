//! `purkinje track` (placeholder until its issue lands).

use crate::output::Output;

/// Arguments of `purkinje track`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `purkinje track`.
pub fn run(_args: Args, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje track' is not implemented yet")
}
