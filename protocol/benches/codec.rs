//! Encode and decode time per message at 6 axes (the largest messages; an event has no axes
//! and a 50-byte reason). Decoding includes every validation and the finiteness check.
//!
//! Each is measured twice: wall-clock time (`wall/…`), and the CPU time of the benchmark thread
//! (`cpu/…`, `CLOCK_THREAD_CPUTIME_ID` through the `cpu-time` crate), which a shared, loaded
//! machine inflates far less than wall-clock time.
//!
//! `cargo bench -p teleop-protocol --bench codec`

#![allow(clippy::unwrap_used)]

use cpu_time::ThreadTime;
use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use teleop_protocol::*;

fn six(scale: f64) -> Axes {
    Axes::from_slice(&[0.1, -0.2, 0.3, -0.4, 0.5, -0.6].map(|x| x * scale)).unwrap()
}

fn messages() -> (SlaveCommand, SlaveState, MasterState, Event) {
    let session = SessionName::new("bench-session").unwrap();
    let state = SlaveState {
        energy: teleop_protocol::PortEnergy::default(),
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
        passivity: teleop_protocol::Passivity::Observe,
        energy: teleop_protocol::PortEnergy::default(),
        session,
        seq: 123_456,
        send_time_ns: 9_876_543_210,
        mode: CommandMode::Engage,
        f_sa: six(2.0),
    };
    let master = MasterState {
        energy: teleop_protocol::PortEnergy::default(),
        session,
        seq: 123_456,
        master_time_ns: 9_876_543_210,
        x_m: six(0.1),
        f_h: six(-1.0),
        f_ma: six(40.0),
        mode: MasterMode::Engaged,
        slave_state: Some(state),
        slave_state_age_ns: 400_000,
        device: DeviceStatus::Ready,
        device_axis: 0,
        peer_alive: true,
        deadlines_skipped: 0,
        stopping: false,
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

/// Criterion measurement: CPU time of the benchmark thread, ns.
struct CpuTime;

struct Nanoseconds;

impl ValueFormatter for Nanoseconds {
    fn scale_values(&self, _typical: f64, _values: &mut [f64]) -> &'static str {
        "ns"
    }
    fn scale_throughputs(
        &self,
        _typical: f64,
        _t: &Throughput,
        _values: &mut [f64],
    ) -> &'static str {
        "ns"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for CpuTime {
    type Intermediate = ThreadTime;
    type Value = u64;
    fn start(&self) -> ThreadTime {
        ThreadTime::now()
    }
    fn end(&self, start: ThreadTime) -> u64 {
        start.elapsed().as_nanos() as u64
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &Nanoseconds
    }
}

fn bench_one<T: Measurement + 'static, M: CdrMessage>(
    c: &mut Criterion<T>,
    clock: &str,
    name: &str,
    msg: &M,
) {
    let mut buf = Vec::with_capacity(MAX_ENCODED_LEN);
    c.bench_function(&format!("{clock}/encode_into {name}"), |b| {
        b.iter(|| {
            black_box(msg).encode_into(&mut buf);
            black_box(buf.len())
        })
    });
    let bytes = msg.encode();
    c.bench_function(&format!("{clock}/decode {name} ({} B)", bytes.len()), |b| {
        b.iter(|| M::decode(black_box(&bytes)).unwrap())
    });
}

fn all<T: Measurement + 'static>(c: &mut Criterion<T>, clock: &str) {
    let (cmd, state, master, event) = messages();
    bench_one(c, clock, "SlaveCommand", &cmd);
    bench_one(c, clock, "SlaveState", &state);
    bench_one(c, clock, "MasterState", &master);
    bench_one(c, clock, "Event", &event);
}

fn wall(c: &mut Criterion<WallTime>) {
    all(c, "wall");
}

fn cpu(c: &mut Criterion<CpuTime>) {
    all(c, "cpu");
}

criterion_group!(wall_clock, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(CpuTime);
    targets = cpu
}
criterion_main!(wall_clock, cpu_time);
