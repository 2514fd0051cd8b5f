//! Controllers as plain structs with `step`: no I/O, no allocation, no locks. The sites' loops
//! and the simulator own timing, I/O and safety around them (the copper-rs split of algorithm
//! and runtime wrapper).

pub mod ideal_law;
pub mod position_pd;
pub mod state_space;

pub use ideal_law::IdealLaw;
pub use position_pd::{position_pd_ss, PositionPd};
pub use state_space::StateSpaceController;

use crate::error::Result;

/// A discrete-time controller `u = K y`, stepped once per control period.
pub trait Controller: Send + std::fmt::Debug {
    /// A short name for logs and reports.
    fn name(&self) -> &str;
    /// Number of measurements it reads.
    fn ninputs(&self) -> usize;
    /// Number of actuator commands it writes.
    fn noutputs(&self) -> usize;
    /// One period: read `y`, write `u`. Must not allocate. Errors only on wrong slice lengths.
    fn step(&mut self, y: &[f64], u: &mut [f64]) -> Result<()>;
    /// Return to the initial (zero) state, e.g. before re-engaging after a fault.
    fn reset(&mut self);
}
