//! The crate's one error type.
//!
//! Decoding is a validation step, so most variants describe what was wrong with a byte string
//! and name the field where it was found; controller-file errors name the TOML field.

use thiserror::Error;

use crate::text::InlineStr;

/// Every error `teleop-protocol` returns.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ProtocolError {
    /// The 4-byte encapsulation header is not CDR little-endian (`00 01 xx xx`).
    #[error("bad encapsulation header {found:02x?}: expected CDR little-endian (00 01 ..)")]
    BadHeader {
        /// The first bytes found (fewer than 4 if the input was shorter).
        found: [u8; 4],
    },
    /// The input ended inside a field.
    #[error("truncated at {field}: needed {needed} bytes at offset {offset}, {available} left")]
    Truncated {
        /// Field being read.
        field: &'static str,
        /// Payload offset (after the encapsulation header) where the read started.
        offset: usize,
        /// Bytes the field needs.
        needed: usize,
        /// Bytes left in the input.
        available: usize,
    },
    /// An axis array has fewer than 1 or more than 6 elements.
    #[error("{field}: {count} axes, expected 1 to 6")]
    AxisCount {
        /// Field holding the array.
        field: &'static str,
        /// Number of elements found (a length field, so possibly huge).
        count: u64,
    },
    /// The axis arrays of one message disagree on the number of axes.
    #[error("{field}: {got} axes, but the message's first array has {expected}")]
    AxesMismatch {
        /// Field whose length differs.
        field: &'static str,
        /// Axes in the first array of the message.
        expected: usize,
        /// Axes in this field.
        got: usize,
    },
    /// A bounded sequence holds more elements than its bound.
    #[error("{field}: sequence of {count} elements, at most {max} allowed")]
    SequenceLength {
        /// Field name.
        field: &'static str,
        /// Elements found (a length field, so possibly huge).
        count: u64,
        /// The bound.
        max: u64,
    },
    /// Bytes remain after the last field (other than up to 3 zero bytes of 4-byte padding).
    #[error("{count} trailing bytes after the message")]
    TrailingBytes {
        /// Number of bytes left over.
        count: usize,
    },
    /// An enumeration field holds a value with no defined meaning.
    #[error("{field}: invalid value {value}")]
    InvalidEnum {
        /// Field name.
        field: &'static str,
        /// Value found.
        value: u8,
    },
    /// A string field is malformed (no NUL terminator, not UTF-8, too long).
    #[error("{field}: {reason}")]
    InvalidString {
        /// Field name.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A session or site name is not 1 to 64 characters of `[A-Za-z0-9_-]`.
    #[error("invalid {kind} name {name:?}: {reason}")]
    InvalidName {
        /// `"session"` or `"site"`.
        kind: &'static str,
        /// The rejected name (cut to 80 bytes; inline, so that rejecting allocates nothing).
        name: InlineStr<80>,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A key expression does not have the form this crate builds.
    #[error("key expression {key:?}: {reason}")]
    InvalidKey {
        /// The key expression (cut to 200 characters).
        key: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A ROS 2 sample (a robot's joint state, wrench) that cannot be used.
    #[error("{message}: {field}: {reason}")]
    Ros2Sample {
        /// The ROS 2 message type.
        message: &'static str,
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A number in a message is NaN or infinite; the receiver should reject the message.
    #[error("{field}[{axis}] is not finite")]
    NonFinite {
        /// Field name.
        field: &'static str,
        /// Axis index (0 for scalar fields).
        axis: usize,
    },
    /// A field of a controller file fails validation; `field` is its dotted TOML path.
    #[error("controller file: {field}: {message}")]
    ControllerFile {
        /// Dotted TOML path, for example `discrete.b`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The controller file's `content_hash` does not match its content.
    #[error("controller file: content_hash: file says {stored}, content hashes to {computed}")]
    HashMismatch {
        /// Hash written in the file.
        stored: String,
        /// Hash computed from the content.
        computed: String,
    },
    /// The controller file is not valid TOML or lacks a field (the message names it).
    #[error("controller file: {0}")]
    Toml(String),
    /// Reading or writing a file failed.
    #[error("{context}: {error}")]
    Io {
        /// What was being done, with the path.
        context: String,
        /// The underlying error, in the message (not a `source` too: a chain printed with
        /// `{:#}` would say it twice).
        error: std::io::Error,
    },
    /// The MCAP library reported an error.
    #[cfg(feature = "recorder")]
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A recording holds a channel this crate cannot decode.
    #[error("topic {topic:?}: unknown schema {schema:?} or encoding {encoding:?}")]
    UnknownSchema {
        /// MCAP topic.
        topic: String,
        /// Schema name (empty if none).
        schema: String,
        /// Message encoding.
        encoding: String,
    },
    /// The recorder's writer thread stopped (it panicked or its file failed earlier).
    #[error("recorder writer thread: {0}")]
    RecorderThread(String),
    /// An argument is out of its documented range.
    #[error("{0}")]
    InvalidArgument(String),
    /// A ROS 2 interface definition (`.msg`) that cannot be read, or names a type not known.
    #[error("{interface}: line {line}: {reason}")]
    Interface {
        /// The interface's full name, `pkg/msg/Name`.
        interface: String,
        /// 1-based line of the definition (0: the interface as a whole).
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Result with [`ProtocolError`].
pub type Result<T, E = ProtocolError> = std::result::Result<T, E>;
