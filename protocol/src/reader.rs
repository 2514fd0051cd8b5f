//! Reads teleop MCAP recordings back as typed messages.
//!
//! The reader scans the file from the start (it does not need the summary section), so it also
//! reads a recording whose process was killed: messages come out up to the last complete
//! chunk, then the iterator reports the truncation once and ends. [`McapReader::read_recovering`]
//! collects that prefix without treating the truncation as a failure.
//!
//! It streams: a file is read through a buffer, one record (at most a chunk, decompressed) in
//! memory at a time, so an hour's recording costs what a minute's does. Iterate
//! [`McapReader::messages`] for that; [`McapReader::read_recovering`] collects everything (a
//! short run, a test).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use std::collections::HashMap;

use mcap::records::{MessageHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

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

/// Longest MCAP record the reader accepts, and the most it buffers for one: every length in a
/// file is untrusted, and a recording's records are at most a few hundred kilobytes (a chunk).
pub const MAX_RECORD_LEN: usize = 64 << 20;

/// A recording: a file (read anew, streaming, by each iteration) or bytes in memory.
#[derive(Clone, Debug)]
pub struct McapReader {
    source: Source,
}

#[derive(Clone, Debug)]
enum Source {
    File(PathBuf),
    Bytes(Arc<Vec<u8>>),
}

/// Read buffer of a file: a few of the recorder's chunks.
const FILE_BUFFER: usize = 1 << 20;

impl McapReader {
    /// The file at `path` (opened here to say at once if it cannot be; read as it is iterated).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        File::open(path).map_err(|source| ProtocolError::Io {
            context: format!("reading recording {}", path.display()),
            error: source,
        })?;
        Ok(Self {
            source: Source::File(path.to_path_buf()),
        })
    }

    /// Wraps the bytes of a recording.
    pub fn from_bytes(bytes: Vec<u8>) -> Self {
        Self {
            source: Source::Bytes(Arc::new(bytes)),
        }
    }

    /// Iterates every message in file order, reading as it goes. Undecodable messages give an
    /// `Err` and the iteration goes on; an error of the MCAP structure (a truncated or damaged
    /// file) or of reading the file gives one `Err` and ends it.
    pub fn messages(&self) -> Messages<'_> {
        Messages { scan: self.scan() }
    }

    /// Every record in file order, messages and metadata, as [`McapReader::messages`] reads.
    pub fn items(&self) -> Items<'_> {
        Items { scan: self.scan() }
    }

    fn scan(&self) -> Scan<'_> {
        let input: Box<dyn Read + '_> = match &self.source {
            Source::Bytes(b) => Box::new(b.as_slice()),
            Source::File(path) => match File::open(path) {
                Ok(f) => Box::new(BufReader::with_capacity(FILE_BUFFER, f)),
                Err(e) => Box::new(FailingRead(Some(e))),
            },
        };
        Scan::new(input)
    }

    /// The messages on one topic (e.g. [`Topic::key`](crate::Topic::key)), errors included as
    /// in [`McapReader::messages`].
    pub fn messages_on<'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = Result<RecordedMessage>> + 'a {
        self.messages()
            .filter(move |m| m.as_ref().map_or(true, |m| m.topic == topic))
    }

    /// Metadata records in file order, up to the first structural error.
    pub fn metadata(&self) -> Vec<(String, BTreeMap<String, String>)> {
        self.read_recovering().metadata
    }

    /// Reads everything that can be read: the messages and metadata up to a truncation or
    /// damage, and why reading stopped early, if it did.
    pub fn read_recovering(&self) -> Recording {
        let mut rec = Recording::default();
        for item in self.items() {
            match item {
                Item::Message(Ok(m)) => rec.messages.push(m),
                Item::Message(Err(e)) => rec.undecodable.push(e.to_string()),
                Item::Metadata(name, map) => rec.metadata.push((name, map)),
                Item::Stopped(why) => rec.truncated = Some(why),
            }
        }
        rec
    }
}

/// A reader that fails once with the error it holds (a file that could not be reopened).
struct FailingRead(Option<std::io::Error>);

impl Read for FailingRead {
    fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
        Err(self
            .0
            .take()
            .unwrap_or_else(|| std::io::Error::other("the recording could not be reopened")))
    }
}

/// What one step of a scan found ([`McapReader::items`]).
// One exists at a time, returned by value: boxing the message would allocate per message.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub enum Item {
    /// A message, or why it could not be decoded.
    Message(Result<RecordedMessage>),
    /// A metadata record: its name and entries.
    Metadata(String, BTreeMap<String, String>),
    /// Why reading stopped before the end of a complete file (truncated, damaged, unreadable);
    /// the last item.
    Stopped(String),
}

/// What one step of the scan found.
#[allow(clippy::large_enum_variant)]
enum Scanned {
    Message(Result<RecordedMessage>),
    Metadata(String, BTreeMap<String, String>),
    /// A structural error: the scan ends.
    Fatal(mcap::McapError),
    /// The file could not be read: the scan ends.
    Unreadable(std::io::Error),
}

