//! `--ros2[=DOMAIN]`: a session seen from ROS 2 (issue 11 §3). What a site itself publishes on
//! the session — the master its commands, its master states and its events, the slave its
//! states and its events — is also published as `/teleop/<session>/{cmd,master,events}` and
//! `/teleop/<session>/{state,events}` with the `teleop_msgs` types (each message once, by the
//! site that sent it, though both sites record both directions), the way
//! rmw_zenoh publishes (`teleop_protocol::ros2::rmw_zenoh`): on the data key expression of
//! the topic's name, type and RIHS01 hash, each sample with its 33-byte attachment, and a
//! liveliness token for the node (`teleop_master` / `teleop_slave`) and for each publisher, so
//! that ROS 2 tools running on rmw_zenoh see and decode them (`deploy/ros2/teleop_msgs` is the
//! interface package they need).
//!
//! **Never in the loop's way**: the site hands its records to a [`Tap`] (the recorder's
//! lock-free path, as for the live view); a thread of its own, at normal priority, drains it
//! every 2 ms, encodes and puts with `CongestionControl::Drop` (`qos::ROS2_MIRROR`). A tap
//! that fills (the thread fell behind) drops records for the mirror only, counted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use teleop_protocol::recorder::{RecorderHandle, Tap, SCHEMAS};
use teleop_protocol::ros2::rmw_zenoh::{self, Attachment, EntityKind, NodeInfo, Qos, TopicInfo};
use teleop_protocol::{qos, SessionName, Topic};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::{Session, Wait};

use crate::error::{Result, SiteError};
use crate::tap_thread::TapThread;

/// Records the tap holds: 8 s of a 1 kHz site's ~4 records a tick.
const TAP_CAPACITY: usize = 32_768;
/// The thread's sleep when the tap is empty.
const IDLE: Duration = Duration::from_millis(2);
/// The depth announced in the publishers' tokens (they keep nothing: `Drop`).
const DEPTH: u32 = 10;

/// What the mirror did.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Ros2Counts {
    /// The ROS domain.
    pub domain: u32,
    /// Samples published.
    pub published: u64,
    /// Puts Zenoh refused.
    pub failed: u64,
    /// Records the tap dropped (the mirror fell behind the loop).
    pub dropped: u64,
}

/// One mirrored topic: its publisher, its token, its attachment state.
struct Mirrored {
    publisher: Publisher<'static>,
    _token: LivelinessToken,
    gid: [u8; 16],
    seq: i64,
}

/// The ROS 2 mirror of a site; see the module documentation.
pub struct Ros2Mirror {
    // Before the node's token: dropping the thread undeclares the publishers first.
    inner: TapThread<Ros2Counts>,
    _node: LivelinessToken,
}

impl std::fmt::Debug for Ros2Mirror {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ros2Mirror").finish_non_exhaustive()
    }
}

fn ros2_err(what: impl std::fmt::Display) -> SiteError {
    SiteError::config("--ros2", what.to_string())
}

impl Ros2Mirror {
    /// With `domain` (from `--ros2`), the mirror of what `site` (`master` or `slave`)
    /// publishes in `name`, on `session`: `own`, its topics (its events included); `None`
    /// without the flag. Errors name the flag: a session name that is not a ROS name (no
    /// `-`), a Zenoh declaration refused.
    pub fn start_opt(
        session: &Session,
        domain: Option<u32>,
        name: &SessionName,
        site: &'static str,
        own: &[Topic],
    ) -> Result<Option<Self>> {
        domain
            .map(|d| Self::start(session, d, name, site, own))
            .transpose()
    }

