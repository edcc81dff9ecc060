//! `purkinje babble` (placeholder until its issue lands).

use crate::output::Output;

/// Arguments of `purkinje babble`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `purkinje babble`.
pub fn run(_args: Args, _out: &Output) -> anyhow::Result<()> {
    anyhow::bail!("'purkinje babble' is not implemented yet")
}
