//! Frequency response and system norms.

pub mod freqresp;
pub mod h2;
pub mod hinf;
