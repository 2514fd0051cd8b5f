//! What the playout buffer costs the loop per tick: one sample pushed by "the callback", then
//! the loop's drain and release, on a 20 ± 5 ms order-preserving jittered stream at 1 kHz
//! (11 ms margin), and the same through `Playout::latest` (the sites' one receive path without
//! `--playout-ms`), against the latest-value slot's store and load they replaced. CPU time of
//! this thread; median of 7 runs of 200,000 ticks. A plain binary (`harness = false`).
//!
//! `cargo bench -p teleop-site --bench playout`

use std::time::Instant;

use rand::{Rng, SeedableRng};
use teleop_site::clock::{LocalNs, PeerNs};
use teleop_site::playout::{Playout, PlayoutFeed, Sample};
use teleop_site::LatestSlot;

const MS: u64 = 1_000_000;
const TICKS: u64 = 200_000;

/// The stream: arrival times of sample k (sent at k ms), order preserved.
fn arrivals() -> Vec<u64> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let mut last = 0;
    (1..=TICKS)
        .map(|k| {
            let a = (k * MS + 15 * MS + rng.gen_range(0..=10 * MS)).max(last);
            last = a;
            a
        })
        .collect()
}

fn thread_cpu_ns() -> u64 {
    teleop_site::clock::thread_cpu_time().as_nanos() as u64
}

fn playout_ns_per_tick(arr: &[u64], latest: bool) -> (f64, u64) {
    let feed = PlayoutFeed::new(4096);
    let mut b = if latest {
        Playout::latest()
    } else {
        Playout::for_period(11 * MS, MS)
    };
    let mut held = 0u64;
    let t0 = thread_cpu_ns();
    for (k, &a) in arr.iter().enumerate() {
        let k = k as u64 + 1;
        feed.push(Sample {
            seq: k,
            sent_ns: PeerNs(k * MS),
            arrival_ns: LocalNs(a),
            value: [k as f64; 6],
        });
        b.drain(&feed, |_| {});
        if let Some(s) = b.release(LocalNs(k * MS + 500_000)) {
            held = held.wrapping_add(s.seq);
        }
    }
    let ns = (thread_cpu_ns() - t0) as f64 / arr.len() as f64;
    (ns, std::hint::black_box(held))
}

fn slot_ns_per_tick(arr: &[u64]) -> (f64, u64) {
    let slot = LatestSlot::new();
    let mut held = 0u64;
    let t0 = thread_cpu_ns();
    for (k, &a) in arr.iter().enumerate() {
        let k = k as u64 + 1;
        slot.store((k, a, [k as f64; 6]));
        if let Some(((seq, _, _), _)) = slot.load() {
            held = held.wrapping_add(seq);
        }
    }
    let ns = (thread_cpu_ns() - t0) as f64 / arr.len() as f64;
    (ns, std::hint::black_box(held))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let arr = arrivals();
    let wall = Instant::now();
    let (mut p, mut l, mut s) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..7 {
        p.push(playout_ns_per_tick(&arr, false).0);
        l.push(playout_ns_per_tick(&arr, true).0);
        s.push(slot_ns_per_tick(&arr).0);
    }
    let (p, l, s) = (median(p), median(l), median(s));
    println!(
        "per tick (CPU, median of 7 × {TICKS}): playout push+drain+release {p:.1} ns; \
         the same through Playout::latest (the sites' path without --playout-ms) {l:.1} ns; \
         latest-value slot store+load {s:.1} ns (the path before); ratios {:.2} and {:.2} \
         ({:.1} s wall)",
        p / s,
        l / s,
        wall.elapsed().as_secs_f64()
    );
}
