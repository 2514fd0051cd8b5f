//! What publishing from the control loop costs: a `SlaveState` put through
//! `TopicPublisher::put` (CONTROL profile: RealTime, Drop, express) at 1 kHz to a subscriber in
//! a second session on loopback, with the default config. Reports the time in `put` (p50, p99,
//! max) and the allocations Zenoh makes inside it per call (a counting allocator), and how many
//! samples arrived.
//!
//! `cargo bench -p teleop-site --bench put [-- SECONDS]`

#![allow(clippy::unwrap_used)]

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use teleop_protocol::{Axes, FaultCode, SlaveMode, SlaveState, Topic};
use teleop_site::histogram::Histogram;
use teleop_site::qos::{subscribe, TopicPublisher};
use teleop_site::{session, CommonArgs, Ticker};

testkit::counting_allocator!();
use testkit::counting_alloc;

fn main() {
    let seconds = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<f64>().ok())
        .unwrap_or(5.0);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let name = format!("bench-put-{port}").parse().unwrap();
    let mut a = CommonArgs::new(name);
    a.listen = vec![format!("tcp/127.0.0.1:{port}")];
    let mut b = CommonArgs::new(name);
    b.connect = vec![format!("tcp/127.0.0.1:{port}")];
    let rx = session::open(&a).unwrap();
    let tx = session::open(&b).unwrap();
    let got = Arc::new(AtomicU64::new(0));
    let counter = Arc::clone(&got);
    let _sub = subscribe(&rx, &name, Topic::State, move |_| {
        counter.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    let mut publisher = TopicPublisher::declare(&tx, &name, Topic::State).unwrap();
    let axes = Axes::from_slice(&[0.1, 0.2, 0.3]).unwrap();
    let mut state = SlaveState {
        energy: teleop_protocol::PortEnergy::default(),
        session: name,
        seq: 0,
        slave_time_ns: 0,
        applied_cmd_seq: 0,
        x_s: axes,
        v_s: axes,
        f_e: axes,
        f_sa_applied: axes,
        mode: SlaveMode::Engaged,
        fault: FaultCode::None,
    };
    // Let the subscription reach the publisher's session first.
    let warm = Instant::now();
    while got.load(Ordering::Relaxed) == 0 && warm.elapsed() < Duration::from_secs(5) {
        publisher.put(&state).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    let before_got = got.load(Ordering::Relaxed);
    let n = (seconds * 1000.0) as u64;
    let mut hist = Histogram::new();
    let mut allocs = 0u64;
    let mut ticker = Ticker::new(Duration::from_millis(1));
    for k in 0..n {
        ticker.wait();
        state.seq = k + 1;
        let a0 = counting_alloc::count();
        let t0 = Instant::now();
        publisher.put(&state).unwrap();
        hist.record(t0.elapsed());
        allocs += counting_alloc::count() - a0;
    }
    std::thread::sleep(Duration::from_millis(100));
    let q = hist.quantiles_us();
    let arrived = got.load(Ordering::Relaxed) - before_got;
    println!(
        "put SlaveState (3 axes) at 1 kHz, {n} puts: p50 {:.1} µs  p99 {:.1} µs  max {:.1} µs  mean {:.1} µs; \
         {:.2} allocations per put; {arrived} of {n} arrived ({:.2} %)",
        q.p50,
        q.p99,
        q.max,
        q.mean,
        allocs as f64 / n as f64,
        100.0 * arrived as f64 / n as f64
    );
}
