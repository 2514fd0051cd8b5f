//! rmw_zenoh's conventions on the wire (issue 11 §1), from its source
//! (`rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`: `ADMIN_SPACE`, `mangle_name`,
//! `qos_to_keyexpr`, the `KeyexprIndex` order of a token; `attachment_helpers.cpp`:
//! `AttachmentData::serialize_to_zbytes`; `qos.cpp`: the default profile; `docs/design.md`,
//! "Topic and Service name mapping"):
//!
//! - **data key expression** `<domain>/<topic without the outer '/'>/<pkg>::msg::dds_::<Name>_/
//!   <RIHS01 hash>` — a subscriber of another type or hash never matches;
//! - **attachment** of every sample: sequence number (i64), source time (i64, ns since the Unix
//!   epoch), the publisher's 16-byte GID with its length (zenoh-ext serialization: fixed-width
//!   little-endian integers, a sequence's length as a LEB128 varint): 33 bytes. An rmw_zenoh
//!   subscriber drops a sample without it;
//! - **liveliness tokens** `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/
//!   <namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`, names with '/' mangled to '%', so that
//!   `ros2 node list` and `ros2 topic list` see the entity;
//! - **names**: ROS topic and node names (tokens of letters, digits and '_', none starting with
//!   a digit, no "__"): teleop's session names allow '-', which ROS does not — [`ros_name`]
//!   says so instead of mangling.

use crate::error::{ProtocolError, Result};

/// The DDS-style type name rmw_zenoh puts in keys: `std_msgs/msg/String` →
/// `std_msgs::msg::dds_::String_`.
pub fn dds_type_name(full_name: &str) -> Result<String> {
    match full_name.split('/').collect::<Vec<_>>()[..] {
        [pkg, kind, name] if !pkg.is_empty() && !name.is_empty() => {
            Ok(format!("{pkg}::{kind}::dds_::{name}_"))
        }
        _ => Err(ProtocolError::InvalidArgument(format!(
            "{full_name:?}: a ROS type is pkg/msg/Name"
        ))),
    }
}

fn valid_token(t: &str) -> bool {
    let mut chars = t.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !t.contains("__")
}

/// `name` as a fully qualified ROS name (`/a/b`), or why it is not one (`what` names the
/// setting in the error).
pub fn ros_name(what: &str, name: &str) -> Result<String> {
    let body = name.strip_prefix('/').unwrap_or(name);
    let bad = |why: &str| {
        Err(ProtocolError::InvalidArgument(format!(
            "{what} {name:?} is not a ROS name: {why} (ROS names are tokens of letters, \
             digits and '_' separated by '/', none starting with a digit, no \"__\")"
        )))
    };
    if body.is_empty() {
        return bad("it is empty");
    }
    for t in body.split('/') {
        if t.is_empty() {
            return bad("it has an empty token ('//' or a trailing '/')");
        }
        if !valid_token(t) {
            return bad(&format!("token {t:?}"));
        }
    }
    Ok(format!("/{body}"))
}

/// The data key expression of `topic` (a ROS name) of type `full_type` with hash `type_hash`.
pub fn topic_key(domain: u32, topic: &str, full_type: &str, type_hash: &str) -> Result<String> {
    let topic = ros_name("topic", topic)?;
    Ok(format!(
        "{domain}/{}/{}/{type_hash}",
        &topic[1..],
        dds_type_name(full_type)?
    ))
}

/// The 16-byte GID teleop gives a publisher in its [`Attachment`]s: the first bytes of the
/// SHA-256 of its liveliness token (unique per entity and session, stable across its life,
/// as rmw_zenoh's subscribers need to tell publishers apart).
pub fn gid_of_token(token: &str) -> [u8; 16] {
    use sha2::{Digest, Sha256};
    let d = Sha256::digest(token.as_bytes());
    let mut g = [0u8; 16];
    g.copy_from_slice(&d[..16]);
    g
}

/// Length of an [`Attachment`] on the wire.
pub const ATTACHMENT_LEN: usize = 33;

/// The attachment of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number, from 1.
    pub sequence_number: i64,
    /// Publication time, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

