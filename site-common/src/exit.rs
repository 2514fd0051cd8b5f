//! Exit codes, clean shutdown on Ctrl-C/SIGTERM, and the error report of `main`.
//!
//! | status | meaning |
//! |---|---|
//! | 0 | the run ended (duration reached, or stopped by a signal or by stdin closing) |
//! | 1 | a run-time failure (an endpoint could not be opened, a device failed, a file could not be written) |
//! | 2 | a usage error: a bad flag, configuration or scenario; the message names the field |
//!
//! The first SIGINT or SIGTERM sets a flag that the loops poll, so they stop at a tick boundary
//! and finish their recordings; a second one terminates the process at once (status 130).

use std::io::Read;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{Result, SiteError};

/// Status of a normal end.
pub const EXIT_OK: u8 = 0;
/// Status of a run-time failure.
pub const EXIT_FAILURE: u8 = 1;
/// Status of a usage error (bad flag, configuration or scenario), as clap uses too.
pub const EXIT_USAGE: u8 = 2;
/// Status when a second signal cuts the shutdown short (128 + SIGINT).
pub const EXIT_FORCED: i32 = 130;

/// The stop request a site's loop polls.
#[derive(Clone, Debug, Default)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
}

impl Shutdown {
    /// A stop request with no signal attached (tests, or a parent thread that stops the loop).
    pub fn new() -> Self {
        Self::default()
    }

    /// Installs SIGINT and SIGTERM handlers: the first sets the flag, a second one exits at once
    /// with status [`EXIT_FORCED`].
    pub fn install() -> Result<Self> {
        let s = Self::new();
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            let io = |source| SiteError::Io {
                context: format!("installing the handler of signal {sig}"),
                error: source,
            };
            // Order matters: the shutdown check must run before the flag is set.
            signal_hook::flag::register_conditional_shutdown(sig, EXIT_FORCED, s.flag())
                .map_err(io)?;
            signal_hook::flag::register(sig, s.flag()).map_err(io)?;
        }
        Ok(s)
    }

    /// Also stops when standard input reaches end of file: a parent process that holds the
    /// child's stdin stops it cleanly by closing it (no signal needed). Spawns one thread that
    /// reads and discards stdin.
    pub fn stop_on_stdin_eof(&self) -> Result<()> {
        let flag = self.flag();
        std::thread::Builder::new()
            .name("stdin-eof".into())
            .spawn(move || {
                let mut buf = [0u8; 256];
                let mut stdin = std::io::stdin().lock();
                while let Ok(n) = stdin.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                }
                flag.store(true, Ordering::SeqCst);
            })
            .map(|_| ())
            .map_err(|source| SiteError::Io {
                context: "spawning the stdin watcher".into(),
                error: source,
            })
    }

    /// Whether a stop was requested.
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }

    /// Requests a stop.
    pub fn request(&self) {
        self.flag.store(true, Ordering::SeqCst);
    }

    /// The shared flag.
    pub fn flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.flag)
    }
}

/// The exit status for `err`: [`EXIT_USAGE`] if any cause in its chain is a
/// [`SiteError::Config`] (or a clap error), else [`EXIT_FAILURE`].
pub fn status_of(err: &anyhow::Error) -> u8 {
    let usage = err.chain().any(|c| {
        c.downcast_ref::<SiteError>()
            .is_some_and(SiteError::is_usage)
            || c.downcast_ref::<clap::Error>().is_some()
    });
    if usage {
        EXIT_USAGE
    } else {
        EXIT_FAILURE
    }
}

/// Prints `error: …` with the whole cause chain to stderr and returns the exit status.
pub fn report(err: &anyhow::Error) -> ExitCode {
    eprintln!("error: {err:#}");
    ExitCode::from(status_of(err))
}

/// Runs a site's `run` and turns its result into the process's exit status (the whole `main`
/// of a thin binary: `fn main() -> ExitCode { exit::main(|| run(Cli::parse())) }`).
pub fn main(run: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    match run() {
        Ok(()) => ExitCode::from(EXIT_OK),
        Err(e) => report(&e),
    }
}
