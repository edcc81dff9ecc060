//! `purkinje experiment` (placeholder until its issue lands).

use crate::output::Output;

/// Arguments of `purkinje experiment`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `purkinje experiment`.
pub fn run(_args: Args, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje experiment' is not implemented yet")
}
