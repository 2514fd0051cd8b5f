//! The playout (de-jitter) buffer: each received sample is handed to the loop a constant time
//! after it was sent, so a link whose delay varies — jitter, bunched delivery after a late
//! packet — looks to the control loop like the fixed delay the controller was designed for.
//!
//! Why: the H∞ design covers a fixed delay (the Padé model in the plant). Taking the newest
//! sample each tick over a jittery link makes the delay the loop sees vary from tick to tick;
//! with order-preserving jitter it grows at rate 1 while a late packet holds the queue and then
//! drops at once, and a loop stable under every fixed delay can go unstable under that (issue 6:
//! 10 % loss + 5 ms jitter at 20 ms). Buffering to a constant delay is the classic remedy in
//! teleoperation — Kosuge, Murayama & Takeo, "Bilateral feedback control of telemanipulators
//! via computer network", IROS 1996 ("virtual time delay") — and the playout buffer of packet
//! audio: Ramjee, Kurose, Towsley & Schulzrinne, "Adaptive playout mechanisms for packetized
//! audio applications in wide-area networks", INFOCOM 1994.
//!
//! How, without synchronised clocks: each sample carries its send time on the sender's clock
//! and its arrival time on ours. Their difference, the *transit*, is the one-way delay plus an
//! unknown constant clock offset. The *floor* is the least transit seen, allowed to rise slowly
//! ([`FLOOR_SLEW_PPM`]: the clocks' rates may differ) and to jump up when a whole
//! [`FLOOR_WINDOW_NS`] of samples came later than the margin (a longer route); a sample is *due*
//! at `send + floor + margin` on our clock. Each tick the loop takes the newest due sample; older due ones are superseded (the
//! loop wants the newest value, as without the buffer). The delay added is `margin` minus the
//! sample's own transit above the floor: the margin should cover the link's peak-to-peak
//! jitter, and a sample later than that (`late`) is handed over as soon as it arrives.
//!
//! A sample numbered at or below the last one inserted starts a new epoch (a restarted
//! sender numbers from 1 again; its clock may differ): the buffer and the floor are cleared.
//!
//! Concurrency: the Zenoh callback pushes into a [`PlayoutFeed`] (a bounded lock-free queue
//! that drops its oldest entry when full, never blocks); the loop drains it into the
//! [`Playout`], a plain single-threaded struct with a ring allocated once.

use std::sync::Arc;

use crossbeam_queue::ArrayQueue;

use crate::clock::{LocalNs, PeerNs, PeerOffset};

/// Span of the delay floor's windowed minimum, ns (2 s: long enough to contain a packet at the
/// bottom of any jitter distribution, short enough to follow clock drift of 100 ppm to 0.2 ms).
pub const FLOOR_WINDOW_NS: u64 = 2_000_000_000;
/// Buckets of the windowed minimum.
pub const FLOOR_BUCKETS: usize = 8;
/// Rate at which the floor may rise, in ppm of elapsed time: the rates of two NTP-disciplined
/// clocks differ by a few ppm. A faster drift (free-running crystals, up to ~100 ppm) eats into
/// the margin until a window of late samples makes the floor jump up: it heals in steps.
pub const FLOOR_SLEW_PPM: f64 = 50.0;
/// Largest margin accepted, ms.
pub const MAX_MARGIN_MS: f64 = 500.0;

/// One received sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<T> {
    /// The sender's sequence number.
    pub seq: u64,
    /// Send time on the sender's clock.
    pub sent_ns: PeerNs,
    /// Arrival time on this site's clock.
    pub arrival_ns: LocalNs,
    /// The payload.
    pub value: T,
}

impl<T> Sample<T> {
    /// Arrival minus send time (one-way delay plus the clocks' offset), ns.
    fn transit_ns(&self) -> i64 {
        PeerOffset::transit(self.sent_ns, self.arrival_ns).0
    }
}

/// The callback's side: a bounded lock-free queue (cloning shares it).
#[derive(Debug)]
pub struct PlayoutFeed<T>(Arc<ArrayQueue<Sample<T>>>);

impl<T> Clone for PlayoutFeed<T> {
    fn clone(&self) -> Self {
        Self(Arc::clone(&self.0))
    }
}

impl<T> PlayoutFeed<T> {
    /// A queue of `capacity` samples (at least 1).
    pub fn new(capacity: usize) -> Self {
        Self(Arc::new(ArrayQueue::new(capacity.max(1))))
    }

    /// Queues `s`, dropping the oldest queued sample if the loop has not drained it in time.
    pub fn push(&self, s: Sample<T>) {
        let _ = self.0.force_push(s); // the evicted oldest sample is meant to go
    }
}

