//! A fixed-size log-linear histogram of durations (the HdrHistogram layout, reduced): every
//! power of two is split into [`SUB_BUCKETS`] equal bins, so a quantile is known to within
//! 1/[`SUB_BUCKETS`] (≈ 0.1 %, 1 µs at a 1 ms period) of its value. Allocated once; recording a value touches one
//! counter and never allocates, so the real-time loop can keep one for its periods and RTT.

/// Bins per power of two.
pub const SUB_BUCKETS: u64 = 1024;
/// Powers of two covered above the linear range (values up to 2^(10+34) ns ≈ 4.9 h).
const OCTAVES: usize = 34;
/// log2 of [`SUB_BUCKETS`].
const BITS: u64 = 10;

/// Counts of nanosecond durations, with exact minimum, maximum and mean.
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Vec<u64>,
    total: u64,
    min: u64,
    max: u64,
    sum: u128,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// Quantiles of a histogram, in nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Quantiles {
    /// Number of samples.
    pub count: u64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest sample (exact).
    pub max: f64,
    /// Smallest sample (exact).
    pub min: f64,
    /// Mean (exact).
    pub mean: f64,
}

impl Quantiles {
    /// The same quantiles divided by `divisor` (e.g. 1e3 for µs, 1e6 for ms).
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
    idx.min(SUB_BUCKETS as usize * (OCTAVES + 1) - 1)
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
    /// An empty histogram (allocates its counters once).
    pub fn new() -> Self {
        Self {
            counts: vec![0; SUB_BUCKETS as usize * (OCTAVES + 1)],
            total: 0,
            min: u64::MAX,
            max: 0,
            sum: 0,
        }
    }

    /// Count one value in ns.
    pub fn record(&mut self, v_ns: u64) {
        if let Some(c) = self.counts.get_mut(bucket_of(v_ns)) {
            *c += 1;
        }
        self.total += 1;
        self.min = self.min.min(v_ns);
        self.max = self.max.max(v_ns);
        self.sum += u128::from(v_ns);
    }

    /// Number of values counted.
    pub fn len(&self) -> u64 {
        self.total
    }

    /// Whether nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// The value at quantile `q` in [0, 1] (bucket midpoint, clamped to the exact min and max).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (idx, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return value_of(idx).clamp(self.min as f64, self.max as f64);
            }
        }
        self.max as f64
    }

    /// The counted buckets: each one's value (its midpoint, clamped to the exact min and max)
    /// and count, in increasing value.
    pub fn buckets(&self) -> impl Iterator<Item = (f64, u64)> + '_ {
        let (lo, hi) = (self.min as f64, self.max as f64);
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(move |(idx, c)| (value_of(idx).clamp(lo, hi), *c))
    }

    /// p50, p99, max, min and mean in ns (zeros when empty).
    pub fn quantiles(&self) -> Quantiles {
        if self.total == 0 {
            return Quantiles::default();
        }
        Quantiles {
            count: self.total,
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: self.max as f64,
            min: self.min as f64,
            mean: self.sum as f64 / self.total as f64,
        }
    }
}

/// Exact quantiles of a sample (sorted copy), in the sample's unit; zeros when empty.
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
            h.record(*v);
        }
        let exact = exact_quantiles(&values.iter().map(|v| *v as f64).collect::<Vec<_>>());
        let q = h.quantiles();
        for (a, b) in [(q.p50, exact.p50), (q.p99, exact.p99)] {
            assert!((a - b).abs() / b < 1.0 / SUB_BUCKETS as f64, "{a} vs {b}");
        }
        assert_eq!(q.max, exact.max);
        assert_eq!(q.min, exact.min);
        assert_eq!(q.count, 100_000);
    }

    #[test]
    fn small_values_are_exact_and_huge_ones_do_not_overflow() {
        let mut h = Histogram::new();
        for v in [0u64, 1, 2, 3, 1023] {
            h.record(v);
        }
        assert_eq!(h.quantile(0.5), 2.0);
        h.record(u64::MAX);
        assert_eq!(h.quantiles().max, u64::MAX as f64);
        assert!(Histogram::new().quantiles().count == 0);
    }
}
