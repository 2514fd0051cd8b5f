//! `master-site demo | report | replay` (and the hidden `bench`, `pong`): commands of the tools
//! around a session, which live in `teleop-tools` so that this real-time binary links no
//! plotting, font or progress-bar crate (issue 15 §4). This binary finds `teleop-tools` beside
//! itself and `exec`s it with the same command line — the same process, so signals (Ctrl-C to
//! a demo), the exit status and the terminal are the tool's as if it had been called directly;
//! `master-site demo --help` is the demo's own help.

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::Command;

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;

/// The name of the tools' binary, beside `master-site`.
pub const TOOLS_BINARY: &str = "teleop-tools";

/// A tool's command line, passed on untouched (flags and `--help` included).
#[derive(Args, Debug, Clone, Default)]
pub struct ToolArgs {
    /// The tool's own flags (see `master-site <command> --help`).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
    pub args: Vec<OsString>,
}

/// `teleop-tools` beside the running executable, or an error saying how to build it.
pub fn tools_binary() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the running executable")?;
    let path = exe.with_file_name(TOOLS_BINARY);
    if !path.is_file() {
        bail!(
            "{} not found next to {}: the demo, report and replay are the tools' binary — \
             build it with `cargo build --release -p teleop-tools` (or `--workspace`)",
            path.display(),
            exe.display()
        );
    }
    Ok(path)
}

/// Replaces this process with `teleop-tools <command> <args…>`; returns only on failure.
pub fn hand_over(command: &str, args: &ToolArgs) -> Result<()> {
    let tools = tools_binary()?;
    let err = Command::new(&tools)
        .arg0("master-site")
        .arg(command)
        .args(&args.args)
        .exec();
    Err(anyhow!(err).context(format!("starting {}", tools.display())))
}