/// What the buffer counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PlayoutCounts {
    /// Samples handed to the loop.
    pub released: u64,
    /// Samples that arrived after they were due (jitter beyond the margin).
    pub late: u64,
    /// Due samples not handed over because a newer one was due at the same tick.
    pub superseded: u64,
    /// Samples dropped because the ring or the feed was full.
    pub overflowed: u64,
    /// New epochs (a sequence number at or below the last one).
    pub resets: u64,
}

/// The delay floor: the least transit, allowed to rise by [`FLOOR_SLEW_PPM`] of elapsed time
/// (the two clocks' rates may differ that much) and to jump to the windowed minimum when a
/// whole window of samples was later than the margin (a longer route).
///
/// Why not the windowed minimum alone: with order-preserving jitter a sample near the
/// bottom of the distribution must also not be held back by its predecessors, which is rare
/// (for 20 ± 5 ms at 1 kHz, a few per thousand), so the minimum of each window sits 1–2 ms
/// above the true floor by chance, and the loop's delay would step each time a window's
/// minimum expired.
#[derive(Clone, Copy, Debug)]
struct Floor {
    /// Per bucket: its number (arrival / bucket length) and least transit.
    buckets: [Option<(u64, i64)>; FLOOR_BUCKETS],
    /// The floor and the site time it was set, ns.
    level: Option<(i64, u64)>,
}

impl Floor {
    const BUCKET_NS: u64 = FLOOR_WINDOW_NS / FLOOR_BUCKETS as u64;
    const EMPTY: Floor = Floor {
        buckets: [None; FLOOR_BUCKETS],
        level: None,
    };

    fn observe(&mut self, arrival_ns: u64, transit_ns: i64, margin_ns: i64) {
        let n = arrival_ns / Self::BUCKET_NS;
        if let Some(b) = self.buckets.get_mut((n % FLOOR_BUCKETS as u64) as usize) {
            *b = match *b {
                Some((m, t)) if m == n => Some((n, t.min(transit_ns))),
                _ => Some((n, transit_ns)),
            };
        }
        let mut level = self
            .get(arrival_ns)
            .map_or(transit_ns, |f| f.min(transit_ns));
        if let Some(w) = self.window_min(arrival_ns) {
            if self.window_full(arrival_ns) && w > level.saturating_add(margin_ns) {
                level = w;
            }
        }
        self.level = Some((level, arrival_ns));
    }

    /// The floor at `now_ns`.
    fn get(&self, now_ns: u64) -> Option<i64> {
        let (level, at) = self.level?;
        let rise = now_ns.saturating_sub(at) as f64 * FLOOR_SLEW_PPM * 1e-6;
        Some(level.saturating_add(rise as i64))
    }

    /// The least transit of the buckets within the window ending at `now_ns`.
    fn window_min(&self, now_ns: u64) -> Option<i64> {
        let n = now_ns / Self::BUCKET_NS;
        self.live(n).map(|(_, t)| *t).min()
    }

    /// Every bucket of the window ending at `now_ns` saw samples.
    fn window_full(&self, now_ns: u64) -> bool {
        self.live(now_ns / Self::BUCKET_NS).count() == FLOOR_BUCKETS
    }

    fn live(&self, n: u64) -> impl Iterator<Item = &(u64, i64)> {
        self.buckets
            .iter()
            .flatten()
            .filter(move |(m, _)| *m + FLOOR_BUCKETS as u64 > n)
    }
}

/// The loop's side. See the module documentation.
#[derive(Debug)]
pub struct Playout<T> {
    margin_ns: i64,
    /// [`Playout::latest`]: every sample is due on arrival, no floor is kept.
    latest: bool,
    ring: Vec<Option<Sample<T>>>,
    /// Index of the oldest pending sample, and how many are pending.
    head: usize,
    len: usize,
    floor: Floor,
    last_seq: Option<u64>,
    counts: PlayoutCounts,
}

impl<T: Copy> Playout<T> {
    /// A buffer releasing samples `margin_ns` after the delay floor, holding up to `capacity`
    /// pending samples (allocated here, once).
    pub fn new(margin_ns: u64, capacity: usize) -> Self {
        Self {
            margin_ns: i64::try_from(margin_ns).unwrap_or(i64::MAX),
            latest: false,
            ring: vec![None; capacity.max(1)],
            head: 0,
            len: 0,
            floor: Floor::EMPTY,
            last_seq: None,
            counts: PlayoutCounts::default(),
        }
    }

    /// The margin and period of a site: room for the margin's worth of samples at period
    /// `ts_ns`, twice over, plus slack for a stalled loop.
    pub fn for_period(margin_ns: u64, ts_ns: u64) -> Self {
        let per_margin = margin_ns / ts_ns.max(1);
        Self::new(margin_ns, (2 * per_margin as usize).saturating_add(256))
    }

