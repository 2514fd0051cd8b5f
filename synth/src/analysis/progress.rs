//! Progress bars for the sweeps (indicatif), on stderr, hidden when stderr is not a terminal or
//! when the caller asks for quiet.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Whether and how to show progress.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Progress {
    /// Never draw a bar.
    pub quiet: bool,
}

impl Progress {
    /// No bars.
    pub fn quiet() -> Self {
        Self { quiet: true }
    }

    /// A bar of `len` steps labelled `label`: drawn on stderr when it is a terminal and the
    /// caller is not quiet, hidden (every call a no-op) otherwise.
    pub fn bar(&self, len: u64, label: &str) -> ProgressBar {
        if self.quiet || !std::io::stderr().is_terminal() {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template("{prefix:>28} [{bar:36}] {pos}/{len} {msg}")
        {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(label.to_string());
        bar
    }
}
