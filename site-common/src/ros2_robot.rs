//! The Zenoh side of a ROS 2 robot as the slave device (issue 11 §2): subscribes its
//! `sensor_msgs/msg/JointState` (and optionally a `geometry_msgs/msg/WrenchStamped`), publishes
//! its `std_msgs/msg/Float64MultiArray` effort command, the way rmw_zenoh does
//! (`teleop_protocol::ros2::rmw_zenoh`: data key expressions with the RIHS01 hash, a 33-byte
//! attachment on every sample, liveliness tokens for the node, the subscriptions and the
//! publisher, so `ros2 node list` / `ros2 topic info` on the robot's side see teleop).
//!
//! **The loop's side**: Zenoh's callback threads decode each joint state (picking the mapped
//! joints by name) and store the pick with its arrival time in a [`LatestSlot`]; the loop
//! [`Ros2RobotLink::newest`] loads it without waiting or allocating, and
//! [`Ros2RobotLink::command`] encodes the command into a reused buffer and puts it
//! (`qos::ROS2_ROBOT`: `RealTime`, `Drop`, express; what Zenoh does inside `put` is its own,
//! as for every publisher of the sites). A sample that cannot be used (malformed, a mapped
//! joint missing, a non-finite value) is counted and never stored, and said on stderr from the
//! callback thread with its reason, at most once a second per topic
//! ([`crate::ratelog::RateLimitedLog`], as for rejected commands).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use teleop_protocol::qos;
use teleop_protocol::ros2::rmw_zenoh::{self, Attachment, EntityKind, NodeInfo, Qos, TopicInfo};
use teleop_protocol::ros2::robot::{
    self, JointPick, WrenchSample, EFFORT_CAPACITY, FLOAT64_MULTI_ARRAY, JOINT_STATE, MAX_JOINTS,
    WRENCH_STAMPED,
};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::clock;
use crate::error::{Result, SiteError};
use crate::ratelog::RateLimitedLog;
use crate::ros2_robot_config::Ros2RobotConfig;
use crate::slot::LatestSlot;

/// A stored sample and its arrival, site clock ns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arrived<T> {
    /// The sample.
    pub sample: T,
    /// When it arrived.
    pub received_ns: u64,
    /// Its transit, ns: the attachment's source timestamp (the publisher's CLOCK_REALTIME at
    /// its put, as rmw_zenoh stamps it) to its arrival on this host's CLOCK_REALTIME; `None`
    /// without an attachment, or for a stamp ahead of ours.
    pub transit_ns: Option<u64>,
}

/// The arrival stamps of a sample, taken first thing in the callback: (site clock,
/// CLOCK_REALTIME), ns.
fn stamps() -> (u64, u64) {
    (clock::now_ns(), clock::unix_ns())
}

/// `sample`, decoded from Zenoh's `s` that arrived at `(site_ns, unix_ns)`.
fn arrived<T>(sample: T, s: &Sample, (site_ns, unix_ns): (u64, u64)) -> Arrived<T> {
    let transit_ns = s
        .attachment()
        .and_then(|a| Attachment::decode(&a.to_bytes()).ok())
        .and_then(|a| u64::try_from(a.source_timestamp_ns).ok())
        .and_then(|sent| unix_ns.checked_sub(sent));
    Arrived {
        sample,
        received_ns: site_ns,
        transit_ns,
    }
}

/// What the link counted.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RobotLinkCounts {
    /// Joint states stored.
    pub joint_states: u64,
    /// Joint states that could not be used.
    pub joint_states_rejected: u64,
    /// Wrenches stored.
    pub wrenches: u64,
    /// Wrenches that could not be used.
    pub wrenches_rejected: u64,
    /// Effort commands put.
    pub commands: u64,
    /// Puts Zenoh refused.
    pub commands_failed: u64,
}

/// One subscribed topic's counts.
#[derive(Debug, Default)]
struct Tally {
    stored: AtomicU64,
    rejected: AtomicU64,
}

/// The subscribed topics, as indices of [`Counters`]' tallies and log reasons.
#[derive(Clone, Copy)]
enum Stream {
    JointState = 0,
    Wrench = 1,
}

impl Stream {
    fn name(self) -> &'static str {
        match self {
            Self::JointState => "joint state",
            Self::Wrench => "wrench",
        }
    }
}

/// What the callbacks count, and their rate-limited say of a sample not used.
#[derive(Debug)]
struct Counters {
    tallies: [Tally; 2],
    log: RateLimitedLog<2>,
}

impl Counters {
    fn new() -> Self {
        Self {
            tallies: Default::default(),
            log: RateLimitedLog::new(REJECTION_LOG_INTERVAL_NS),
        }
    }

    fn tally(&self, s: Stream) -> &Tally {
        &self.tallies[s as usize]
    }
}

/// At most one line a second per stream about samples not used.
const REJECTION_LOG_INTERVAL_NS: u64 = 1_000_000_000;

