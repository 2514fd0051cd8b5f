//! Model reduction.

pub mod balred;