/// A channel as needed to decode its messages.
struct ChannelInfo {
    topic: String,
    schema: String,
    encoding: String,
}

/// A linear scan of an MCAP file with every length bounded by [`MAX_RECORD_LEN`] (the mcap
/// crate's `MessageStream` sets no bound inside chunks, so a damaged length there could ask
/// for exabytes), chunk CRCs checked before any record of the chunk is used.
struct Scan<'a> {
    input: Box<dyn Read + 'a>,
    reader: LinearReader,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
    done: bool,
}

impl<'a> Scan<'a> {
    fn new(input: Box<dyn Read + 'a>) -> Self {
        let options = LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_LEN)
            .with_prevalidate_chunk_crcs(true);
        Self {
            input,
            reader: LinearReader::new_with_options(options),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            done: false,
        }
    }

    /// The next message, metadata record or fatal error; `None` at the end.
    fn next_item(&mut self) -> Option<Scanned> {
        while !self.done {
            let record = match self.next_record()? {
                Ok(r) => r,
                Err(e) => {
                    self.done = true;
                    return Some(e);
                }
            };
            match record {
                Record::Schema { header, .. } => {
                    self.schemas.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    let info = ChannelInfo {
                        topic: c.topic,
                        schema,
                        encoding: c.message_encoding,
                    };
                    self.channels.insert(c.id, info);
                }
                // The plot channels are derived views of the other channels, not messages.
                Record::Message { header, .. } if self.is_plot(header.channel_id) => {}
                Record::Message { header, data } => {
                    return Some(Scanned::Message(self.decode(&header, &data)));
                }
                Record::Metadata(m) => return Some(Scanned::Metadata(m.name, m.metadata)),
                _ => {}
            }
        }
        None
    }

    /// The next raw record, feeding the sans-I/O reader from the input (a read of 0 bytes
    /// is the end of the file, which the reader judges: complete, or truncated).
    fn next_record(&mut self) -> Option<std::result::Result<Record<'static>, Scanned>> {
        loop {
            match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let buf = self.reader.insert(need);
                    let n = loop {
                        match self.input.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Some(Err(Scanned::Unreadable(e))),
                        }
                    };
                    self.reader.notify_read(n);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(
                        mcap::parse_record(opcode, data)
                            .map(Record::into_owned)
                            .map_err(Scanned::Fatal),
                    );
                }
                Err(e) => return Some(Err(Scanned::Fatal(e))),
            }
        }
    }

    fn is_plot(&self, channel_id: u16) -> bool {
        self.channels
            .get(&channel_id)
            .is_some_and(|c| crate::plot::is_plot_schema(&c.schema))
    }

    fn decode(&self, header: &MessageHeader, data: &[u8]) -> Result<RecordedMessage> {
        let Some(channel) = self.channels.get(&header.channel_id) else {
            return Err(ProtocolError::UnknownSchema {
                topic: format!("<unknown channel {}>", header.channel_id),
                schema: String::new(),
                encoding: String::new(),
            });
        };
        let decoded = if channel.encoding == schema::MESSAGE_ENCODING {
            Message::decode_by_schema(&channel.schema, data)
        } else {
            None
        };
        let message = decoded.ok_or_else(|| ProtocolError::UnknownSchema {
            topic: channel.topic.clone(),
            schema: channel.schema.clone(),
            encoding: channel.encoding.clone(),
        })??;
        Ok(RecordedMessage {
            topic: channel.topic.clone(),
            log_time_ns: header.log_time,
            publish_time_ns: header.publish_time,
            sequence: header.sequence,
            message,
        })
    }
}

/// Iterator over the messages of a recording; see [`McapReader::messages`].
pub struct Messages<'a> {
    scan: Scan<'a>,
}

impl std::fmt::Debug for Messages<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Messages")
            .field("done", &self.scan.done)
            .finish_non_exhaustive()
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<RecordedMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.scan.next_item()? {
                Scanned::Message(m) => return Some(m),
                Scanned::Metadata(..) => {}
                Scanned::Fatal(e) => return Some(Err(ProtocolError::Mcap(e))),
                Scanned::Unreadable(source) => {
                    return Some(Err(ProtocolError::Io {
                        context: "reading the recording".into(),
                        error: source,
                    }))
                }
            }
        }
    }
}

/// Iterator over every record of a recording; see [`McapReader::items`].
pub struct Items<'a> {
    scan: Scan<'a>,
}

impl std::fmt::Debug for Items<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Items")
            .field("done", &self.scan.done)
            .finish_non_exhaustive()
    }
}

impl Iterator for Items<'_> {
    type Item = Item;

    fn next(&mut self) -> Option<Item> {
        Some(match self.scan.next_item()? {
            Scanned::Message(m) => Item::Message(m),
            Scanned::Metadata(name, map) => Item::Metadata(name, map),
            Scanned::Fatal(e) => Item::Stopped(e.to_string()),
            Scanned::Unreadable(e) => Item::Stopped(format!("reading the file: {e}")),
        })
    }
}
