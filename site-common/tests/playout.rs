//! The playout buffer (`teleop_site::playout`) on synthetic links: a 1 kHz sender, a receiver
//! ticking at 1 kHz with another phase and a clock offset, and delays drawn per sample.
//!
//! The property that matters to the loop: the delay it sees — its tick time minus the send
//! time of the sample it holds — is constant to within a period whatever the jitter, as long
//! as the jitter stays inside the margin; without the buffer that delay follows the jitter.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use rand::{Rng, SeedableRng};
use teleop_site::clock::{LocalNs, PeerNs};
use teleop_site::playout::{parse_margin_ms, Playout, PlayoutFeed, Sample, FLOOR_WINDOW_NS};

const MS: u64 = 1_000_000;
/// The sender's clock runs this far ahead of the receiver's (the buffer never compares them).
const OFFSET_NS: u64 = 5_000_000_000_000;

/// Samples sent every ms from sender time `OFFSET_NS + k ms`, arriving `delay(k)` later on the
/// receiver's clock, order preserved (a sample never arrives before its predecessor), as
/// linkem's order-preserving jitter delivers them.
fn link(n: u64, mut delay_ns: impl FnMut(u64) -> u64) -> Vec<Sample<u64>> {
    let mut last = 0;
    (1..=n)
        .map(|k| {
            let sent_rx = k * MS; // send time on the receiver's clock
            let arrival = (sent_rx + delay_ns(k)).max(last);
            last = arrival;
            Sample {
                seq: k,
                sent_ns: PeerNs(sent_rx + OFFSET_NS),
                arrival_ns: LocalNs(arrival),
                value: k,
            }
        })
        .collect()
}

/// Runs a receiver ticking at `phase_ns + j ms` over `samples`; per tick from `from_ns` on, the
/// delay the loop sees (tick time minus the held sample's send time on the receiver's clock),
/// in ns. `buffer` None: the newest arrived sample each tick.
fn seen_delays(
    samples: &[Sample<u64>],
    mut buffer: Option<&mut Playout<u64>>,
    phase_ns: u64,
    from_ns: u64,
) -> Vec<i64> {
    let end = samples.last().unwrap().arrival_ns.0;
    let (mut next, mut held, mut out) = (0, None::<u64>, Vec::new());
    let mut t = phase_ns;
    while t < end {
        while next < samples.len() && samples[next].arrival_ns.0 <= t {
            match buffer.as_deref_mut() {
                Some(b) => b.insert(samples[next]),
                None => held = Some(samples[next].value),
            }
            next += 1;
        }
        if let Some(b) = buffer.as_deref_mut() {
            if let Some(s) = b.release(LocalNs(t)) {
                held = Some(s.value);
            }
        }
        if let (Some(k), true) = (held, t >= from_ns) {
            out.push(t as i64 - (k * MS) as i64);
        }
        t += MS;
    }
    out
}

fn spread(v: &[i64]) -> i64 {
    v.iter().max().unwrap() - v.iter().min().unwrap()
}

#[test]
fn jitter_inside_the_margin_becomes_a_constant_delay() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    // 20 ms ± 5 ms uniform, order preserved: transit in [15, 25] ms.
    let samples = link(6000, |_| 15 * MS + rng.gen_range(0..=10 * MS));
    let mut b = Playout::for_period(11 * MS, MS);
    let with = seen_delays(&samples, Some(&mut b), 300_000, 1000 * MS);
    let without = seen_delays(&samples, None, 300_000, 1000 * MS);
    // The floor is the least transit seen (15 ms and a little), plus the 11 ms margin, plus
    // the tick's wait (< 1 ms); it rises by at most 50 ppm between the rare samples at the
    // bottom of this order-preserving jitter: the delay seen steps by a period now and then.
    let steps = with.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(
        with.windows(2).all(|w| (w[1] - w[0]).abs() <= MS as i64),
        "a step of more than a period"
    );
    assert!(
        steps * 200 <= with.len(),
        "{steps} steps in {} ticks",
        with.len()
    );
    // The least transit seen comes down towards 15 ms as the rare bottom samples show up
    // (order-preserving jitter makes them rare): a step or two of a period in the first
    // seconds, so within two periods in all.
    assert!(
        spread(&with) <= 2 * MS as i64,
        "spread {} ns",
        spread(&with)
    );
    assert!(
        with.iter()
            .all(|d| (26 * MS as i64..=29 * MS as i64).contains(d)),
        "{:?}",
        (with.iter().min(), with.iter().max())
    );
    // Without the buffer the delay seen follows the jitter (and its bunching).
    assert!(spread(&without) >= 8 * MS as i64, "{}", spread(&without));
    let steps_without = without.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(steps_without * 2 >= without.len(), "{steps_without}");
    let c = b.counts();
    assert_eq!(c.late, 0, "{c:?}");
    assert_eq!(c.overflowed, 0);
    assert_eq!(c.resets, 0);
    assert!(c.released >= 5900, "{c:?}");
}

#[test]
fn a_sample_later_than_the_margin_is_counted_and_handed_over_on_arrival() {
    // 20 ms flat, but every 100th sample (and so, in order, its followers) 30 ms late.
    let samples = link(3000, |k| if k % 100 == 50 { 50 * MS } else { 20 * MS });
    let mut b = Playout::for_period(5 * MS, MS);
    let seen = seen_delays(&samples, Some(&mut b), 0, 500 * MS);
    let c = b.counts();
    // The late one and those it held back beyond 5 ms: 25 per episode, 30 episodes.
    assert!(c.late >= 25 * 25, "{c:?}");
    // Never a sample older than the one held before (the loop's value never goes back).
    let max_seen = *seen.iter().max().unwrap();
    assert!(max_seen <= 51 * MS as i64, "{max_seen}");
    assert!(*seen.iter().min().unwrap() >= 25 * MS as i64);
}

