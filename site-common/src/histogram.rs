//! The one histogram of durations both sites keep: fixed-size and log-linear (the HdrHistogram
//! layout, reduced). Every power of two is split into [`SUB_BUCKETS`] equal bins, so a quantile
//! is known to within 1/[`SUB_BUCKETS`] of its value (≈ 0.1 %: bins 0.5 µs wide at a 1 ms
//! period), with no range to choose: values up to 2^44 ns (≈ 4.9 h) keep that bound, larger
//! ones count in the last bin, which reports the exact maximum. The exact minimum, maximum and
//! mean are kept beside. The counters are allocated once, and their pages mapped, in
//! [`Histogram::new`]; recording a value touches one counter and never allocates (nor takes a
//! page fault), so the real-time loops keep theirs for periods, round trips and tick work.
//!
//! **Units.** A histogram counts nanoseconds. [`Quantiles`] carry no unit of their own: they are
//! in the unit the name holding them says (`period_us`, `rtt_ms`), converted once at that edge
//! by [`Histogram::quantiles_us`] or [`Histogram::quantiles_ms`].

use std::time::Duration;

/// Bins per power of two.
pub const SUB_BUCKETS: u64 = 1024;
/// Powers of two covered above the linear range (values up to 2^(10+34) ns ≈ 4.9 h).
const OCTAVES: usize = 34;
/// log2 of [`SUB_BUCKETS`].
const BITS: u64 = 10;
/// Counters: the linear range, then [`SUB_BUCKETS`] per octave.
const BUCKETS: usize = SUB_BUCKETS as usize * (OCTAVES + 1);
/// Counters in a 4 KiB page (the smallest page size; a larger page is written more than once).
const PAGE_COUNTERS: usize = 4096 / std::mem::size_of::<u64>();

/// Counts of nanosecond durations, with exact minimum, maximum and mean. See the module
/// documentation.
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Vec<u64>,
    total: u64,
    min_ns: u64,
    max_ns: u64,
    sum_ns: u128,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// Count, median, 99th percentile, maximum, minimum and mean of a sample, in the unit the name
/// holding them says (`period_us`: µs; see the module documentation); zeros when empty.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Quantiles {
    /// Number of samples.
    pub count: u64,
    /// Median (from a [`Histogram`]: its bin's midpoint, within 0.1 %).
    pub p50: f64,
    /// 99th percentile (likewise).
    pub p99: f64,
    /// Largest sample (exact).
    pub max: f64,
    /// Smallest sample (exact).
    pub min: f64,
    /// Mean (exact).
    pub mean: f64,
}

impl Quantiles {
    /// The same quantiles divided by `divisor` (e.g. 1e3 for ns to µs); `count` unchanged.
    pub fn scaled(&self, divisor: f64) -> Self {
        Self {
            count: self.count,
            p50: self.p50 / divisor,
            p99: self.p99 / divisor,
            max: self.max / divisor,
            min: self.min / divisor,
            mean: self.mean / divisor,
        }
    }
}

fn bucket_of(v: u64) -> usize {
    if v < SUB_BUCKETS {
        return v as usize;
    }
    // v in [2^e, 2^(e+1)) with e ≥ BITS: SUB_BUCKETS bins of width 2^(e−BITS).
    let e = 63 - u64::from(v.leading_zeros());
    let octave = (e - BITS) as usize;
    let sub = ((v >> (e - BITS)) - SUB_BUCKETS) as usize;
    let idx = SUB_BUCKETS as usize + octave * SUB_BUCKETS as usize + sub;
    idx.min(BUCKETS - 1)
}

/// The midpoint of bucket `idx` (its lower edge in the exact linear range).
fn value_of(idx: usize) -> f64 {
    let s = SUB_BUCKETS as usize;
    if idx < s {
        return idx as f64;
    }
    let octave = (idx - s) / s;
    let sub = ((idx - s) % s) as u64;
    let width = 1u64 << octave;
    let lower = (SUB_BUCKETS + sub) << octave;
    lower as f64 + (width as f64 - 1.0) / 2.0
}

