//! The crate's one error type. [`SiteError::Config`] is a user error (exit status 2, see
//! [`crate::exit`]); the others are run-time failures (exit status 1).

use thiserror::Error;

/// Every error `teleop-site` returns.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SiteError {
    /// A flag, configuration file or scenario field is invalid; `field` names it
    /// (`--axes`, `--config`, `environment.stiffness_n_per_m`, …).
    #[error("{field}: {message}")]
    Config {
        /// The flag or field.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// An endpoint could not be opened (bound or connected).
    #[error("{role} endpoint {endpoint} cannot be opened: {reason}")]
    Endpoint {
        /// `listen` or `connect`.
        role: &'static str,
        /// The endpoint as given.
        endpoint: String,
        /// Why (the operating system's or Zenoh's message).
        reason: String,
    },
    /// Zenoh reported an error.
    #[error("zenoh: {context}: {source}")]
    Zenoh {
        /// What was being done.
        context: String,
        /// Zenoh's error.
        source: zenoh::Error,
    },
    /// An I/O operation failed.
    #[error("{context}: {error}")]
    Io {
        /// What was being done, with the path.
        context: String,
        /// The underlying error, in the message (not a `source` too: a chain printed with
        /// `{:#}` would say it twice).
        error: std::io::Error,
    },
    /// The protocol crate reported an error (recorder, names, decoding).
    #[error(transparent)]
    Protocol(#[from] teleop_protocol::ProtocolError),
}

impl SiteError {
    /// A [`SiteError::Config`] for `field`.
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        SiteError::Config {
            field: field.into(),
            message: message.into(),
        }
    }

    /// A [`SiteError::Zenoh`] with `context`.
    pub fn zenoh(context: impl Into<String>, source: zenoh::Error) -> Self {
        SiteError::Zenoh {
            context: context.into(),
            source,
        }
    }

    /// Whether this is a user error (bad flag, config or scenario): exit status 2.
    pub fn is_usage(&self) -> bool {
        matches!(self, SiteError::Config { .. })
    }
}

/// Result with [`SiteError`].
pub type Result<T, E = SiteError> = std::result::Result<T, E>;