#[test]
fn the_floor_follows_a_longer_route_within_its_window() {
    // 10 ms for 3 s, then 30 ms: a while later the buffer adds its margin again, not 20 ms more.
    let samples = link(9000, |k| if k < 3000 { 10 * MS } else { 30 * MS });
    let mut b = Playout::for_period(4 * MS, MS);
    let late_part = seen_delays(
        &samples,
        Some(&mut b),
        0,
        3000 * MS + FLOOR_WINDOW_NS + 300 * MS,
    );
    assert!(
        late_part
            .iter()
            .all(|d| (34 * MS as i64..35 * MS as i64).contains(d)),
        "{:?}",
        (late_part.iter().min(), late_part.iter().max())
    );
}

#[test]
fn a_restarted_sender_starts_a_new_epoch() {
    let mut b = Playout::new(2 * MS, 64);
    for k in 1..=50 {
        b.insert(Sample {
            seq: k,
            sent_ns: PeerNs(k * MS),
            arrival_ns: LocalNs(k * MS + 3 * MS),
            value: k,
        });
    }
    assert!(b.release(LocalNs(60 * MS)).is_some());
    // Numbering from 1 again, on a clock 1000 s behind: released 2 ms after its own floor.
    let restart = |k: u64| Sample {
        seq: k,
        sent_ns: PeerNs(k * MS),
        arrival_ns: LocalNs(1_000_000 * MS + k * MS),
        value: 1000 + k,
    };
    b.insert(restart(1));
    assert_eq!(b.counts().resets, 1);
    assert_eq!(b.release(LocalNs(1_000_000 * MS + MS)), None, "not due yet");
    // (Due at the floor plus 2 ms, and the floor's slow rise of 50 ppm: well within 0.1 ms.)
    assert_eq!(
        b.release(LocalNs(1_000_000 * MS + 3 * MS + 100_000))
            .map(|s| s.value),
        Some(1001)
    );
}

#[test]
fn a_full_ring_drops_its_oldest() {
    let mut b = Playout::new(100 * MS, 8);
    for k in 1..=10 {
        b.insert(Sample {
            seq: k,
            sent_ns: PeerNs(k),
            arrival_ns: LocalNs(k),
            value: k,
        });
    }
    assert_eq!(b.pending(), 8);
    assert_eq!(b.counts().overflowed, 2);
    let s = b.release(LocalNs(200 * MS)).unwrap();
    assert_eq!(s.value, 10);
    assert_eq!(b.counts().superseded, 7);
}

#[test]
fn the_feed_carries_samples_from_another_thread_in_order() {
    let feed = PlayoutFeed::new(4096);
    let tx = feed.clone();
    std::thread::spawn(move || {
        for k in 1..=1000u64 {
            tx.push(Sample {
                seq: k,
                sent_ns: PeerNs(k * MS),
                arrival_ns: LocalNs(k * MS),
                value: k,
            });
        }
    })
    .join()
    .unwrap();
    let mut b = Playout::new(0, 2048);
    let mut seqs = Vec::new();
    b.drain(&feed, |s| seqs.push(s.seq));
    assert_eq!(seqs, (1..=1000).collect::<Vec<_>>());
    assert_eq!(b.release(LocalNs(1000 * MS)).map(|s| s.value), Some(1000));
}

#[test]
fn margins_parse_or_say_what_is_wrong() {
    assert_eq!(parse_margin_ms("off"), Ok(None));
    assert_eq!(parse_margin_ms(" 6.5 "), Ok(Some(6.5)));
    assert_eq!(parse_margin_ms("0"), Ok(Some(0.0)));
    for bad in ["-1", "nan", "inf", "501", "fast", ""] {
        let e = parse_margin_ms(bad).unwrap_err();
        assert!(e.contains("margin in ms"), "{bad}: {e}");
    }
}

/// Without `--playout-ms` the sites deliver through [`Playout::latest`] (one receive path,
/// `teleop_site::receive`): on links that jitter, move to a longer route and back, and drop
/// from 30 to 5 ms (where a floor-keeping buffer would hold the early samples), it hands the
/// loop exactly what taking the newest arrival each tick does, and never holds a sample back.
#[test]
fn the_latest_value_buffer_is_the_newest_arrival_each_tick() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let links = [
        link(4000, |_| 15 * MS + rng.gen_range(0..=10 * MS)),
        link(6000, |k| match k {
            0..=1999 => 10 * MS,
            2000..=3999 => 30 * MS,
            _ => 5 * MS,
        }),
    ];
    for samples in &links {
        let mut b = Playout::latest();
        let with = seen_delays(samples, Some(&mut b), 300_000, 0);
        let without = seen_delays(samples, None, 300_000, 0);
        assert_eq!(with, without);
        let c = b.counts();
        assert_eq!((c.late, c.overflowed, c.resets), (0, 0, 0), "{c:?}");
        // Every sample that arrived by the last tick was handed over or superseded by a newer
        // one at the same tick; none is left pending.
        let end = samples.last().unwrap().arrival_ns.0;
        let mut last_tick = 300_000;
        while last_tick + MS < end {
            last_tick += MS;
        }
        let arrived = samples
            .iter()
            .filter(|s| s.arrival_ns.0 <= last_tick)
            .count();
        assert_eq!(c.released + c.superseded, arrived as u64, "{c:?}");
        assert_eq!(b.pending(), 0);
    }
}