    /// No buffer: each tick takes the newest sample that arrived since the last (the loop's
    /// delivery without `--playout-ms`). One path with and without the buffer
    /// ([`crate::receive`]); the older samples of a tick count as superseded.
    pub fn latest() -> Self {
        Self {
            latest: true,
            ..Self::new(0, 256)
        }
    }

    /// Pending samples.
    pub fn pending(&self) -> usize {
        self.len
    }

    /// What it counted so far.
    pub fn counts(&self) -> PlayoutCounts {
        self.counts
    }

    /// [`Playout::summary`] of a buffer, `None` for [`Playout::latest`] (`--playout-ms` off):
    /// the `playout` entry of a site's summary.
    pub fn buffer_summary(&self) -> Option<PlayoutSummary> {
        (!self.latest).then(|| self.summary())
    }

    /// Its margin and counts, for a site's summary.
    pub fn summary(&self) -> PlayoutSummary {
        PlayoutSummary {
            margin_ms: self.margin_ns as f64 / 1e6,
            counts: self.counts,
        }
    }

    /// Moves everything the callback queued into the buffer; calls `arrived` on each sample
    /// in arrival order (for what must see arrivals, e.g. the round-trip time).
    pub fn drain(&mut self, feed: &PlayoutFeed<T>, mut arrived: impl FnMut(&Sample<T>)) {
        while let Some(s) = feed.0.pop() {
            arrived(&s);
            self.insert(s);
        }
    }

    /// Adds a sample that arrived.
    pub fn insert(&mut self, s: Sample<T>) {
        if self.last_seq.is_some_and(|last| s.seq <= last) {
            self.reset();
        }
        self.last_seq = Some(s.seq);
        if !self.latest {
            self.observe(&s);
        }
        let cap = self.ring.len();
        if self.len == cap {
            self.head = (self.head + 1) % cap;
            self.len -= 1;
            self.counts.overflowed += 1;
        }
        if let Some(slot) = self.ring.get_mut((self.head + self.len) % cap) {
            *slot = Some(s);
            self.len += 1;
        }
    }

    /// The floor and the late count follow a sample that arrived.
    fn observe(&mut self, s: &Sample<T>) {
        let transit = s.transit_ns();
        self.floor.observe(s.arrival_ns.0, transit, self.margin_ns);
        if let Some(floor) = self.floor.get(s.arrival_ns.0) {
            if transit > floor.saturating_add(self.margin_ns) {
                self.counts.late += 1;
            }
        }
    }

    /// The newest sample due at `now` (site clock), if one became due since the last call.
    pub fn release(&mut self, now: LocalNs) -> Option<Sample<T>> {
        let now_ns = now.0;
        // Latest-value: everything that arrived is due, whatever the floor.
        let floor = if self.latest {
            i64::MIN
        } else {
            self.floor.get(now_ns)?
        };
        let mut out = None;
        while let Some(s) = self.front() {
            if !self.is_due(&s, floor, now_ns) {
                break;
            }
            if out.is_some() {
                self.counts.superseded += 1;
            }
            out = Some(s);
            self.pop_front();
        }
        if out.is_some() {
            self.counts.released += 1;
        }
        out
    }

    fn is_due(&self, s: &Sample<T>, floor: i64, now_ns: u64) -> bool {
        if self.latest {
            return true;
        }
        // The one crossing of the two clocks: send time + floor is the send on our clock.
        i128::from(now_ns) >= PeerOffset(floor).to_local(s.sent_ns, self.margin_ns)
    }

    fn front(&self) -> Option<Sample<T>> {
        if self.len == 0 {
            return None;
        }
        self.ring.get(self.head).copied().flatten()
    }

    fn pop_front(&mut self) {
        if self.len > 0 {
            self.head = (self.head + 1) % self.ring.len();
            self.len -= 1;
        }
    }

    /// Forgets every pending sample and the floor (a new epoch).
    fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
        self.floor = Floor::EMPTY;
        self.counts.resets += 1;
    }
}

/// Parses a `--playout-ms` value: `off`, or a margin in ms (0 to [`MAX_MARGIN_MS`]).
pub fn parse_margin_ms(s: &str) -> std::result::Result<Option<f64>, String> {
    let s = s.trim();
    if s.eq_ignore_ascii_case("off") {
        return Ok(None);
    }
    match s.parse::<f64>() {
        Ok(ms) if ms.is_finite() && (0.0..=MAX_MARGIN_MS).contains(&ms) => Ok(Some(ms)),
        _ => Err(format!(
            "{s:?}: give a margin in ms from 0 to {MAX_MARGIN_MS} (about the link's \
             peak-to-peak jitter) or `off`"
        )),
    }
}

/// The buffer's part of a site's JSON summary.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PlayoutSummary {
    /// `--playout-ms`.
    pub margin_ms: f64,
    /// What it counted.
    #[serde(flatten)]
    pub counts: PlayoutCounts,
}