impl Histogram {
    /// An empty histogram (allocates its counters, 280 KiB, once, and writes a counter of each
    /// page so that the pages are the process's before the loop runs: a record never waits for
    /// the kernel to map one).
    pub fn new() -> Self {
        let mut counts = vec![0; BUCKETS];
        // A zeroed allocation is mapped lazily: each page's first write would fault (5-20 µs
        // on a VM) in the loop. `black_box`: the compiler may not drop the writes of zero.
        for page in counts.chunks_mut(PAGE_COUNTERS) {
            *std::hint::black_box(&mut page[0]) = 0;
        }
        Self {
            counts,
            total: 0,
            min_ns: u64::MAX,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Counts one value in ns. Never allocates.
    pub fn record_ns(&mut self, ns: u64) {
        if let Some(c) = self.counts.get_mut(bucket_of(ns)) {
            *c += 1;
        }
        self.total += 1;
        self.min_ns = self.min_ns.min(ns);
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
    }

    /// Counts one [`Duration`] (saturating at `u64::MAX` ns). Never allocates.
    pub fn record(&mut self, d: Duration) {
        self.record_ns(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Number of values counted.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// The value bin `idx` stands for, ns: its midpoint clamped to the exact minimum and
    /// maximum; the maximum for the last bin (which holds everything beyond the range).
    fn value_at(&self, idx: usize) -> f64 {
        if idx == BUCKETS - 1 {
            return self.max_ns as f64;
        }
        value_of(idx).clamp(self.min_ns as f64, self.max_ns as f64)
    }

    /// The value at quantile `q` in [0, 1], ns: its bin's midpoint, clamped to the exact
    /// minimum and maximum (0 when empty).
    pub fn quantile_ns(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (idx, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return self.value_at(idx);
            }
        }
        self.max_ns as f64
    }

    /// The value at quantile `q` in [0, 1] of the distances |value − `centre_ns`|, ns (0 when
    /// empty): the bins taken in order of their values' distance from the centre. Each bin's
    /// value is within half its width of the values it holds, so the quantile is within half a
    /// bin (0.05 % of the value) of the true distance too: a loop's period error from its periods.
    pub fn quantile_distance_ns(&self, q: f64, centre_ns: u64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let centre = centre_ns as f64;
        let distance = |idx: usize| (self.value_at(idx) - centre).abs();
        // Two fronts walking out from the centre's bin: `below` (the next bin down, inclusive)
        // and `above` (the next bin up); the nearer goes first.
        let start = bucket_of(centre_ns);
        let (mut below, mut above) = (Some(start), start + 1);
        let mut seen = 0;
        loop {
            let idx = match below {
                Some(b) if above >= BUCKETS || distance(b) <= distance(above) => {
                    below = b.checked_sub(1);
                    b
                }
                _ if above < BUCKETS => {
                    above += 1;
                    above - 1
                }
                _ => return distance(BUCKETS - 1).max(distance(0)),
            };
            seen += self.counts[idx];
            if seen >= rank {
                return distance(idx);
            }
        }
    }

    /// The counted bins: each one's value in ns (as [`Histogram::quantile_ns`] reports it) and
    /// count, in increasing value.
    pub fn buckets(&self) -> impl Iterator<Item = (f64, u64)> + '_ {
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(move |(idx, c)| (self.value_at(idx), *c))
    }

    /// Count, p50, p99, max, min and mean, ns (zeros when empty).
    pub fn quantiles_ns(&self) -> Quantiles {
        if self.total == 0 {
            return Quantiles::default();
        }
        Quantiles {
            count: self.total,
            p50: self.quantile_ns(0.5),
            p99: self.quantile_ns(0.99),
            max: self.max_ns as f64,
            min: self.min_ns as f64,
            mean: self.sum_ns as f64 / self.total as f64,
        }
    }

    /// [`Histogram::quantiles_ns`] in µs.
    pub fn quantiles_us(&self) -> Quantiles {
        self.quantiles_ns().scaled(1e3)
    }

    /// [`Histogram::quantiles_ns`] in ms.
    pub fn quantiles_ms(&self) -> Quantiles {
        self.quantiles_ns().scaled(1e6)
    }
}

/// Exact quantiles of a sample (sorted copy; non-finite values left out), in the sample's
/// unit; zeros when empty.
pub fn exact_quantiles(values: &[f64]) -> Quantiles {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Quantiles::default();
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| {
        let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[rank - 1]
    };
    Quantiles {
        count: v.len() as u64,
        p50: at(0.5),
        p99: at(0.99),
        max: v[v.len() - 1],
        min: v[0],
        mean: v.iter().sum::<f64>() / v.len() as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_bucket_precision() {
        let mut h = Histogram::new();
        let values: Vec<u64> = (1..=100_000u64).map(|i| i * 37).collect();
        for v in &values {
            h.record_ns(*v);
        }
        let exact = exact_quantiles(&values.iter().map(|v| *v as f64).collect::<Vec<_>>());
        let q = h.quantiles_ns();
        for (a, b) in [(q.p50, exact.p50), (q.p99, exact.p99)] {
            assert!((a - b).abs() / b < 1.0 / SUB_BUCKETS as f64, "{a} vs {b}");
        }
        assert_eq!(q.max, exact.max);
        assert_eq!(q.min, exact.min);
        assert_eq!(q.mean, exact.mean);
        assert_eq!(q.count, 100_000);
    }

    #[test]
    fn small_values_are_exact_and_huge_ones_do_not_overflow() {
        let mut h = Histogram::new();
        for v in [0u64, 1, 2, 3, 1023] {
            h.record_ns(v);
        }
        assert_eq!(h.quantile_ns(0.5), 2.0);
        h.record_ns(u64::MAX);
        assert_eq!(h.quantiles_ns().max, u64::MAX as f64);
        assert_eq!(
            h.quantile_ns(1.0),
            u64::MAX as f64,
            "the last bin reports the maximum"
        );
        assert!(Histogram::new().quantiles_ns().count == 0);
    }

    #[test]
    fn distances_from_a_centre_are_within_half_a_bin() {
        // Periods around 1 ms, some short (a tick run at once after a late one), some long.
        let values: Vec<u64> = (0..10_000u64)
            .map(|i| match i % 10 {
                0 => 1_000_000 + i * 7,
                1 => 20_000 + i,
                _ => 999_000 + (i * 131) % 2000,
            })
            .collect();
        let mut h = Histogram::new();
        for v in &values {
            h.record_ns(*v);
        }
        let distances: Vec<f64> = values
            .iter()
            .map(|v| v.abs_diff(1_000_000) as f64)
            .collect();
        let exact = exact_quantiles(&distances);
        for (q, want) in [(0.5, exact.p50), (0.99, exact.p99), (1.0, exact.max)] {
            let got = h.quantile_distance_ns(q, 1_000_000);
            // Half a bin of the values near 1 ms (512 ns wide) or of those beyond 1 ms + 48 µs.
            let half_bin = 1_100_000.0 / SUB_BUCKETS as f64 / 2.0;
            assert!((got - want).abs() <= half_bin, "q {q}: {got} vs {want}");
        }
        assert_eq!(Histogram::new().quantile_distance_ns(0.5, 1000), 0.0);
        let mut one = Histogram::new();
        one.record_ns(5);
        assert_eq!(
            one.quantile_distance_ns(0.99, u64::MAX),
            u64::MAX as f64 - 5.0
        );
    }

    #[test]
    fn recording_takes_no_page_fault() {
        // This thread's minor faults (`/proc/thread-self/stat`, the 10th field).
        fn minor_faults() -> u64 {
            let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
            let fields = stat.rfind(')').map_or("", |i| &stat[i + 2..]);
            fields
                .split(' ')
                .nth(7)
                .and_then(|f| f.parse().ok())
                .unwrap_or(0)
        }
        let mut h = Histogram::new();
        // A value in the first counter of every page.
        let values: Vec<u64> = (0..BUCKETS)
            .step_by(PAGE_COUNTERS)
            .map(|i| value_of(i) as u64)
            .collect();
        let before = minor_faults();
        for v in &values {
            h.record_ns(*v);
        }
        let faults = minor_faults() - before;
        assert_eq!(h.count(), values.len() as u64);
        assert!(
            faults < 8,
            "{faults} page faults over {} pages",
            values.len()
        );
    }

    #[test]
    fn a_one_ms_period_is_resolved_to_half_a_microsecond_in_microseconds() {
        // 99 periods of 1000.2 µs and one of 1050 µs, as a loop's ticker records them.
        let mut h = Histogram::new();
        for _ in 0..99 {
            h.record(Duration::from_nanos(1_000_200));
        }
        h.record(Duration::from_micros(1050));
        let q = h.quantiles_us();
        assert_eq!(q.count, 100);
        assert!((q.p50 - 1000.2).abs() <= 0.5, "{q:?}");
        assert!((q.p99 - 1000.2).abs() <= 0.5, "{q:?}");
        assert_eq!((q.max, q.min), (1050.0, 1000.2));
        assert!((q.mean - 1000.698).abs() < 1e-9, "{q:?}");
        assert_eq!(h.quantiles_ms().max, 1.05);
    }
}
