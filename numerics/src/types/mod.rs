//! Types, apart from the algorithms that act on them.

pub mod state_space;
pub mod transfer_function;

pub use state_space::{Continuous, Discrete, DiscreteState, StateSpace, TimeDomain};
pub use transfer_function::{TransferFunction, TransferMatrix};
