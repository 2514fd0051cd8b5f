//! A sample-exact delay line: what goes in at tick k comes out at tick k + d. Preallocated, so
//! pushing allocates nothing.

/// A fixed delay of `d` samples over vectors of `width` values; outputs zeros until filled.
#[derive(Clone, Debug)]
pub struct DelayLine {
    width: usize,
    slots: usize,
    buf: Vec<f64>,
    head: usize,
}

impl DelayLine {
    /// A line delaying `width`-vectors by `delay_samples` (0 passes straight through).
    pub fn new(width: usize, delay_samples: usize) -> Self {
        let slots = delay_samples + 1;
        Self {
            width,
            slots,
            buf: vec![0.0; width * slots],
            head: 0,
        }
    }

    /// The delay in samples.
    pub fn delay_samples(&self) -> usize {
        self.slots - 1
    }

    /// Push this tick's vector and return the one pushed `d` ticks ago (zeros before that).
    /// `input` and `output` must have the line's width; shorter slices are padded/truncated
    /// rather than panicking.
    pub fn push(&mut self, input: &[f64], output: &mut [f64]) {
        let w = self.width;
        let start = self.head * w;
        for (dst, src) in self.buf[start..start + w].iter_mut().zip(input) {
            *dst = *src;
        }
        let oldest = (self.head + 1) % self.slots;
        let ostart = oldest * w;
        for (dst, src) in output.iter_mut().zip(&self.buf[ostart..ostart + w]) {
            *dst = *src;
        }
        self.head = oldest;
    }

    /// Forget everything (outputs zeros again until refilled).
    pub fn reset(&mut self) {
        self.buf.fill(0.0);
        self.head = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::DelayLine;

    #[test]
    fn delays_by_exactly_d_samples() {
        for d in 0..5 {
            let mut line = DelayLine::new(2, d);
            let mut out = [0.0; 2];
            for k in 0..20 {
                line.push(&[k as f64, -(k as f64)], &mut out);
                let expect = if k >= d { (k - d) as f64 } else { 0.0 };
                assert_eq!(out, [expect, -expect], "d = {d}, k = {k}");
            }
        }
    }
}
