//! System algorithms: transfer function to state space, interconnection, named-signal
//! connection, linear fractional transformation, minimal realization, structural tests.

pub mod connect;
pub mod interconnect;
pub mod lft;
pub mod minreal;
pub mod structure;
pub mod tf2ss;
