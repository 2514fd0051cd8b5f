//! What the device benches share: the simulated device they measure against, and medians.

/// A mass–spring–damper stepped per tick (the demo's slave device, semi-implicit Euler): the
/// simulated device's work, the baseline of a device link's cost.
#[derive(Default)]
pub struct Sim {
    pub x: f64,
    v: f64,
}

impl Sim {
    /// One tick of `dt` s under force `f` N.
    pub fn step(&mut self, f: f64, dt: f64) {
        let a = (f - 8.4 * self.v - 180.0 * self.x) / 0.2;
        self.v += a * dt;
        self.x += self.v * dt;
    }
}

/// The median (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
