//! How the CLI talks to the user: JSON on stdout for scripts, text and progress on stderr.

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

/// Output settings shared by every command.
#[derive(Debug, Clone, Copy)]
pub struct Output {
    /// Print machine-readable JSON on stdout.
    pub json: bool,
    /// Suppress progress bars and informational text.
    pub quiet: bool,
}

impl Output {
    /// Output settings from the global flags.
    pub fn new(json: bool, quiet: bool) -> Self {
        Self { json, quiet }
    }

    /// Prints `value` as pretty JSON on stdout.
    pub fn json<T: Serialize>(&self, value: &T) -> anyhow::Result<()> {
        println!("{}", serde_json::to_string_pretty(value)?);
        Ok(())
    }

    /// Prints an informational line on stderr unless quiet (stderr in every mode, so JSON on
    /// stdout stays clean).
    pub fn info(&self, line: impl AsRef<str>) {
        if !self.quiet {
            eprintln!("{}", line.as_ref());
        }
    }

    /// Prints a result line on stdout (text mode only).
    pub fn text(&self, line: impl AsRef<str>) {
        if !self.json {
            println!("{}", line.as_ref());
        }
    }

    /// A progress bar of `len` steps with a message, hidden when quiet.
    pub fn progress(&self, len: u64, message: impl Into<String>) -> ProgressBar {
        if self.quiet {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::new(len);
        if let Ok(style) =
            ProgressStyle::with_template("{msg:>24} [{bar:40}] {pos}/{len} ({elapsed}, eta {eta})")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(message.into());
        bar
    }
}
