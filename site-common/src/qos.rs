//! Where teleop's QoS profiles meet Zenoh: the only module that names Zenoh's QoS types.
//!
//! [`teleop_protocol::qos`] says what each stream needs (control: `RealTime`, `Drop`, express;
//! events and observer states: `Data`, `Drop`); this module maps those onto Zenoh publisher
//! builders and declares the publishers and subscribers of a site's topics, with the key
//! expressions of [`teleop_protocol::keys`].

use teleop_protocol::qos::{self, CongestionControl, Priority, QosProfile};
use teleop_protocol::{CdrMessage, SessionName, Topic, MAX_ENCODED_LEN};
use zenoh::pubsub::{Publisher, PublisherBuilder, Subscriber};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::error::{Result, SiteError};

/// Zenoh's priority for ours (the numbering is the same).
pub fn priority(p: Priority) -> zenoh::qos::Priority {
    use zenoh::qos::Priority as Z;
    match p {
        Priority::RealTime => Z::RealTime,
        Priority::InteractiveHigh => Z::InteractiveHigh,
        Priority::InteractiveLow => Z::InteractiveLow,
        Priority::DataHigh => Z::DataHigh,
        Priority::Data => Z::Data,
        Priority::DataLow => Z::DataLow,
        Priority::Background => Z::Background,
    }
}

/// Zenoh's congestion control for ours.
pub fn congestion_control(c: CongestionControl) -> zenoh::qos::CongestionControl {
    match c {
        CongestionControl::Drop => zenoh::qos::CongestionControl::Drop,
        CongestionControl::Block => zenoh::qos::CongestionControl::Block,
    }
}

/// Applies `profile` to a publisher builder.
pub fn apply<'a, 'b>(
    builder: PublisherBuilder<'a, 'b>,
    profile: QosProfile,
) -> PublisherBuilder<'a, 'b> {
    builder
        .priority(priority(profile.priority))
        .congestion_control(congestion_control(profile.congestion_control))
        .express(profile.express)
}

/// The transmission-queue settings every site session gets (see [`crate::session::config`]),
/// whatever its config file says: they are part of how the control streams are delivered.
///
/// An express message takes a batch of its own, and Zenoh's default `RealTime` queue holds two
/// (`transport/link/tx/queue/size`): when Zenoh's transmit task is kept from running for two
/// periods — by the sites' own real-time loops on a two-core machine, or by the host — the
/// third command was dropped, silently, after the loop had waited up to
/// `wait_before_drop` (1 ms) inside `put`. Measured before this (2026-12-21): in 4 of 16 runs
/// of `tests/tests/slave_restart.rs` on a quiet host, one to seven of ~1290 commands never
/// reached the new slave; after it, none in the 37 of 38 runs that reached that check.
/// Sixteen batches (Zenoh's maximum) ride out 16 ms of a stalled transmit task at 1 kHz; once
/// all sixteen are full the link is stalled anyway, and a newer command follows, so a
/// droppable message is dropped at once instead of holding the loop.
pub const TRANSPORT_QUEUE: [(&str, &str); 2] = [
    ("transport/link/tx/queue/size/real_time", "16"),
    (
        "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
        "0",
    ),
];

/// A publisher of one topic with its profile and a reused encoding buffer.
#[derive(Debug)]
pub struct TopicPublisher {
    publisher: Publisher<'static>,
    buf: Vec<u8>,
    key: String,
}

impl TopicPublisher {
    /// Declares the publisher of `topic` in `session_name`, with the topic's QoS profile.
    pub fn declare(session: &Session, session_name: &SessionName, topic: Topic) -> Result<Self> {
        let key = topic.key(session_name);
        let publisher = apply(session.declare_publisher(key.clone()), qos::profile(topic))
            .wait()
            .map_err(|e| SiteError::zenoh(format!("declaring the publisher of {key}"), e))?;
        Ok(Self {
            publisher,
            buf: Vec::with_capacity(MAX_ENCODED_LEN),
            key,
        })
    }

    /// Encodes `msg` to CDR (into the reused buffer) and puts it. With `CongestionControl::Drop`
    /// Zenoh does not wait for room in its queues; what Zenoh does inside `put` (it copies the
    /// payload into its own buffers, which allocates) is outside our control.
    pub fn put<M: CdrMessage>(&mut self, msg: &M) -> Result<()> {
        msg.encode_into(&mut self.buf);
        self.put_bytes_from_buf()
    }

    /// Puts raw bytes (tests use it to send malformed payloads).
    pub fn put_bytes(&mut self, bytes: &[u8]) -> Result<()> {
        self.buf.clear();
        self.buf.extend_from_slice(bytes);
        self.put_bytes_from_buf()
    }

    fn put_bytes_from_buf(&self) -> Result<()> {
        self.publisher
            .put(self.buf.as_slice())
            .wait()
            .map_err(|e| SiteError::zenoh(format!("publishing on {}", self.key), e))
    }

    /// The key expression.
    pub fn key(&self) -> &str {
        &self.key
    }
}

/// Declares a subscriber of `topic` in `session_name` whose callback gets each payload as a
/// contiguous byte slice (copied only if Zenoh received it in fragments). The callback runs on
/// Zenoh's threads; it should decode, validate and store into a [`crate::LatestSlot`].
/// Undeclared when the returned subscriber is dropped.
pub fn subscribe<F>(
    session: &Session,
    session_name: &SessionName,
    topic: Topic,
    on_payload: F,
) -> Result<Subscriber<()>>
where
    F: Fn(&[u8]) + Send + Sync + 'static,
{
    let key = topic.key(session_name);
    session
        .declare_subscriber(key.clone())
        .callback(move |sample: Sample| on_payload(&sample.payload().to_bytes()))
        .wait()
        .map_err(|e| SiteError::zenoh(format!("declaring the subscriber of {key}"), e))
}
