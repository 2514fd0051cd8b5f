//! Key expressions, name validation and QoS profiles.

use teleop_protocol::keys::{self, parse_alive, parse_topic};
use teleop_protocol::qos::{self, CongestionControl, Priority};
use teleop_protocol::*;

#[test]
fn key_expressions() {
    let s = SessionName::new("lab-1_a").unwrap();
    let site = SiteName::new("slave").unwrap();
    assert_eq!(keys::cmd(&s), "teleop/lab-1_a/cmd");
    assert_eq!(keys::state(&s), "teleop/lab-1_a/state");
    assert_eq!(keys::master(&s), "teleop/lab-1_a/master");
    assert_eq!(keys::events(&s), "teleop/lab-1_a/events");
    assert_eq!(keys::alive(&s, &site), "teleop/lab-1_a/alive/slave");
    assert_eq!(keys::alive_any(&s), "teleop/lab-1_a/alive/*");
    for t in Topic::ALL {
        assert_eq!(parse_topic(&t.key(&s)).unwrap(), (s, t));
    }
    assert_eq!(
        parse_alive("teleop/lab-1_a/alive/slave").unwrap(),
        (s, site)
    );
}

#[test]
fn names_with_separators_or_wildcards_are_rejected() {
    for bad in [
        "",
        "a/b",
        "*",
        "a*",
        "**",
        "$x",
        "a?b",
        "a#b",
        "a b",
        "é",
        "a.b",
        &"x".repeat(65),
    ] {
        let err = SessionName::new(bad).unwrap_err();
        assert!(
            matches!(
                err,
                ProtocolError::InvalidName {
                    kind: "session",
                    ..
                }
            ),
            "{bad:?}"
        );
        assert!(SiteName::new(bad).is_err(), "{bad:?}");
    }
    assert!(SessionName::new(&"x".repeat(64)).is_ok());
    let err = SessionName::new("a/b").unwrap_err().to_string();
    assert!(err.contains("\"a/b\""), "{err}");
}

#[test]
fn malformed_keys_are_rejected() {
    for bad in [
        "teleop/s",
        "teleop/s/cmd/x",
        "other/s/cmd",
        "teleop/s/unknown",
        "teleop/*/cmd",
        "teleop//cmd",
    ] {
        assert!(parse_topic(bad).is_err(), "{bad}");
    }
    for bad in [
        "teleop/s/alive",
        "teleop/s/alive/*",
        "teleop/s/alive/a/b",
        "teleop/s/live/a",
    ] {
        assert!(parse_alive(bad).is_err(), "{bad}");
    }
}

#[test]
fn names_deserialize_with_validation() {
    let ok: SessionName = serde_json::from_str("\"abc\"").unwrap();
    assert_eq!(ok.as_str(), "abc");
    assert!(serde_json::from_str::<SessionName>("\"a/b\"").is_err());
    assert_eq!(serde_json::to_string(&ok).unwrap(), "\"abc\"");
}

#[test]
fn qos_profiles() {
    let control = QosProfile {
        priority: Priority::RealTime,
        congestion_control: CongestionControl::Drop,
        express: true,
    };
    assert_eq!(qos::CONTROL, control);
    assert_eq!(qos::profile(Topic::Cmd), qos::CONTROL);
    assert_eq!(qos::profile(Topic::State), qos::CONTROL);
    assert_eq!(qos::EVENTS.priority, Priority::Data);
    assert_eq!(qos::profile(Topic::Events), qos::EVENTS);
    assert_eq!(qos::profile(Topic::Master).priority, Priority::Data);
    // Zenoh's numbering, so a site can map by value.
    assert_eq!(Priority::RealTime as u8, 1);
    assert_eq!(Priority::Data as u8, 5);
    assert_eq!(Priority::Background as u8, 7);
}