impl Attachment {
    /// The 33 bytes rmw_zenoh reads.
    pub fn encode(&self) -> [u8; ATTACHMENT_LEN] {
        let mut out = [0u8; ATTACHMENT_LEN];
        out[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        out[16] = 16; // the GID's length, a one-byte LEB128
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// An attachment from its bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        let bad = |why: &str| Err(ProtocolError::InvalidArgument(format!("attachment: {why}")));
        if bytes.len() != ATTACHMENT_LEN {
            return bad(&format!("{} bytes, expected {ATTACHMENT_LEN}", bytes.len()));
        }
        if bytes[16] != 16 {
            return bad(&format!("GID length {}, expected 16", bytes[16]));
        }
        let i64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(b)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Self {
            sequence_number: i64_at(0),
            source_timestamp_ns: i64_at(8),
            gid,
        })
    }
}

/// rmw_zenoh's default history depth (`qos.cpp`: `RMW_ZENOH_DEFAULT_HISTORY_DEPTH`); a depth
/// equal to it is left out of a token.
pub const DEFAULT_DEPTH: u32 = 42;

/// The QoS of a publisher or subscriber, as far as teleop uses it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (the default) or best effort.
    pub reliable: bool,
    /// Transient local (late joiners get the last samples) or volatile (the default).
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: u32,
}

impl Qos {
    /// `qos_to_keyexpr`: each policy that differs from rmw_zenoh's default profile as its
    /// `rmw_qos_*_policy_e` number, others empty; deadline, lifespan and liveliness default.
    pub fn token(&self) -> String {
        let reliability = if self.reliable { "" } else { "2" }; // BEST_EFFORT
        let durability = if self.transient_local { "1" } else { "" }; // TRANSIENT_LOCAL
        let depth = if self.depth == DEFAULT_DEPTH {
            String::new()
        } else {
            self.depth.to_string()
        };
        format!("{reliability}:{durability}:,{depth}:,:,:,,")
    }
}

/// What a liveliness token announces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscriber,
}

/// A publisher's or subscriber's topic in its token.
#[derive(Clone, Copy, Debug)]
pub struct TopicInfo<'a> {
    /// Fully qualified topic name.
    pub name: &'a str,
    /// `pkg/msg/Name`.
    pub full_type: &'a str,
    /// Its RIHS01 hash.
    pub type_hash: &'a str,
    /// Its QoS.
    pub qos: Qos,
}

/// The node a token belongs to.
#[derive(Clone, Copy, Debug)]
pub struct NodeInfo<'a> {
    /// ROS domain.
    pub domain: u32,
    /// The Zenoh session id, lowercase hex.
    pub zid: &'a str,
    /// The node's id within the session.
    pub node_id: u32,
    /// Namespace (`/` for none).
    pub namespace: &'a str,
    /// Node name.
    pub name: &'a str,
}

/// `mangle_name`: '/' → '%'.
fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The liveliness token of entity `entity_id` of `node` (`topic`: `None` for the node itself).
pub fn liveliness_token(
    node: &NodeInfo<'_>,
    entity_id: u32,
    kind: EntityKind,
    topic: Option<&TopicInfo<'_>>,
) -> Result<String> {
    let kind_str = match kind {
        EntityKind::Node => "NN",
        EntityKind::Publisher => "MP",
        EntityKind::Subscriber => "MS",
    };
    let ns = if node.namespace == "/" {
        "/".to_owned()
    } else {
        ros_name("namespace", node.namespace)?
    };
    if !valid_token(node.name) {
        ros_name("node name", node.name)?;
    }
    let mut token = format!(
        "@ros2_lv/{}/{}/{}/{entity_id}/{kind_str}/%/{}/{}",
        node.domain,
        node.zid,
        node.node_id,
        mangle(&ns),
        mangle(node.name)
    );
    if let Some(t) = topic {
        let name = ros_name("topic", t.name)?;
        token.push_str(&format!(
            "/{}/{}/{}/{}",
            mangle(&name),
            dds_type_name(t.full_type)?,
            t.type_hash,
            t.qos.token()
        ));
    }
    Ok(token)
}

