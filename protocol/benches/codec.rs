//! Encode and decode time per message at 6 axes (the largest messages; an event has no axes
//! and a 50-byte reason). Decoding includes every validation and the finiteness check.
//!
//! `cargo bench -p teleop-protocol --bench codec`

#![allow(clippy::unwrap_used)]

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use teleop_protocol::*;

fn six(scale: f64) -> Axes {
    Axes::from_slice(&[0.1, -0.2, 0.3, -0.4, 0.5, -0.6].map(|x| x * scale)).unwrap()
}

fn messages() -> (SlaveCommand, SlaveState, MasterState, Event) {
    let session = SessionName::new("bench-session").unwrap();
    let state = SlaveState {
        session,
        seq: 123_456,
        slave_time_ns: 9_876_543_210,
        applied_cmd_seq: 123_450,
        x_s: six(0.01),
        v_s: six(-0.1),
        f_e: six(3.0),
        f_sa_applied: six(1.9),
        mode: SlaveMode::Engaged,
        fault: FaultCode::None,
    };
    let cmd = SlaveCommand {
        session,
        seq: 123_456,
        send_time_ns: 9_876_543_210,
        mode: CommandMode::Engage,
        f_sa: six(2.0),
    };
    let master = MasterState {
        session,
        seq: 123_456,
        master_time_ns: 9_876_543_210,
        x_m: six(0.1),
        f_h: six(-1.0),
        f_ma: six(40.0),
        mode: MasterMode::Engaged,
        slave_state: Some(state),
        slave_state_age_ns: 400_000,
    };
    let event = Event {
        session,
        site: SiteName::new("slave").unwrap(),
        time_ns: 9_876_543_210,
        kind: EventKind::Fault,
        fault: FaultCode::CommandTimeout,
        reason: Reason::truncated("no command for 50 ms: ramping the actuator to zero"),
    };
    (cmd, state, master, event)
}

fn bench_one<M: CdrMessage>(c: &mut Criterion, name: &str, msg: &M) {
    let mut buf = Vec::with_capacity(MAX_ENCODED_LEN);
    c.bench_function(&format!("encode_into {name}"), |b| {
        b.iter(|| {
            black_box(msg).encode_into(&mut buf);
            black_box(buf.len())
        })
    });
    let bytes = msg.encode();
    c.bench_function(&format!("decode {name} ({} B)", bytes.len()), |b| {
        b.iter(|| M::decode(black_box(&bytes)).unwrap())
    });
}

fn codec(c: &mut Criterion) {
    let (cmd, state, master, event) = messages();
    bench_one(c, "SlaveCommand", &cmd);
    bench_one(c, "SlaveState", &state);
    bench_one(c, "MasterState", &master);
    bench_one(c, "Event", &event);
}

criterion_group!(benches, codec);
criterion_main!(benches);
