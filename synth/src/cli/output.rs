//! Helpers shared by the subcommands: reading inputs (mapping their failures to [`BadInput`])
//! and printing results as JSON or as text.

use std::path::Path;

use anyhow::Result;
use teleop_synth::io::system_file::{self, SystemFile};
use teleop_synth::Ss;

/// Marks an error caused by the user's input, so the process exits with status 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Wrap any displayable error as bad input.
pub fn bad_input(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(BadInput(e.to_string()))
}

/// Read a system file (continuous or discrete); failures are bad input.
pub fn read_system(path: &Path) -> Result<SystemFile> {
    system_file::read_system(path).map_err(bad_input)
}

/// Read a file that must hold a continuous system; failures are bad input.
pub fn read_continuous(path: &Path) -> Result<Ss> {
    system_file::read_continuous(path).map_err(bad_input)
}

/// Print a JSON value, pretty.
pub fn print_json(v: &serde_json::Value) -> Result<()> {
    outln!("{}", serde_json::to_string_pretty(v)?);
    Ok(())
}

/// Write a JSON value to a file.
pub fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v)?;
    std::fs::write(path, text + "\n")
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

/// Writes one line to stdout like `println!`, without its panic when the reader has gone:
/// a closed pipe (`teleop-synth design … | head`) ends the program quietly with status 0 —
/// nobody is left to read the rest — and any other write failure with status 1 and a message.
pub fn write_stdout_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.write_all(b"\n")) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => {
            eprintln!("error: writing to stdout: {e}");
            std::process::exit(1);
        }
    }
}

/// `println!` for the subcommands' output (see [`write_stdout_line`]).
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::output::write_stdout_line(format_args!($($arg)*))
    };
}
pub(crate) use outln;