/// The robot link. See the module documentation.
pub struct Ros2RobotLink {
    // Declaration order is drop order: entities before their node's token and the session.
    _joint_sub: Subscriber<()>,
    _wrench_sub: Option<Subscriber<()>>,
    publisher: Publisher<'static>,
    _tokens: Vec<LivelinessToken>,
    _own_session: Option<Session>,
    joints: Arc<LatestSlot<Arrived<JointPick>>>,
    wrench: Arc<LatestSlot<Arrived<WrenchSample>>>,
    counters: Arc<Counters>,
    gid: [u8; 16],
    seq: i64,
    buf: Vec<u8>,
    effort: [f64; MAX_JOINTS],
    command_joints: usize,
    commands: u64,
    commands_failed: u64,
}

impl std::fmt::Debug for Ros2RobotLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ros2RobotLink").finish_non_exhaustive()
    }
}

fn err(what: impl std::fmt::Display) -> SiteError {
    SiteError::config("--device-config", what.to_string())
}

/// A peer session connecting to the robot's router at `connect`, as rmw_zenoh's own nodes do
/// (peer mode, multicast scouting off): Zenoh keeps retrying in the background, so the robot
/// side may come up after the site (a client session would fail at once).
fn open_robot_session(connect: &[String]) -> Result<Session> {
    let mut config = zenoh::Config::default();
    let endpoints = serde_json::to_string(connect).map_err(err)?;
    for (key, value) in [
        ("mode", "\"peer\""),
        ("connect/endpoints", endpoints.as_str()),
        ("scouting/multicast/enabled", "false"),
    ] {
        crate::session::insert(&mut config, "--device-config", key, value)?;
    }
    crate::session::insert_transport_queue(&mut config)?;
    zenoh::open(config).wait().map_err(|e| {
        SiteError::zenoh(
            format!("--device ros2: opening a session to {connect:?}"),
            e,
        )
    })
}

/// The names and keys of the link's entities.
struct Entities<'a> {
    config: &'a Ros2RobotConfig,
    session: &'a Session,
    zid: String,
    registry: teleop_protocol::ros2::Registry,
}

impl Entities<'_> {
    fn node(&self) -> NodeInfo<'_> {
        NodeInfo {
            domain: self.config.domain_id,
            zid: &self.zid,
            node_id: 0,
            namespace: "/",
            name: &self.config.node,
        }
    }

    /// The data key and the liveliness token of entity `id` on `topic` of `full_type`.
    fn declare(
        &self,
        id: u32,
        kind: EntityKind,
        topic: &str,
        full_type: &str,
    ) -> Result<(String, String)> {
        let hash = self.registry.type_hash(full_type).map_err(err)?;
        let info = TopicInfo {
            name: topic,
            full_type,
            type_hash: &hash,
            qos: Qos {
                reliable: true,
                transient_local: false,
                depth: rmw_zenoh::DEFAULT_DEPTH,
            },
        };
        rmw_zenoh::entity_keys(&self.node(), id, kind, &info).map_err(err)
    }

    fn token(&self, key: &str) -> Result<LivelinessToken> {
        self.session
            .liveliness()
            .declare_token(key.to_owned())
            .wait()
            .map_err(|e| SiteError::zenoh(format!("--device ros2: declaring the token {key}"), e))
    }
}

impl Ros2RobotLink {
    /// Declares the robot's subscriptions and the command publisher on `site_session` (or on
    /// a session of its own when the file names `connect` endpoints).
    pub fn start(config: &Ros2RobotConfig, site_session: &Session) -> Result<Self> {
        let own = if config.connect.is_empty() {
            None
        } else {
            Some(open_robot_session(&config.connect)?)
        };
        let session = own.as_ref().unwrap_or(site_session);
        let e = Entities {
            config,
            session,
            zid: session.zid().to_string(),
            registry: teleop_protocol::ros2::Registry::standard().map_err(err)?,
        };
        let node_token =
            rmw_zenoh::liveliness_token(&e.node(), 0, EntityKind::Node, None).map_err(err)?;
        let mut tokens = vec![e.token(&node_token)?];
        let counters = Arc::new(Counters::new());
        let joints = Arc::new(LatestSlot::new());
        let wrench = Arc::new(LatestSlot::new());
        let (key, token) =
            e.declare(1, EntityKind::Subscriber, &config.joint_states, JOINT_STATE)?;
        let picked: Vec<String> = config
            .axis_joints()
            .into_iter()
            .map(str::to_owned)
            .collect();
        let joint_sub = subscribe(session, &key, Stream::JointState, &joints, &counters, {
            move |b: &[u8]| robot::pick_joints(b, &picked)
        })?;
        tokens.push(e.token(&token)?);
        let wrench_sub = match &config.wrench {
            None => None,
            Some(topic) => {
                let (key, token) = e.declare(2, EntityKind::Subscriber, topic, WRENCH_STAMPED)?;
                tokens.push(e.token(&token)?);
                Some(subscribe(
                    session,
                    &key,
                    Stream::Wrench,
                    &wrench,
                    &counters,
                    robot::wrench,
                )?)
            }
        };
        let (key, token) = e.declare(
            3,
            EntityKind::Publisher,
            &config.effort_command,
            FLOAT64_MULTI_ARRAY,
        )?;
        let publisher = crate::qos::apply(session.declare_publisher(key.clone()), qos::ROS2_ROBOT)
            .wait()
            .map_err(|e| {
                SiteError::zenoh(
                    format!("--device ros2: declaring the publisher of {key}"),
                    e,
                )
            })?;
        tokens.push(e.token(&token)?);
        Ok(Self {
            _joint_sub: joint_sub,
            _wrench_sub: wrench_sub,
            publisher,
            gid: rmw_zenoh::gid_of_token(&token),
            _tokens: tokens,
            _own_session: own,
            joints,
            wrench,
            counters,
            seq: 0,
            buf: Vec::with_capacity(EFFORT_CAPACITY),
            effort: [0.0; MAX_JOINTS],
            command_joints: config.command_joints.len(),
            commands: 0,
            commands_failed: 0,
        })
    }

