//! The command subscriber: each payload is validated on Zenoh's thread, recorded, counted, and
//! — if valid — stored in a latest-value slot for the loop. Rejections are counted per reason,
//! recorded as events (the log is rate-limited by the event logger), and noted in a second slot
//! so the loop puts the slave in safe mode.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{EventKind, SessionName, SlaveCommand, Topic};
use teleop_site::events::EventSink;
use teleop_site::playout::{PlayoutFeed, Sample};
use teleop_site::zenoh::pubsub::Subscriber;
use teleop_site::zenoh::Session;
use teleop_site::{clock, qos, LatestSlot, Result};

use crate::validate::{CommandValidator, Rejected, Rejection};

/// A valid command as the loop takes it.
#[derive(Clone, Copy, Debug)]
pub struct Received {
    /// The command.
    pub cmd: SlaveCommand,
    /// Site time at receipt, ns.
    pub received_ns: u64,
    /// Arrival number among all payloads (1, 2, …): orders commands and rejections.
    pub arrival: u64,
}

/// The last rejection, for the loop.
#[derive(Clone, Copy, Debug)]
pub struct RejectionNote {
    /// Why.
    pub reason: Rejection,
    /// Arrival number of the rejected payload.
    pub arrival: u64,
}

/// What the callback shares with the loop. Counters are atomics; the slots are lock-free.
#[derive(Debug, Default)]
pub struct Inbox {
    /// The newest valid command.
    pub latest: LatestSlot<Received>,
    /// The newest rejection.
    pub rejection: LatestSlot<RejectionNote>,
    /// Payloads received.
    pub received: AtomicU64,
    /// Payloads that passed validation.
    pub accepted: AtomicU64,
    /// Rejections per reason, in [`Rejection::ALL`] order.
    pub rejected: [AtomicU64; 7],
    /// With `--playout-ms`: every valid command, for the loop's playout buffer.
    pub playout: Option<PlayoutFeed<Received>>,
}

impl Inbox {
    /// Counts a rejection (the callback's, or the loop's `too_old`).
    pub fn count(&self, reason: Rejection) {
        if let Some(c) = self.rejected.get(reason.index()) {
            c.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Rejections of `reason` so far.
    pub fn rejected_of(&self, reason: Rejection) -> u64 {
        self.rejected
            .get(reason.index())
            .map_or(0, |c| c.load(Ordering::Relaxed))
    }

    /// Handles one payload received at `now_ns`.
    pub fn on_payload(
        &self,
        validator: &Mutex<CommandValidator>,
        bytes: &[u8],
        now_ns: u64,
        recorder: Option<&RecorderHandle>,
        events: &EventSink,
    ) {
        let arrival = self.received.fetch_add(1, Ordering::AcqRel) + 1;
        let verdict = validator
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .check(bytes, now_ns);
        match verdict {
            Ok(cmd) => {
                if let Some(r) = recorder {
                    r.push(now_ns, cmd);
                }
                self.accepted.fetch_add(1, Ordering::Relaxed);
                let received = Received {
                    cmd,
                    received_ns: now_ns,
                    arrival,
                };
                self.latest.store(received);
                if let Some(feed) = &self.playout {
                    feed.push(Sample {
                        seq: cmd.seq,
                        sent_ns: cmd.send_time_ns,
                        arrival_ns: now_ns,
                        value: received,
                    });
                }
            }
            Err(rejected) => self.reject(&rejected, arrival, now_ns, recorder, events),
        }
    }

    fn reject(
        &self,
        r: &Rejected,
        arrival: u64,
        now_ns: u64,
        recorder: Option<&RecorderHandle>,
        events: &EventSink,
    ) {
        if let (Some(rec), Some(cmd)) = (recorder, r.command) {
            rec.push(now_ns, cmd);
        }
        self.count(r.reason);
        self.rejection.store(RejectionNote {
            reason: r.reason,
            arrival,
        });
        let seq = r.command.map_or(0, |c| c.seq);
        events.emit(
            now_ns,
            EventKind::Warning,
            r.reason.fault(),
            format_args!(
                "rejected command (seq {seq}): {}: {}",
                r.reason.name(),
                r.detail
            ),
        );
    }
}

/// Declares the subscriber of `teleop/<session>/cmd` feeding `inbox`.
pub fn subscribe(
    session: &Session,
    name: &SessionName,
    validator: CommandValidator,
    inbox: Arc<Inbox>,
    recorder: Option<RecorderHandle>,
    events: EventSink,
) -> Result<Subscriber<()>> {
    let validator = Mutex::new(validator);
    qos::subscribe(session, name, Topic::Cmd, move |bytes| {
        inbox.on_payload(
            &validator,
            bytes,
            clock::now_ns(),
            recorder.as_ref(),
            &events,
        );
    })
}
