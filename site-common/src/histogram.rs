//! A fixed-bin duration histogram for loop statistics: 1 µs bins, allocated once, recording
//! allocates nothing. Quantiles are reported at the bin's upper edge (a conservative bound, at
//! most 1 µs over); values past the last bin count in an overflow bin, and the exact maximum
//! and minimum are kept beside.

/// Histogram of durations with 1 µs bins. See the module documentation.
#[derive(Clone, Debug)]
pub struct Histogram {
    bins: Vec<u32>,
    overflow: u64,
    count: u64,
    sum_ns: u128,
    max_ns: u64,
    min_ns: u64,
}

/// Quantiles of a [`Histogram`], µs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Quantiles {
    /// Values recorded.
    pub count: u64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum (exact).
    pub max: f64,
    /// Minimum (exact; 0 when empty).
    pub min: f64,
    /// Mean.
    pub mean: f64,
}

impl Histogram {
    /// Bins covering `0..range_us` µs (at least 1).
    pub fn new(range_us: usize) -> Self {
        Self {
            bins: vec![0; range_us.max(1)],
            overflow: 0,
            count: 0,
            sum_ns: 0,
            max_ns: 0,
            min_ns: u64::MAX,
        }
    }

    /// Records a duration in ns.
    pub fn record_ns(&mut self, ns: u64) {
        let bin = usize::try_from(ns / 1000).unwrap_or(usize::MAX);
        match self.bins.get_mut(bin) {
            Some(c) => *c = c.saturating_add(1),
            None => self.overflow += 1,
        }
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
        self.min_ns = self.min_ns.min(ns);
    }

    /// Records a [`std::time::Duration`].
    pub fn record(&mut self, d: std::time::Duration) {
        self.record_ns(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Values recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest value, µs.
    pub fn max_us(&self) -> f64 {
        self.max_ns as f64 / 1e3
    }

    /// Quantile `q` (0 to 1), µs: the upper edge of the bin holding it (the maximum if it lies in
    /// the overflow bin or above the maximum; 0 when empty).
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &c) in self.bins.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return ((i + 1) as f64).min(self.max_us());
            }
        }
        self.max_us()
    }

    /// Quantile `q` of |value − centre_us|, µs (upper bin edges, at most 1 µs over).
    pub fn quantile_abs_error_us(&self, q: f64, centre_us: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let centre = centre_us.max(0.0).floor() as usize;
        let bin = |i: usize| self.bins.get(i).map_or(0, |&c| u64::from(c));
        let mut seen = 0u64;
        for d in 0..self.bins.len() {
            seen += bin(centre + d);
            if d > 0 {
                seen += centre.checked_sub(d).map_or(0, bin);
            }
            if seen >= rank {
                // Bin i holds values in [i, i + 1) µs.
                let above = (centre + d + 1) as f64 - centre_us;
                let below = centre_us - centre as f64 + d as f64;
                return above.max(below);
            }
        }
        (self.max_us() - centre_us).abs()
    }

    /// Count, p50, p99, max, min and mean, µs.
    pub fn quantiles(&self) -> Quantiles {
        Quantiles {
            count: self.count,
            p50: self.quantile_us(0.5),
            p99: self.quantile_us(0.99),
            max: self.max_us(),
            min: if self.count == 0 {
                0.0
            } else {
                self.min_ns as f64 / 1e3
            },
            mean: if self.count == 0 {
                0.0
            } else {
                self.sum_ns as f64 / self.count as f64 / 1e3
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_at_bin_edges_and_overflow_to_max() {
        let mut h = Histogram::new(100);
        for us in 1..=100u64 {
            h.record_ns(us * 1000 - 500);
        }
        let q = h.quantiles();
        assert_eq!(q.count, 100);
        assert_eq!(q.p50, 50.0);
        assert_eq!(q.p99, 99.0);
        assert!((q.max - 99.5).abs() < 1e-9);
        h.record_ns(5_000_000);
        assert_eq!(
            h.quantile_us(1.0),
            5000.0,
            "overflow reports the exact maximum"
        );
        let mut e = Histogram::new(2000);
        for _ in 0..99 {
            e.record_ns(1_000_200);
        }
        e.record_ns(1_050_000);
        assert!(e.quantile_abs_error_us(0.99, 1000.0) <= 2.0);
        assert!(e.quantile_abs_error_us(1.0, 1000.0) >= 50.0);
    }
}
