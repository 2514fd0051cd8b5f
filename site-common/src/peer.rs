//! Presence: this site's liveliness token, and a watch on the peer's.
//!
//! Each site declares `teleop/<session>/alive/<site>` (see [`teleop_protocol::keys::alive`]) for
//! as long as its session is open; Zenoh withdraws it when the site closes, crashes or loses the
//! link (after the transport's lease expires). A liveliness subscriber with history on the
//! peer's key learns of a token that existed before it started, and of each appearance and
//! disappearance after; its callback only updates atomics, which the loop reads.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use teleop_protocol::keys;
use teleop_protocol::{SessionName, SiteName};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::error::{Result, SiteError};

#[derive(Debug, Default)]
struct PeerFlags {
    alive: AtomicBool,
    appearances: AtomicU64,
    disappearances: AtomicU64,
}

/// This site's token and the peer's presence. Dropping it withdraws the token.
#[derive(Debug)]
pub struct PeerWatch {
    flags: Arc<PeerFlags>,
    _token: LivelinessToken,
    _subscriber: Subscriber<()>,
}

impl PeerWatch {
    /// Declares `me`'s token in `session_name` and starts watching `peer`'s.
    pub fn start(
        session: &Session,
        session_name: &SessionName,
        me: &SiteName,
        peer: &SiteName,
    ) -> Result<Self> {
        let my_key = keys::alive(session_name, me);
        let token = session
            .liveliness()
            .declare_token(my_key.clone())
            .wait()
            .map_err(|e| SiteError::zenoh(format!("declaring the liveliness token {my_key}"), e))?;
        let flags = Arc::new(PeerFlags::default());
        let cb_flags = Arc::clone(&flags);
        let peer_key = keys::alive(session_name, peer);
        let subscriber = session
            .liveliness()
            .declare_subscriber(peer_key.clone())
            .history(true)
            .callback(move |sample: Sample| on_liveliness(&cb_flags, sample.kind()))
            .wait()
            .map_err(|e| {
                SiteError::zenoh(format!("watching the liveliness token {peer_key}"), e)
            })?;
        Ok(Self {
            flags,
            _token: token,
            _subscriber: subscriber,
        })
    }

    /// Whether the peer's token is there now.
    pub fn peer_alive(&self) -> bool {
        self.flags.alive.load(Ordering::Acquire)
    }

    /// How many times the peer's token appeared.
    pub fn appearances(&self) -> u64 {
        self.flags.appearances.load(Ordering::Acquire)
    }

    /// How many times the peer's token disappeared.
    pub fn disappearances(&self) -> u64 {
        self.flags.disappearances.load(Ordering::Acquire)
    }
}

fn on_liveliness(flags: &PeerFlags, kind: SampleKind) {
    match kind {
        SampleKind::Put => {
            if !flags.alive.swap(true, Ordering::AcqRel) {
                flags.appearances.fetch_add(1, Ordering::AcqRel);
            }
        }
        SampleKind::Delete => {
            if flags.alive.swap(false, Ordering::AcqRel) {
                flags.disappearances.fetch_add(1, Ordering::AcqRel);
            }
        }
    }
}