    fn start(
        session: &Session,
        domain: u32,
        name: &SessionName,
        site: &'static str,
        own: &[Topic],
    ) -> Result<Self> {
        let registry = teleop_protocol::ros2::teleop_registry().map_err(ros2_err)?;
        let zid = session.zid().to_string();
        let node_name = format!("teleop_{site}");
        let node = NodeInfo {
            domain,
            zid: &zid,
            node_id: 0,
            namespace: "/",
            name: &node_name,
        };
        let node_token =
            rmw_zenoh::liveliness_token(&node, 0, EntityKind::Node, None).map_err(ros2_err)?;
        let declare_token = |key: &str| {
            session
                .liveliness()
                .declare_token(key.to_owned())
                .wait()
                .map_err(|e| SiteError::zenoh(format!("--ros2: declaring the token {key}"), e))
        };
        let node_live = declare_token(&node_token)?;
        let mut topics: [Option<Mirrored>; 4] = Default::default();
        for (i, topic) in Topic::ALL.into_iter().enumerate() {
            if !own.contains(&topic) {
                continue;
            }
            let ros_topic = format!("/teleop/{name}/{}", topic.suffix());
            let full_type = SCHEMAS[topic.index()].0;
            let hash = registry.type_hash(full_type).map_err(ros2_err)?;
            let info = TopicInfo {
                name: &ros_topic,
                full_type,
                type_hash: &hash,
                qos: Qos {
                    reliable: true,
                    transient_local: false,
                    depth: DEPTH,
                },
            };
            let entity = u32::try_from(i + 1).unwrap_or(u32::MAX);
            let (key, token) = rmw_zenoh::entity_keys(&node, entity, EntityKind::Publisher, &info)
                .map_err(|e| {
                    ros2_err(format!(
                        "{e}; --ros2 needs a --session of letters, digits and '_'"
                    ))
                })?;
            let publisher =
                crate::qos::apply(session.declare_publisher(key.clone()), qos::ROS2_MIRROR)
                    .wait()
                    .map_err(|e| {
                        SiteError::zenoh(format!("--ros2: declaring the publisher of {key}"), e)
                    })?;
            topics[topic.index()] = Some(Mirrored {
                publisher,
                _token: declare_token(&token)?,
                gid: rmw_zenoh::gid_of_token(&token),
                seq: 0,
            });
        }
        let inner = TapThread::spawn("ros2-mirror", TAP_CAPACITY, move |tap, stop| {
            mirror(tap, stop, topics, site, domain)
        })
        .map_err(|e| ros2_err(format!("starting its thread: {e}")))?;
        let suffixes: Vec<&str> = own.iter().map(|t| t.suffix()).collect();
        eprintln!(
            "{site}: --ros2: publishing /teleop/{name}/{{{}}} to ROS 2 domain {domain} as node \
             /{node_name} (rmw_zenoh's conventions)",
            suffixes.join(",")
        );
        Ok(Self {
            inner,
            _node: node_live,
        })
    }

    /// `handle` (the recorder's, possibly already feeding a live view) also feeding the
    /// mirror, or a tap-only handle without one.
    pub fn feed(&self, handle: Option<RecorderHandle>) -> RecorderHandle {
        self.inner.feed(handle)
    }

    /// [`Ros2Mirror::feed`] when there is a mirror, else `handle` as it is.
    pub fn feed_opt(
        mirror: Option<&Self>,
        handle: Option<RecorderHandle>,
    ) -> Option<RecorderHandle> {
        TapThread::feed_opt(mirror.map(|m| &m.inner), handle)
    }

    /// Publishes what is left in the tap, stops, undeclares and returns the counts.
    pub fn finish(self) -> Ros2Counts {
        let (counts, dropped) = self.inner.finish();
        Ros2Counts { dropped, ..counts }
    }
}

/// The mirror thread: drain the tap, encode what this site published (not what it received,
/// nor another site's events), put with the attachment; at the stop, drain once more.
fn mirror(
    tap: &Tap,
    stop: &AtomicBool,
    mut topics: [Option<Mirrored>; 4],
    site: &str,
    domain: u32,
) -> Ros2Counts {
    let mut counts = Ros2Counts {
        domain,
        ..Ros2Counts::default()
    };
    let mut buf = Vec::with_capacity(teleop_protocol::MAX_ENCODED_LEN);
    loop {
        let stopping = stop.load(Ordering::Acquire);
        while let Some(r) = tap.pop() {
            if let teleop_protocol::Message::Event(e) = &r.message {
                if e.site.as_str() != site {
                    continue;
                }
            }
            let Some(Some(t)) = topics.get_mut(r.message.topic().index()) else {
                continue;
            };
            r.message.encode_into(&mut buf);
            t.seq += 1;
            let attachment = Attachment {
                sequence_number: t.seq,
                source_timestamp_ns: i64::try_from(r.log_time_ns).unwrap_or(i64::MAX),
                gid: t.gid,
            };
            let put = t
                .publisher
                .put(buf.as_slice())
                .attachment(attachment.encode().to_vec())
                .wait();
            if put.is_ok() {
                counts.published += 1;
            } else {
                counts.failed += 1;
            }
        }
        if stopping {
            return counts;
        }
        std::thread::sleep(IDLE);
    }
}
