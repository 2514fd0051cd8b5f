//! One file per subcommand.

pub mod bench;
mod bench_floor;
pub mod demo;
pub mod replay;
pub mod report;
pub mod twin;