    /// The newest joint state's pick (the loop's call: no wait, no allocation).
    pub fn newest(&self) -> Option<Arrived<JointPick>> {
        self.joints.load().map(|(v, _)| v)
    }

    /// The newest wrench.
    pub fn newest_wrench(&self) -> Option<Arrived<WrenchSample>> {
        self.wrench.load().map(|(v, _)| v)
    }

    /// Publishes the effort command: `effort[joint index] = value` for each pair, zero on the
    /// controller's other joints.
    pub fn command(&mut self, efforts: impl Iterator<Item = (usize, f64)>) {
        self.effort = [0.0; MAX_JOINTS];
        for (i, v) in efforts {
            if let Some(e) = self.effort.get_mut(i) {
                *e = if v.is_finite() { v } else { 0.0 };
            }
        }
        robot::encode_effort(&self.effort[..self.command_joints], &mut self.buf);
        self.seq += 1;
        let attachment = Attachment {
            sequence_number: self.seq,
            source_timestamp_ns: i64::try_from(clock::unix_ns()).unwrap_or(i64::MAX),
            gid: self.gid,
        };
        let put = self
            .publisher
            .put(self.buf.as_slice())
            .attachment(attachment.encode().to_vec())
            .wait();
        if put.is_ok() {
            self.commands += 1;
        } else {
            self.commands_failed += 1;
        }
    }

    /// The counts so far.
    pub fn counts(&self) -> RobotLinkCounts {
        let c = &self.counters;
        RobotLinkCounts {
            joint_states: c.tally(Stream::JointState).stored.load(Ordering::Relaxed),
            joint_states_rejected: c.tally(Stream::JointState).rejected.load(Ordering::Relaxed),
            wrenches: c.tally(Stream::Wrench).stored.load(Ordering::Relaxed),
            wrenches_rejected: c.tally(Stream::Wrench).rejected.load(Ordering::Relaxed),
            commands: self.commands,
            commands_failed: self.commands_failed,
        }
    }
}

impl Drop for Ros2RobotLink {
    /// A last zero command: a forward command controller holds the last effort it got.
    fn drop(&mut self) {
        self.command(std::iter::empty());
    }
}

/// Subscribes `key`: each payload `decode`d, stamped and stored in `slot`, or counted and said
/// (rate-limited) when it cannot be used.
fn subscribe<T, D>(
    session: &Session,
    key: &str,
    stream: Stream,
    slot: &Arc<LatestSlot<Arrived<T>>>,
    counters: &Arc<Counters>,
    decode: D,
) -> Result<Subscriber<()>>
where
    T: Copy + Send + Sync + 'static,
    D: Fn(&[u8]) -> teleop_protocol::Result<T> + Send + Sync + 'static,
{
    let (slot, counters) = (Arc::clone(slot), Arc::clone(counters));
    session
        .declare_subscriber(key.to_owned())
        .callback(move |s: Sample| {
            let at = stamps();
            let tally = counters.tally(stream);
            match decode(&s.payload().to_bytes()) {
                Ok(sample) => {
                    slot.store(arrived(sample, &s, at));
                    tally.stored.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => {
                    tally.rejected.fetch_add(1, Ordering::Relaxed);
                    counters.log.warn(
                        stream as usize,
                        format_args!(
                            "slave-site: --device ros2: a {} not used: {e}",
                            stream.name()
                        ),
                    );
                }
            }
        })
        .wait()
        .map_err(|e| {
            SiteError::zenoh(
                format!("--device ros2: declaring the subscriber of {key}"),
                e,
            )
        })
}
