//! The command subscriber: site-common's one receive path ([`teleop_site::receive`]) with the
//! slave's checks ([`CommandValidator`]). Each payload is validated on Zenoh's thread,
//! recorded (rejected ones too, when they decoded), counted, and — if valid — queued for the
//! loop, which takes the newest (or, with `--playout-ms`, the newest the playout buffer
//! releases). Rejections are counted per reason, recorded as events (the log is rate-limited
//! by the event logger), and noted for the loop, which puts the slave in safe mode.

use std::sync::Arc;

use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{SessionName, SlaveCommand, Topic};
use teleop_site::events::EventSink;
use teleop_site::receive::{self, Receiver};
use teleop_site::zenoh::pubsub::Subscriber;
use teleop_site::zenoh::Session;
use teleop_site::Result;

use crate::validate::{CommandValidator, Rejection};

/// What the callback shares with the loop.
pub type Inbox = receive::Inbox<SlaveCommand, Rejection>;
/// A valid command as the loop takes it.
pub type Received = receive::Received<SlaveCommand>;
/// The newest rejection, for the loop.
pub type RejectionNote = receive::RejectionNote<Rejection>;

/// Declares the subscriber of `teleop/<session>/cmd` feeding `inbox`; a command's sequence
/// number must rise until the master has been silent for the limits' `sequence_reset_ns`.
pub fn subscribe(
    session: &Session,
    name: &SessionName,
    validator: CommandValidator,
    inbox: Arc<Inbox>,
    recorder: Option<RecorderHandle>,
    events: EventSink,
) -> Result<Subscriber<()>> {
    let reset_ns = validator.limits().sequence_reset_ns;
    let receiver = Receiver::new(validator, reset_ns, inbox, recorder, events);
    receive::subscribe(session, name, Topic::Cmd, receiver)
}
