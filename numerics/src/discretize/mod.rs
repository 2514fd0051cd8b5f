//! Continuous to discrete time.

pub mod tustin;
pub mod zoh;
