//! CDR layout (golden bytes), validation errors and round trips of the four messages.
//!
//! The golden byte strings were written by hand from the CDR rules (alignment relative to the
//! byte after the encapsulation header) and agree byte for byte with what the `mcap-ros2-support`
//! Python encoder (`mcap_ros2._dynamic.serialize_dynamic`) produces from the schema texts.

// Helpers outside #[test] functions unwrap too: a failed unwrap is a failed test (clippy.toml).
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use teleop_protocol::cdr::CDR_LE_HEADER;
use teleop_protocol::*;

/// Parses hex bytes, ignoring whitespace and `#` comments to the end of the line.
fn hex(s: &str) -> Vec<u8> {
    s.lines()
        .flat_map(|l| l.split('#').next().unwrap_or("").split_whitespace())
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

fn session(s: &str) -> SessionName {
    SessionName::new(s).unwrap()
}

fn axes(v: &[f64]) -> Axes {
    Axes::from_slice(v).unwrap()
}

fn golden_command() -> (SlaveCommand, Vec<u8>) {
    let msg = SlaveCommand {
        session: session("ab"),
        seq: 1,
        send_time_ns: 2,
        mode: CommandMode::Engage,
        f_sa: axes(&[1.5]),
        passivity: Passivity::Control,
        energy: PortEnergy {
            in_j: 0.5,
            out_j: 0.25,
            dissipated_j: 2.0,
        },
    };
    let bytes = hex("
        00 01 00 00                 # CDR_LE encapsulation
        03 00 00 00 61 62 00        # session: length 3 (with NUL), 'ab', NUL
        00                          # pad to 8
        01 00 00 00 00 00 00 00     # seq
        02 00 00 00 00 00 00 00     # send_time_ns
        01                          # mode = ENGAGE
        00 00 00                    # pad to 4
        01 00 00 00                 # f_sa: 1 element
        00 00 00 00 00 00 f8 3f     # 1.5
        01                          # passivity = CONTROL
        00 00 00 00 00 00 00        # pad to 8
        00 00 00 00 00 00 e0 3f     # energy_in_j = 0.5
        00 00 00 00 00 00 d0 3f     # energy_out_j = 0.25
        00 00 00 00 00 00 00 40     # energy_dissipated_j = 2
    ");
    (msg, bytes)
}

fn golden_state() -> (SlaveState, Vec<u8>) {
    let msg = SlaveState {
        session: session("s"),
        seq: 7,
        slave_time_ns: 8,
        applied_cmd_seq: 6,
        x_s: axes(&[1.0, 2.0]),
        v_s: axes(&[0.5, -0.5]),
        f_e: axes(&[0.0, 3.0]),
        f_sa_applied: axes(&[-1.0, 0.25]),
        mode: SlaveMode::Engaged,
        fault: FaultCode::None,
        energy: PortEnergy {
            in_j: 1.0,
            out_j: 3.0,
            dissipated_j: 0.5,
        },
    };
    let bytes = hex("
        00 01 00 00
        02 00 00 00 73 00 00 00     # session 's', pad to 8
        07 00 00 00 00 00 00 00     # seq
        08 00 00 00 00 00 00 00     # slave_time_ns
        06 00 00 00 00 00 00 00     # applied_cmd_seq
        02 00 00 00 00 00 00 00     # x_s: 2 elements, pad to 8
        00 00 00 00 00 00 f0 3f  00 00 00 00 00 00 00 40
        02 00 00 00 00 00 00 00     # v_s
        00 00 00 00 00 00 e0 3f  00 00 00 00 00 00 e0 bf
        02 00 00 00 00 00 00 00     # f_e
        00 00 00 00 00 00 00 00  00 00 00 00 00 00 08 40
        02 00 00 00 00 00 00 00     # f_sa_applied
        00 00 00 00 00 00 f0 bf  00 00 00 00 00 00 d0 3f
        01 00                       # mode = ENGAGED, fault = NONE
        00 00 00 00 00 00           # pad to 8
        00 00 00 00 00 00 f0 3f     # energy_in_j = 1
        00 00 00 00 00 00 08 40     # energy_out_j = 3
        00 00 00 00 00 00 e0 3f     # energy_dissipated_j = 0.5
    ");
    (msg, bytes)
}

fn golden_master() -> (MasterState, Vec<u8>) {
    let slave = SlaveState {
        session: session("m"),
        seq: 9,
        slave_time_ns: 10,
        applied_cmd_seq: 3,
        x_s: axes(&[0.5]),
        v_s: axes(&[0.0]),
        f_e: axes(&[4.0]),
        f_sa_applied: axes(&[-4.0]),
        mode: SlaveMode::Engaged,
        fault: FaultCode::None,
        energy: PortEnergy {
            in_j: 0.5,
            out_j: 0.0,
            dissipated_j: 0.0,
        },
    };
    let msg = MasterState {
        session: session("m"),
        seq: 3,
        master_time_ns: 4,
        x_m: axes(&[1.0]),
        f_h: axes(&[2.0]),
        f_ma: axes(&[-2.0]),
        mode: MasterMode::Engaged,
        slave_state: Some(slave),
        slave_state_age_ns: 1000,
        device: DeviceStatus::Stale,
        device_axis: 0,
        peer_alive: true,
        deadlines_skipped: 3,
        stopping: true,
        energy: PortEnergy {
            in_j: 0.0,
            out_j: 0.25,
            dissipated_j: 1.0,
        },
    };
    let bytes = hex("
        00 01 00 00
        02 00 00 00 6d 00 00 00     # session 'm', pad
        03 00 00 00 00 00 00 00     # seq
        04 00 00 00 00 00 00 00     # master_time_ns
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 f0 3f   # x_m
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 00 40   # f_h
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 00 c0   # f_ma
        01 00 00 00                 # mode = ENGAGED, pad to 4
        01 00 00 00                 # slave_state: 1 element
        02 00 00 00 6d 00 00 00     #   session 'm', pad
        09 00 00 00 00 00 00 00     #   seq
        0a 00 00 00 00 00 00 00     #   slave_time_ns
        03 00 00 00 00 00 00 00     #   applied_cmd_seq
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 e0 3f   # x_s
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 00 00   # v_s
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 10 40   # f_e
        01 00 00 00 00 00 00 00  00 00 00 00 00 00 10 c0   # f_sa_applied
        01 00                       #   mode, fault
        00 00 00 00 00 00           #   pad to 8
        00 00 00 00 00 00 e0 3f     #   energy_in_j = 0.5
        00 00 00 00 00 00 00 00     #   energy_out_j
        00 00 00 00 00 00 00 00     #   energy_dissipated_j
        e8 03 00 00 00 00 00 00     # slave_state_age_ns = 1000
        02 00 01                    # device = STALE, device_axis, peer_alive = true
        00                          # pad to 4
        03 00 00 00                 # deadlines_skipped
        01                          # stopping = true
        00 00 00 00 00 00 00        # pad to 8
        00 00 00 00 00 00 00 00     # energy_in_j
        00 00 00 00 00 00 d0 3f     # energy_out_j = 0.25
        00 00 00 00 00 00 f0 3f     # energy_dissipated_j = 1
    ");
    (msg, bytes)
}

fn golden_event() -> (Event, Vec<u8>) {
    let msg = Event {
        session: session("e"),
        site: SiteName::new("slave").unwrap(),
        time_ns: 5,
        kind: EventKind::Fault,
        fault: FaultCode::CommandTimeout,
        reason: Reason::new("t/o").unwrap(),
    };
    let bytes = hex("
        00 01 00 00
        02 00 00 00 65 00 00 00             # session 'e', pad to 4
        06 00 00 00 73 6c 61 76 65 00       # site 'slave'
        00 00 00 00 00 00                   # pad to 8
        05 00 00 00 00 00 00 00             # time_ns
        02 01                               # kind = FAULT, fault = COMMAND_TIMEOUT
        00 00                               # pad to 4
        04 00 00 00 74 2f 6f 00             # reason 't/o'
    ");
    (msg, bytes)
}

fn check_golden<M: CdrMessage + PartialEq + std::fmt::Debug>(msg: &M, bytes: &[u8]) {
    assert_eq!(msg.encode(), bytes, "{}", M::SCHEMA_NAME);
    assert_eq!(&M::decode(bytes).unwrap(), msg, "{}", M::SCHEMA_NAME);
}

#[test]
fn golden_bytes() {
    let (m, b) = golden_command();
    check_golden(&m, &b);
    let (m, b) = golden_state();
    check_golden(&m, &b);
    let (m, b) = golden_master();
    check_golden(&m, &b);
    let (m, b) = golden_event();
    check_golden(&m, &b);
}

#[test]
fn master_state_without_slave_state() {
    let (mut m, _) = golden_master();
    m.slave_state = None;
    m.slave_state_age_ns = 0;
    let b = m.encode();
    // After mode (payload offset 72) and its padding: a zero count, then the age at offset 80,
    // then the core's inputs: device, device_axis, peer_alive, a pad byte, deadlines_skipped
    // (offset 92) and stopping, then the energies from offset 104.
    assert_eq!(&b[4 + 76..4 + 80], &[0, 0, 0, 0]);
    assert_eq!(&b[4 + 92..4 + 96], &3u32.to_le_bytes());
    assert_eq!(&b[4 + 112..4 + 120], &0.25f64.to_le_bytes());
    assert_eq!(b.len(), 4 + 128);
    assert_eq!(MasterState::decode(&b).unwrap(), m);
}

#[test]
fn encode_into_reuses_the_buffer() {
    let (m, b) = golden_state();
    let mut buf = Vec::with_capacity(MAX_ENCODED_LEN);
    buf.extend_from_slice(&[9; 50]);
    let ptr = buf.as_ptr();
    m.encode_into(&mut buf);
    assert_eq!(buf, b);
    assert_eq!(buf.as_ptr(), ptr, "no reallocation");
}

#[test]
fn bad_header() {
    let (_, mut b) = golden_command();
    b[1] = 0x00; // CDR big-endian
    assert!(matches!(
        SlaveCommand::decode(&b),
        Err(ProtocolError::BadHeader { .. })
    ));
    assert!(matches!(
        SlaveCommand::decode(&[0, 1]),
        Err(ProtocolError::BadHeader { .. })
    ));
    assert!(matches!(
        SlaveCommand::decode(&[]),
        Err(ProtocolError::BadHeader { .. })
    ));
}

#[test]
fn every_truncation_is_an_error() {
    let (_, b) = golden_master();
    for len in 0..b.len() {
        let err = MasterState::decode(&b[..len]).unwrap_err();
        assert!(
            matches!(
                err,
                ProtocolError::Truncated { .. } | ProtocolError::BadHeader { .. }
            ),
            "length {len}: {err}"
        );
    }
}

#[test]
fn more_than_six_axes() {
    let mut m = golden_command().0;
    m.f_sa = axes(&[1.0; 6]);
    let mut b = m.encode();
    // The f_sa count is at payload offset 28: make it 7 and append a seventh value.
    assert_eq!(&b[4 + 28..4 + 32], &[6, 0, 0, 0]);
    b[4 + 28] = 7;
    b.extend_from_slice(&1.0f64.to_le_bytes());
    let err = SlaveCommand::decode(&b).unwrap_err();
    assert!(
        matches!(
            err,
            ProtocolError::AxisCount {
                field: "f_sa",
                count: 7
            }
        ),
        "{err}"
    );
    // A huge count is rejected from the count alone.
    b[4 + 28..4 + 32].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        SlaveCommand::decode(&b),
        Err(ProtocolError::AxisCount {
            count: 4_294_967_295,
            ..
        })
    ));
    // And so is zero.
    b[4 + 28..4 + 32].copy_from_slice(&0u32.to_le_bytes());
    assert!(matches!(
        SlaveCommand::decode(&b),
        Err(ProtocolError::AxisCount { count: 0, .. })
    ));
}

#[test]
fn trailing_garbage() {
    let (_, b) = golden_command();
    for extra in [
        &[1u8][..],
        &[0, 0, 0, 0],
        &[0, 0, 0, 0, 0, 0, 0, 0],
        &[0, 0, 7],
    ] {
        let mut long = b.clone();
        long.extend_from_slice(extra);
        let err = SlaveCommand::decode(&long).unwrap_err();
        assert!(
            matches!(err, ProtocolError::TrailingBytes { .. }),
            "{extra:?}: {err}"
        );
    }
    // DDS pads payloads to 4 bytes with zeros: an event of 47 bytes may carry 1 zero byte.
    let (mut event, _) = golden_event();
    event.reason = Reason::new("to").unwrap();
    let mut b = event.encode();
    assert_eq!(b.len(), 47);
    b.push(0);
    assert_eq!(Event::decode(&b).unwrap(), event);
    b.push(0);
    assert!(matches!(
        Event::decode(&b),
        Err(ProtocolError::TrailingBytes { count: 2 })
    ));
}

#[test]
fn axes_mismatch_within_a_message() {
    let (mut m, _) = golden_state();
    m.f_e = axes(&[1.0]);
    let err = SlaveState::decode(&m.encode()).unwrap_err();
    assert!(
        matches!(
            err,
            ProtocolError::AxesMismatch {
                field: "f_e",
                expected: 2,
                got: 1
            }
        ),
        "{err}"
    );
    let (mut m, _) = golden_master();
    m.slave_state.as_mut().unwrap().x_s = axes(&[1.0, 2.0]);
    let err = MasterState::decode(&m.encode()).unwrap_err();
    assert!(matches!(err, ProtocolError::AxesMismatch { .. }), "{err}");
}

#[test]
fn invalid_enum_values() {
    let (_, mut b) = golden_command();
    b[4 + 24] = 2; // mode
    let err = SlaveCommand::decode(&b).unwrap_err();
    assert!(
        matches!(
            err,
            ProtocolError::InvalidEnum {
                field: "mode",
                value: 2
            }
        ),
        "{err}"
    );
    let (_, mut b) = golden_state();
    b[4 + 129] = 200; // fault
    let err = SlaveState::decode(&b).unwrap_err();
    assert!(
        matches!(
            err,
            ProtocolError::InvalidEnum {
                field: "fault",
                value: 200
            }
        ),
        "{err}"
    );
}

#[test]
fn invalid_strings_and_names() {
    let (_, b) = golden_command();
    let mut no_nul = b.clone();
    no_nul[4 + 6] = b'c';
    assert!(matches!(
        SlaveCommand::decode(&no_nul),
        Err(ProtocolError::InvalidString {
            field: "session",
            ..
        })
    ));
    let mut bad_utf8 = b.clone();
    bad_utf8[4 + 4] = 0xff;
    assert!(matches!(
        SlaveCommand::decode(&bad_utf8),
        Err(ProtocolError::InvalidString {
            field: "session",
            reason: "not UTF-8"
        })
    ));
    let mut wildcard = b.clone();
    wildcard[4 + 4] = b'*';
    assert!(matches!(
        SlaveCommand::decode(&wildcard),
        Err(ProtocolError::InvalidName {
            kind: "session",
            ..
        })
    ));
    let mut huge = b;
    huge[4..8].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    assert!(matches!(
        SlaveCommand::decode(&huge),
        Err(ProtocolError::Truncated { .. })
    ));
}

#[test]
fn reason_capacity_is_enforced_by_the_decoder() {
    let (ev, b) = golden_event();
    // Rebuild the reason field by hand with 201 bytes.
    let mut long = b[..b.len() - 8].to_vec();
    long.extend_from_slice(&202u32.to_le_bytes());
    long.extend_from_slice(&[b'x'; 201]);
    long.push(0);
    let err = Event::decode(&long).unwrap_err();
    assert!(
        matches!(
            err,
            ProtocolError::InvalidString {
                field: "reason",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(Event::decode(&b).unwrap(), ev);
}

#[test]
fn non_finite_is_reported() {
    let (mut m, _) = golden_state();
    m.f_e.as_mut_slice()[1] = f64::NAN;
    let b = m.encode();
    let err = SlaveState::decode(&b).unwrap_err();
    assert!(
        matches!(
            err,
            ProtocolError::NonFinite {
                field: "f_e",
                axis: 1
            }
        ),
        "{err}"
    );
    let lenient = SlaveState::decode_allow_non_finite(&b).unwrap();
    assert!(lenient.f_e.as_slice()[1].is_nan());
    assert_eq!(
        lenient.first_non_finite(),
        Some(NonFiniteField {
            field: "f_e",
            axis: 1
        })
    );

    let (mut m, _) = golden_master();
    m.slave_state.as_mut().unwrap().x_s.as_mut_slice()[0] = f64::NEG_INFINITY;
    let err = MasterState::decode(&m.encode()).unwrap_err();
    assert!(matches!(
        err,
        ProtocolError::NonFinite {
            field: "slave_state.x_s",
            axis: 0
        }
    ));

    let (mut m, _) = golden_command();
    m.f_sa.as_mut_slice()[0] = f64::INFINITY;
    assert!(matches!(
        SlaveCommand::decode(&m.encode()),
        Err(ProtocolError::NonFinite {
            field: "f_sa",
            axis: 0
        })
    ));
}

#[test]
fn empty_string_with_zero_length_is_accepted() {
    // Some writers encode "" as length 0; the reason is the only field that may be empty.
    let (mut ev, _) = golden_event();
    ev.reason = Reason::empty();
    let mut b = ev.encode();
    let n = b.len();
    assert_eq!(&b[n - 5..], &[1, 0, 0, 0, 0]);
    b.truncate(n - 5);
    b.extend_from_slice(&[0, 0, 0, 0]);
    assert_eq!(Event::decode(&b).unwrap(), ev);
}

#[test]
fn max_encoded_len_bounds_the_largest_message() {
    let name = "a".repeat(64);
    let six = axes(&[1.0; 6]);
    let slave = SlaveState {
        energy: teleop_protocol::PortEnergy::default(),
        session: session(&name),
        seq: u64::MAX,
        slave_time_ns: u64::MAX,
        applied_cmd_seq: u64::MAX,
        x_s: six,
        v_s: six,
        f_e: six,
        f_sa_applied: six,
        mode: SlaveMode::Safe,
        fault: FaultCode::StateTimeout,
    };
    let master = MasterState {
        energy: teleop_protocol::PortEnergy::default(),
        session: session(&name),
        seq: 1,
        master_time_ns: 1,
        x_m: six,
        f_h: six,
        f_ma: six,
        mode: MasterMode::Safe,
        slave_state: Some(slave),
        slave_state_age_ns: 1,
        device: DeviceStatus::Ready,
        device_axis: 0,
        peer_alive: true,
        deadlines_skipped: 0,
        stopping: false,
    };
    let event = Event {
        session: session(&name),
        site: SiteName::new(&name).unwrap(),
        time_ns: 1,
        kind: EventKind::Warning,
        fault: FaultCode::None,
        reason: Reason::truncated(&"é".repeat(150)),
    };
    assert_eq!(event.reason.len(), 200);
    for len in [
        master.encode().len(),
        slave.encode().len(),
        event.encode().len(),
    ] {
        assert!(len <= MAX_ENCODED_LEN, "{len}");
    }
}

#[test]
fn header_constant() {
    assert_eq!(CDR_LE_HEADER, [0, 1, 0, 0]);
}

/// Constants `NAME=value` of a schema text, in order.
fn constants(schema: &str) -> Vec<(String, u8)> {
    schema
        .lines()
        .take_while(|l| !l.starts_with("==="))
        .filter_map(|l| {
            let l = l.split('#').next()?.trim();
            let (lhs, v) = l.split_once('=')?;
            Some((
                lhs.split_whitespace().nth(1)?.to_owned(),
                v.trim().parse().ok()?,
            ))
        })
        .collect()
}

#[test]
fn schema_constants_match_the_enums() {
    let faults = [
        FaultCode::None,
        FaultCode::CommandTimeout,
        FaultCode::InvalidCommand,
        FaultCode::NonFinite,
        FaultCode::WrongSession,
        FaultCode::StaleSequence,
        FaultCode::ForceLimit,
        FaultCode::RateLimit,
        FaultCode::Device,
        FaultCode::PeerLost,
        FaultCode::StateTimeout,
        FaultCode::Divergence,
    ];
    for schema in [SlaveState::SCHEMA, Event::SCHEMA] {
        let c: Vec<_> = constants(schema)
            .into_iter()
            .filter(|(n, _)| n.starts_with("FAULT_"))
            .collect();
        assert_eq!(c.len(), faults.len());
        for ((_, v), f) in c.iter().zip(faults) {
            assert_eq!(*v, f.to_u8());
            assert_eq!(FaultCode::from_u8(*v).unwrap(), f);
        }
        assert!(FaultCode::from_u8(faults.len() as u8).is_err());
    }
    let modes: Vec<_> = constants(SlaveState::SCHEMA)
        .into_iter()
        .filter(|(n, _)| n.starts_with("MODE_"))
        .collect();
    assert_eq!(
        modes,
        [
            ("MODE_IDLE".to_owned(), SlaveMode::Idle.to_u8()),
            ("MODE_ENGAGED".into(), SlaveMode::Engaged.to_u8()),
            ("MODE_SAFE".into(), SlaveMode::Safe.to_u8())
        ]
    );
    let modes: Vec<_> = constants(MasterState::SCHEMA)
        .into_iter()
        .filter(|(n, _)| n.starts_with("MODE_"))
        .collect();
    assert_eq!(
        modes.iter().map(|(_, v)| *v).collect::<Vec<_>>(),
        [
            MasterMode::Idle,
            MasterMode::Engaged,
            MasterMode::Fading,
            MasterMode::Safe
        ]
        .map(|m| m.to_u8())
    );
    let modes: Vec<_> = constants(SlaveCommand::SCHEMA).into_iter().collect();
    assert_eq!(
        modes,
        [
            ("MODE_DISENGAGE".to_owned(), CommandMode::Disengage.to_u8()),
            ("MODE_ENGAGE".into(), CommandMode::Engage.to_u8()),
            ("PASSIVITY_OBSERVE".into(), Passivity::Observe.to_u8()),
            ("PASSIVITY_CONTROL".into(), Passivity::Control.to_u8())
        ]
    );
    let kinds: Vec<_> = constants(Event::SCHEMA)
        .into_iter()
        .filter(|(n, _)| n.starts_with("KIND_"))
        .map(|(_, v)| v)
        .collect();
    assert_eq!(
        kinds,
        [EventKind::Transition, EventKind::Warning, EventKind::Fault].map(|k| k.to_u8())
    );
}

/// Field lines (type, name) of a schema text section, without constants and comments.
fn fields(section: &str) -> Vec<(String, String)> {
    section
        .lines()
        .filter_map(|l| {
            let l = l.split('#').next()?.trim();
            if l.is_empty() || l.contains('=') || l.starts_with("MSG:") {
                return None;
            }
            let mut it = l.split_whitespace();
            Some((it.next()?.to_owned(), it.next()?.to_owned()))
        })
        .collect()
}

#[test]
fn nested_slave_state_matches_its_own_schema() {
    let (_, nested) = MasterState::SCHEMA
        .split_once("MSG: teleop_msgs/SlaveState\n")
        .unwrap();
    assert_eq!(fields(nested), fields(SlaveState::SCHEMA));
    assert_eq!(constants(nested), constants(SlaveState::SCHEMA));
    assert_eq!(fields(SlaveCommand::SCHEMA).len(), 9);
    assert_eq!(fields(Event::SCHEMA).len(), 6);
}

fn arb_axes(n: usize) -> impl Strategy<Value = Axes> {
    proptest::collection::vec(-1e6f64..1e6, n).prop_map(|v| Axes::from_slice(&v).unwrap())
}

fn arb_name() -> impl Strategy<Value = String> {
    "[A-Za-z0-9_-]{1,64}"
}

fn arb_slave_state(n: usize, name: String) -> impl Strategy<Value = SlaveState> {
    (
        any::<[u64; 3]>(),
        arb_axes(n),
        arb_axes(n),
        arb_axes(n),
        arb_axes(n),
        0u8..3,
        0u8..12,
    )
        .prop_map(
            move |(t, x_s, v_s, f_e, f_sa_applied, mode, fault)| SlaveState {
                energy: teleop_protocol::PortEnergy::default(),
                session: SessionName::new(&name).unwrap(),
                seq: t[0],
                slave_time_ns: t[1],
                applied_cmd_seq: t[2],
                x_s,
                v_s,
                f_e,
                f_sa_applied,
                mode: SlaveMode::from_u8(mode).unwrap(),
                fault: FaultCode::from_u8(fault).unwrap(),
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn command_round_trip(name in arb_name(), n in 1usize..=6, seq: u64, t: u64, engage: bool,
                          f in proptest::collection::vec(-1e3f64..1e3, 6)) {
        let m = SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe, energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new(&name).unwrap(),
            seq,
            send_time_ns: t,
            mode: if engage { CommandMode::Engage } else { CommandMode::Disengage },
            f_sa: Axes::from_slice(&f[..n]).unwrap(),
        };
        prop_assert_eq!(SlaveCommand::decode(&m.encode()).unwrap(), m);
    }

    #[test]
    fn state_round_trip(s in (1usize..=6, arb_name()).prop_flat_map(|(n, name)| arb_slave_state(n, name))) {
        prop_assert_eq!(SlaveState::decode(&s.encode()).unwrap(), s);
    }

    #[test]
    fn master_round_trip(
        (x_m, f_h, f_ma, slave) in (1usize..=6, arb_name()).prop_flat_map(|(n, name)| {
            (arb_axes(n), arb_axes(n), arb_axes(n), proptest::option::of(arb_slave_state(n, name)))
        }),
        mode in 0u8..4, device in 0u8..6, seq: u64, age: u64,
    ) {
        let m = MasterState {
            energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new("obs").unwrap(),
            seq,
            master_time_ns: seq / 2,
            x_m, f_h, f_ma,
            mode: MasterMode::from_u8(mode).unwrap(),
            slave_state: slave,
            slave_state_age_ns: age,
            device: DeviceStatus::from_u8(device).unwrap(),
            device_axis: (seq % 6) as u8,
            peer_alive: seq % 2 == 0,
            deadlines_skipped: (age % 1000) as u32,
            stopping: age % 3 == 0,
        };
        prop_assert_eq!(MasterState::decode(&m.encode()).unwrap(), m);
    }

    #[test]
    fn event_round_trip(name in arb_name(), site in arb_name(), reason in "\\PC{0,80}", t: u64,
                        kind in 0u8..3, fault in 0u8..12) {
        let e = Event {
            session: SessionName::new(&name).unwrap(),
            site: SiteName::new(&site).unwrap(),
            time_ns: t,
            kind: EventKind::from_u8(kind).unwrap(),
            fault: FaultCode::from_u8(fault).unwrap(),
            reason: Reason::truncated(&reason),
        };
        prop_assert_eq!(Event::decode(&e.encode()).unwrap(), e);
        prop_assert!(reason.starts_with(e.reason.as_str()));
    }
}

#[test]
fn serde_round_trip_validates_axes_and_names() {
    let (m, _) = golden_master();
    let msg = Message::MasterState(m);
    let text = serde_json::to_string(&msg).unwrap();
    assert!(text.contains("\"type\":\"MasterState\""), "{text}");
    assert!(text.contains("\"mode\":\"engaged\""), "{text}");
    let back: Message = serde_json::from_str(&text).unwrap();
    assert_eq!(back, msg);
    let seven = text.replacen("\"x_m\":[1.0]", "\"x_m\":[1,2,3,4,5,6,7]", 1);
    assert_ne!(seven, text);
    assert!(serde_json::from_str::<Message>(&seven).is_err());
    let empty = text.replacen("\"x_m\":[1.0]", "\"x_m\":[]", 1);
    assert!(serde_json::from_str::<Message>(&empty).is_err());
    let bad_session = text.replacen("\"session\":\"m\"", "\"session\":\"m/*\"", 1);
    assert!(serde_json::from_str::<Message>(&bad_session).is_err());
}
