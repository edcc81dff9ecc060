//! `purkinje run` (placeholder until its issue lands).

use crate::output::Output;

/// Arguments of `purkinje run`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `purkinje run`.
pub fn run(_args: Args, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje run' is not implemented yet")
}