/// The data key expression and the liveliness token of publisher or subscription `entity_id`
/// of `node` on `topic`: the two names of one entity, in `node`'s domain.
pub fn entity_keys(
    node: &NodeInfo<'_>,
    entity_id: u32,
    kind: EntityKind,
    topic: &TopicInfo<'_>,
) -> Result<(String, String)> {
    let key = topic_key(node.domain, topic.name, topic.full_type, topic.type_hash)?;
    let token = liveliness_token(node, entity_id, kind, Some(topic))?;
    Ok((key, token))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const STRING_HASH: &str =
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

    /// design.md's example, `chatter` in domain 0.
    #[test]
    fn the_data_key_of_chatter() {
        assert_eq!(
            topic_key(0, "/chatter", "std_msgs/msg/String", STRING_HASH).unwrap(),
            format!("0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}")
        );
        assert_eq!(
            topic_key(
                7,
                "teleop/s1/state",
                "teleop_msgs/msg/SlaveState",
                "RIHS01_x"
            )
            .unwrap(),
            "7/teleop/s1/state/teleop_msgs::msg::dds_::SlaveState_/RIHS01_x"
        );
    }

    /// Tokens captured from a running rmw_zenoh system (demo_nodes_cpp's talker, whose QoS is
    /// keep-last 7, and `ros2 topic echo` at depth 5), as published in other projects' tests.
    #[test]
    fn tokens_as_rmw_zenoh_declares_them() {
        let talker = NodeInfo {
            domain: 0,
            zid: "6eeb7dddf6026d46786c8f11706568af",
            node_id: 0,
            namespace: "/",
            name: "talker",
        };
        let topic = TopicInfo {
            name: "/chatter",
            full_type: "std_msgs/msg/String",
            type_hash: STRING_HASH,
            qos: Qos {
                reliable: true,
                transient_local: false,
                depth: 7,
            },
        };
        assert_eq!(
            liveliness_token(&talker, 11, EntityKind::Publisher, Some(&topic)).unwrap(),
            format!(
                "@ros2_lv/0/6eeb7dddf6026d46786c8f11706568af/0/11/MP/%/%/talker/%chatter/\
                 std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
            )
        );
        let echo = NodeInfo {
            zid: "22363ddafe5dc19901b95b42cce0393b",
            name: "_ros2cli_1106",
            ..talker
        };
        let sub = TopicInfo {
            qos: Qos {
                depth: 5,
                ..topic.qos
            },
            ..topic
        };
        assert_eq!(
            liveliness_token(&echo, 4, EntityKind::Subscriber, Some(&sub)).unwrap(),
            format!(
                "@ros2_lv/0/22363ddafe5dc19901b95b42cce0393b/0/4/MS/%/%/_ros2cli_1106/%chatter/\
                 std_msgs::msg::dds_::String_/{STRING_HASH}/::,5:,:,:,,"
            )
        );
        assert_eq!(
            liveliness_token(&talker, 0, EntityKind::Node, None).unwrap(),
            "@ros2_lv/0/6eeb7dddf6026d46786c8f11706568af/0/0/NN/%/%/talker"
        );
        let best_effort = Qos {
            reliable: false,
            transient_local: true,
            depth: DEFAULT_DEPTH,
        };
        assert_eq!(best_effort.token(), "2:1:,:,:,:,,");
    }

    #[test]
    fn the_attachment_is_33_bytes_and_round_trips() {
        let a = Attachment {
            sequence_number: 3,
            source_timestamp_ns: 1_700_000_000_123_456_789,
            gid: [7; 16],
        };
        let b = a.encode();
        assert_eq!(&b[..8], &[3, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(b[16], 16);
        assert_eq!(Attachment::decode(&b).unwrap(), a);
        assert!(Attachment::decode(&b[..32]).is_err());
        let mut wrong = b;
        wrong[16] = 15;
        assert!(Attachment::decode(&wrong).is_err());
    }

    #[test]
    fn names_ros_refuses_are_said() {
        for bad in ["", "/", "a//b", "a/", "1abc", "a-b", "a__b"] {
            assert!(ros_name("topic", bad).is_err(), "{bad:?}");
        }
        assert_eq!(
            ros_name("topic", "teleop/s_1/state").unwrap(),
            "/teleop/s_1/state"
        );
        let e = topic_key(0, "teleop/my-session/state", "std_msgs/msg/String", "h")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("my-session") && e.contains("not a ROS name"),
            "{e}"
        );
    }
}
