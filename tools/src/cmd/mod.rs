//! One file per subcommand.

pub mod bench;
mod bench_floor;
mod compare;
pub mod demo;
pub mod replay;
pub mod report;
pub mod twin;
