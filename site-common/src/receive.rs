//! One receive path for both sites (issue 15 §3): the slave's commands and the master's slave
//! states arrive through the same typed subscription. Its callback, on Zenoh's thread,
//! decodes and checks each payload with the site's [`Validate`], applies the one sequence
//! and epoch rule ([`crate::sequence`]), records, counts rejections per reason (reasons are
//! values; the detail is an inline [`Reason`]: nothing allocates), notes the newest rejection
//! for the loop, and queues each valid sample on a [`PlayoutFeed`]. The loop drains the feed
//! into its [`Playout`] — with `--playout-ms` a de-jitter buffer, without it
//! [`Playout::latest`], which hands over the newest sample at once — so a sample reaches the
//! loop one way, with the buffer on or off.
//!
//! The sequence rule runs after the site's own checks, so a payload rejected for another
//! reason never becomes the sequence baseline.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{EventKind, FaultCode, Message, Reason, SessionName, Topic};

use crate::clock::{LocalNs, PeerNs};
use crate::events::EventSink;
use crate::playout::{PlayoutFeed, Sample};
use crate::sequence::SequenceGate;
use crate::slot::LatestSlot;
use crate::zenoh::pubsub::Subscriber;
use crate::zenoh::Session;
use crate::{clock, qos, Result};

/// Most reasons a [`RejectReason`] may have (the counters are a fixed array).
pub const MAX_REASONS: usize = 8;

/// Samples the feed holds for the loop: a stalled loop's worth at 1 kHz and more. When full the
/// oldest goes (the loop wants the newest).
pub const FEED_CAPACITY: usize = 4096;

/// Why a site rejects a payload: a closed set of values, each with its summary name and the
/// fault it puts the site in.
pub trait RejectReason: Copy + Eq + Send + Sync + std::fmt::Debug + 'static {
    /// Every reason, in the order of the summary (at most [`MAX_REASONS`]).
    const ALL: &'static [Self];
    /// Name in the summary and the log.
    fn name(self) -> &'static str;
    /// Fault code of the event (and, at the slave, of the safe mode it causes).
    fn fault(self) -> FaultCode;
    /// Position in [`RejectReason::ALL`].
    fn index(self) -> usize {
        Self::ALL.iter().position(|r| *r == self).unwrap_or(0)
    }
}

/// A rejected payload: why, the message if it decoded, and a one-line detail.
#[derive(Clone, Copy, Debug)]
pub struct Rejected<M, R> {
    /// Why.
    pub reason: R,
    /// The message, when the payload decoded.
    pub message: Option<M>,
    /// Human-readable detail (inline: building it allocates nothing).
    pub detail: Reason,
}

/// A site's checks of one message type. `check` decodes and checks what the message says
/// (session, axes, finiteness, limits); the sequence rule is the receive path's.
pub trait Validate: Send + 'static {
    /// The decoded message.
    type Msg: Copy + Send + Sync + Into<Message> + 'static;
    /// Why one is refused.
    type Reason: RejectReason;
    /// The reason for a sequence number not above the last accepted one.
    const STALE_SEQUENCE: Self::Reason;
    /// What the message is called in events (`command`, `state`).
    const NOUN: &'static str;
    /// Whether a rejected message that decoded is recorded too (the slave keeps what it
    /// refused, for the report's safety section; the master records only states it used).
    const RECORD_REJECTED: bool;

    /// The message in `bytes`, or why not.
    // Inline by design (the message and a 200-byte reason): a flood allocates nothing.
    #[allow(clippy::result_large_err)]
    fn check(
        &self,
        bytes: &[u8],
    ) -> std::result::Result<Self::Msg, Rejected<Self::Msg, Self::Reason>>;
    /// Its sequence number.
    fn seq(msg: &Self::Msg) -> u64;
    /// Its send time on the sender's clock: where a peer time enters the site.
    fn sent_ns(msg: &Self::Msg) -> PeerNs;
}

/// A valid message as the loop takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Received<M> {
    /// The message.
    pub msg: M,
    /// Site time at receipt, ns.
    pub received_ns: u64,
    /// Arrival number among all payloads (1, 2, …): orders messages and rejections.
    pub arrival: u64,
}

/// The newest rejection, for the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RejectionNote<R> {
    /// Why.
    pub reason: R,
    /// Arrival number of the rejected payload.
    pub arrival: u64,
}

/// What the callback shares with the loop: the feed, the newest rejection and the counts.
/// Counters are atomics; the feed and the slot are lock-free.
#[derive(Debug)]
pub struct Inbox<M: Copy, R: Copy> {
    /// Every valid sample, for the loop's [`Playout`](crate::playout::Playout).
    pub feed: PlayoutFeed<Received<M>>,
    /// The newest rejection.
    pub rejection: LatestSlot<RejectionNote<R>>,
    /// Payloads received.
    pub received: AtomicU64,
    /// Payloads that passed every check.
    pub accepted: AtomicU64,
    rejected: [AtomicU64; MAX_REASONS],
}

impl<M: Copy, R: RejectReason> Default for Inbox<M, R> {
    fn default() -> Self {
        Self {
            feed: PlayoutFeed::new(FEED_CAPACITY),
            rejection: LatestSlot::new(),
            received: AtomicU64::new(0),
            accepted: AtomicU64::new(0),
            rejected: Default::default(),
        }
    }
}

