//! Reads teleop MCAP recordings back as typed messages.
//!
//! The reader scans the file from the start (it does not need the summary section), so it also
//! reads a recording whose process was killed: messages come out up to the last complete
//! chunk, then the iterator reports the truncation once and ends. [`McapReader::read_recovering`]
//! collects that prefix without treating the truncation as a failure.
//!
//! The whole file is read into memory; recordings are compressed and a session's file is
//! typically tens of megabytes.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::Record;

use crate::error::{ProtocolError, Result};
use crate::messages::Message;
use crate::schema;

/// A message read from a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedMessage {
    /// MCAP topic (the key expression, e.g. `teleop/default/cmd`).
    pub topic: String,
    /// Local time the recording site sent or received it, ns.
    pub log_time_ns: u64,
    /// The sender's stamp, ns.
    pub publish_time_ns: u64,
    /// Per-channel sequence number in the recording.
    pub sequence: u32,
    /// The decoded message (non-finite numbers are kept, as recorded).
    pub message: Message,
}

/// What [`McapReader::read_recovering`] found.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// Every message that decoded, in file order.
    pub messages: Vec<RecordedMessage>,
    /// Metadata records, by name, in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Messages that could not be decoded (unknown schema or malformed payload), with why.
    pub undecodable: Vec<String>,
    /// Why reading stopped before the end of a complete file (`None`: the file is complete).
    pub truncated: Option<String>,
}

impl Recording {
    /// The messages on `topic`.
    pub fn on_topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a RecordedMessage> {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// The entries of the first metadata record called `name`.
    pub fn metadata_named(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }
}

/// A recording in memory.
#[derive(Clone, Debug)]
pub struct McapReader {
    bytes: Vec<u8>,
}

impl McapReader {
    /// Reads the file at `path`.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| ProtocolError::Io {
            context: format!("reading recording {}", path.display()),
            source,
        })?;
        Ok(Self { bytes })
    }

    /// Wraps the bytes of a recording.
    pub fn from_bytes(bytes: Vec<u8>) -> Self {
        Self { bytes }
    }

    /// Iterates every message in file order. Undecodable messages give an `Err` and the
    /// iteration goes on; an error of the MCAP structure (a truncated file) gives one `Err` and
    /// ends it.
    pub fn messages(&self) -> Result<Messages<'_>> {
        Ok(Messages {
            inner: mcap::MessageStream::new(&self.bytes)?,
            done: false,
        })
    }

    /// The messages on one topic (e.g. [`Topic::key`](crate::Topic::key)), errors included as in
    /// [`McapReader::messages`].
    pub fn messages_on<'a>(
        &'a self,
        topic: &'a str,
    ) -> Result<impl Iterator<Item = Result<RecordedMessage>> + 'a> {
        Ok(self
            .messages()?
            .filter(move |m| m.as_ref().map_or(true, |m| m.topic == topic)))
    }

    /// Metadata records in file order, up to the first structural error.
    pub fn metadata(&self) -> Result<Vec<(String, BTreeMap<String, String>)>> {
        let mut out = Vec::new();
        for record in mcap::read::LinearReader::new(&self.bytes)? {
            match record {
                Ok(Record::Metadata(m)) => out.push((m.name, m.metadata)),
                Ok(_) => {}
                Err(_) => break,
            }
        }
        Ok(out)
    }

    /// Reads everything that can be read: the messages up to a truncation, the metadata, and
    /// why reading stopped early, if it did.
    pub fn read_recovering(&self) -> Recording {
        let mut rec = Recording {
            metadata: self.metadata().unwrap_or_default(),
            ..Recording::default()
        };
        let messages = match self.messages() {
            Ok(m) => m,
            Err(e) => {
                rec.truncated = Some(e.to_string());
                return rec;
            }
        };
        for item in messages {
            match item {
                Ok(m) => rec.messages.push(m),
                Err(ProtocolError::Mcap(e)) => rec.truncated = Some(e.to_string()),
                Err(e) => rec.undecodable.push(e.to_string()),
            }
        }
        rec
    }
}

/// Iterator over the messages of a recording; see [`McapReader::messages`].
pub struct Messages<'a> {
    inner: mcap::MessageStream<'a>,
    done: bool,
}

impl std::fmt::Debug for Messages<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Messages")
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<RecordedMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let raw = match self.inner.next()? {
            Ok(raw) => raw,
            Err(e) => {
                self.done = true;
                return Some(Err(ProtocolError::Mcap(e)));
            }
        };
        let channel = &raw.channel;
        let schema_name = channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let decoded = if channel.message_encoding == schema::MESSAGE_ENCODING {
            Message::decode_by_schema(schema_name, &raw.data)
        } else {
            None
        };
        Some(match decoded {
            None => Err(ProtocolError::UnknownSchema {
                topic: channel.topic.clone(),
                schema: schema_name.to_owned(),
                encoding: channel.message_encoding.clone(),
            }),
            Some(Err(e)) => Err(e),
            Some(Ok(message)) => Ok(RecordedMessage {
                topic: channel.topic.clone(),
                log_time_ns: raw.log_time,
                publish_time_ns: raw.publish_time,
                sequence: raw.sequence,
                message,
            }),
        })
    }
}
