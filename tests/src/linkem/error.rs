//! The one error type of the link emulator.

use std::io;

/// Everything that can go wrong in `linkem`: bad configuration (naming the field), socket and
/// thread failures (naming what was being done), and bad control commands.
#[derive(Debug, thiserror::Error)]
pub enum LinkemError {
    /// A configuration value is out of range or inconsistent; `field` is its key in the TOML
    /// file (`a_to_b.delay_ms`, `listen`, `outages[0].duration_s`, ...).
    #[error("invalid config field `{field}`: {reason}")]
    Config {
        /// The TOML key of the offending value.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The configuration file could not be read or is not valid TOML for this schema.
    #[error("cannot read config {path}: {reason}")]
    ConfigFile {
        /// The file that was being read.
        path: String,
        /// The reader's or parser's message.
        reason: String,
    },
    /// A socket or thread operation failed.
    #[error("{context}: {error}")]
    Io {
        /// What was being done (`bind udp/127.0.0.1:17447`, `spawn release thread`, ...).
        context: String,
        /// The underlying error, in the message (not a `source` too: a chain printed with
        /// `{:#}` would say it twice).
        error: io::Error,
    },
    /// A control-port line could not be understood or applied.
    #[error("bad control command: {0}")]
    Command(String),
    /// A lock was poisoned by a panicking thread (a bug; reported instead of propagating the
    /// panic).
    #[error("internal state poisoned: {0}")]
    Poisoned(&'static str),
}

impl LinkemError {
    /// A [`LinkemError::Config`] for `field`.
    pub fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// A [`LinkemError::Io`] with the action that failed.
    pub fn io(context: impl Into<String>, source: io::Error) -> Self {
        Self::Io {
            context: context.into(),
            error: source,
        }
    }
}

/// Result alias for the link emulator.
pub type Result<T> = std::result::Result<T, LinkemError>;