impl<M: Copy, R: RejectReason> Inbox<M, R> {
    /// Counts a rejection (the callback's, or one the loop makes, e.g. the slave's `too_old`).
    pub fn count(&self, reason: R) {
        if let Some(c) = self.rejected.get(reason.index()) {
            c.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Rejections of `reason` so far.
    pub fn rejected_of(&self, reason: R) -> u64 {
        self.rejected
            .get(reason.index())
            .map_or(0, |c| c.load(Ordering::Relaxed))
    }

    /// Rejections per reason name, in [`RejectReason::ALL`] order (for a summary; allocates).
    pub fn rejected_by_reason(&self) -> Vec<(&'static str, u64)> {
        R::ALL
            .iter()
            .map(|&r| (r.name(), self.rejected_of(r)))
            .collect()
    }

    /// Sum of every reason's rejections.
    pub fn rejected_total(&self) -> u64 {
        R::ALL.iter().map(|&r| self.rejected_of(r)).sum()
    }
}

/// The callback's state: the validator and the sequence gate (behind a mutex only Zenoh's
/// threads take), the inbox, the recorder and the event sink.
pub struct Receiver<V: Validate> {
    checks: Mutex<(V, SequenceGate)>,
    inbox: Arc<Inbox<V::Msg, V::Reason>>,
    recorder: Option<RecorderHandle>,
    events: EventSink,
}

impl<V: Validate> std::fmt::Debug for Receiver<V> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Receiver").field("noun", &V::NOUN).finish()
    }
}

impl<V: Validate> Receiver<V> {
    /// A receiver checking with `validator`; a sequence number must rise until the sender has
    /// been silent for `sequence_reset_ns` ([`crate::sequence`]).
    pub fn new(
        validator: V,
        sequence_reset_ns: u64,
        inbox: Arc<Inbox<V::Msg, V::Reason>>,
        recorder: Option<RecorderHandle>,
        events: EventSink,
    ) -> Self {
        Self {
            checks: Mutex::new((validator, SequenceGate::new(sequence_reset_ns))),
            inbox,
            recorder,
            events,
        }
    }

    /// Handles one payload received at `now_ns` (site clock).
    pub fn on_payload(&self, bytes: &[u8], now_ns: u64) {
        let arrival = self.inbox.received.fetch_add(1, Ordering::AcqRel) + 1;
        match self.check(bytes, now_ns) {
            Ok(msg) => {
                if let Some(r) = &self.recorder {
                    r.push(now_ns, msg);
                }
                self.inbox.accepted.fetch_add(1, Ordering::Relaxed);
                self.inbox.feed.push(Sample {
                    seq: V::seq(&msg),
                    sent_ns: V::sent_ns(&msg),
                    arrival_ns: LocalNs(now_ns),
                    value: Received {
                        msg,
                        received_ns: now_ns,
                        arrival,
                    },
                });
            }
            Err(rejected) => self.reject(&rejected, arrival, now_ns),
        }
    }

    /// The site's checks and then the sequence rule on `bytes` received at `now_ns`: the
    /// message (now the sequence baseline), or why not. No counting, recording or events.
    #[allow(clippy::result_large_err)] // see Validate::check
    pub fn check(
        &self,
        bytes: &[u8],
        now_ns: u64,
    ) -> std::result::Result<V::Msg, Rejected<V::Msg, V::Reason>> {
        let mut checks = self
            .checks
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let (validator, gate) = &mut *checks;
        let msg = validator.check(bytes)?;
        let seq = V::seq(&msg);
        if let Err(last) = gate.check(seq, now_ns) {
            return Err(Rejected {
                reason: V::STALE_SEQUENCE,
                message: Some(msg),
                detail: crate::events::reason(format_args!("seq {seq} after {last}")),
            });
        }
        gate.accept(seq, now_ns);
        Ok(msg)
    }

    fn reject(&self, r: &Rejected<V::Msg, V::Reason>, arrival: u64, now_ns: u64) {
        if let (true, Some(rec), Some(msg)) = (V::RECORD_REJECTED, &self.recorder, r.message) {
            rec.push(now_ns, msg);
        }
        self.inbox.count(r.reason);
        self.inbox.rejection.store(RejectionNote {
            reason: r.reason,
            arrival,
        });
        let seq = r.message.as_ref().map_or(0, V::seq);
        // Recorded every time; printed at most once a second per reason (the event logger's
        // rate limit for warnings).
        self.events.emit(
            now_ns,
            EventKind::Warning,
            r.reason.fault(),
            format_args!(
                "rejected {} (seq {seq}): {}: {}",
                V::NOUN,
                r.reason.name(),
                r.detail
            ),
        );
    }
}

/// Declares the subscriber of `topic` on `session`, feeding `receiver` with each payload and
/// its site time of receipt.
pub fn subscribe<V: Validate>(
    session: &Session,
    name: &SessionName,
    topic: Topic,
    receiver: Receiver<V>,
) -> Result<Subscriber<()>>
where
    Receiver<V>: Sync,
{
    qos::subscribe(session, name, topic, move |bytes| {
        receiver.on_payload(bytes, clock::now_ns());
    })
}
