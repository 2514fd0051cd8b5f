//! A time series reduced for a plot while it streams: consecutive samples fall into buckets,
//! each keeping its lowest and highest sample, and when [`MAX_BUCKETS`] are full neighbouring
//! buckets merge pairwise (each then spans twice the samples). Drawn as each bucket's extreme
//! points in time order, a spike of one sample in an hour's run still shows, and the plot of
//! any run holds at most `2 × MAX_BUCKETS` points.
//!
//! The min/max ("envelope") decimation is how long-signal viewers draw (e.g. PlotJuggler's and
//! oscilloscopes' peak detection); the pairwise merge makes it one pass without knowing the
//! length up front.

/// Buckets kept; a plot 1–2 thousand pixels wide gets one or two buckets a pixel.
pub const MAX_BUCKETS: usize = 2048;

/// One bucket: its extreme samples as (time, value).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bucket {
    low: (f64, f64),
    high: (f64, f64),
}

impl Bucket {
    fn merge(self, later: Self) -> Self {
        Self {
            low: if later.low.1 < self.low.1 {
                later.low
            } else {
                self.low
            },
            high: if later.high.1 > self.high.1 {
                later.high
            } else {
                self.high
            },
        }
    }
}

/// See the module documentation.
#[derive(Clone, Debug, Default)]
pub struct Envelope {
    full: Vec<Bucket>,
    open: Option<Bucket>,
    in_open: u64,
    per_bucket: u64,
}

impl Envelope {
    /// Adds the sample `value` at `t` (non-finite values are left out of the plot).
    pub fn push(&mut self, t: f64, value: f64) {
        if !value.is_finite() {
            return;
        }
        let b = Bucket {
            low: (t, value),
            high: (t, value),
        };
        self.open = Some(self.open.map_or(b, |o| o.merge(b)));
        self.in_open += 1;
        if self.in_open >= self.per_bucket.max(1) {
            self.close_open();
        }
    }

    fn close_open(&mut self) {
        let Some(b) = self.open.take() else {
            return;
        };
        self.in_open = 0;
        self.full.push(b);
        if self.full.len() >= MAX_BUCKETS {
            self.full = self
                .full
                .chunks(2)
                .map(|p| p.iter().copied().reduce(Bucket::merge).unwrap_or(p[0]))
                .collect();
            self.per_bucket = self.per_bucket.max(1) * 2;
        }
    }

    /// The points to draw: each bucket's extremes in time order.
    pub fn points(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(2 * (self.full.len() + 1));
        for b in self.full.iter().chain(self.open.as_ref()) {
            let (a, z) = if b.low.0 <= b.high.0 {
                (b.low, b.high)
            } else {
                (b.high, b.low)
            };
            out.push(a);
            if z != a {
                out.push(z);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_series_is_kept_whole() {
        let mut e = Envelope::default();
        for i in 0..100 {
            e.push(f64::from(i), f64::from(i * i));
        }
        e.push(100.0, f64::NAN);
        let p = e.points();
        assert_eq!(p.len(), 100);
        assert_eq!(p[99], (99.0, 9801.0));
    }

    #[test]
    fn a_long_series_is_bounded_and_keeps_its_extremes_in_order() {
        let mut e = Envelope::default();
        let n = 1_000_000u32;
        for i in 0..n {
            let t = f64::from(i) * 1e-3;
            let spike = if i == 777_777 { 50.0 } else { 0.0 };
            e.push(t, (t * 3.0).sin() + spike);
        }
        let p = e.points();
        assert!(p.len() <= 2 * MAX_BUCKETS + 2, "{} points", p.len());
        assert!(p.len() > MAX_BUCKETS / 2, "{} points", p.len());
        assert!(p.windows(2).all(|w| w[0].0 <= w[1].0), "time order");
        let top = p.iter().map(|x| x.1).fold(f64::MIN, f64::max);
        assert_eq!(
            top,
            (777.777f64 * 3.0).sin() + 50.0,
            "the one-sample spike survives"
        );
        let low = p.iter().map(|x| x.1).fold(f64::MAX, f64::min);
        assert!(low < -0.9999, "the troughs survive: {low}");
    }
}
