//! `purkinje config` (placeholder until its issue lands).

use crate::output::Output;

/// Arguments of `purkinje config`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `purkinje config`.
pub fn run(_args: Args, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje config' is not implemented yet")
}
