//! `master-site report`: the report and plots of a run, recomputed from its recordings.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::report;

/// Flags of `master-site report`.
#[derive(Args, Clone, Debug)]
pub struct ReportArgs {
    /// The master's recording (MCAP).
    #[arg(value_name = "FILE.mcap")]
    pub master: PathBuf,

    /// The slave's recording (adds watchdog trips, rejections and the slave's dwell time).
    #[arg(value_name = "SLAVE.mcap", conflicts_with = "slave")]
    pub slave_positional: Option<PathBuf>,

    /// The slave's recording (same as the second positional argument).
    #[arg(long, value_name = "FILE")]
    pub slave: Option<PathBuf>,

    /// Where to write report.json and the plots (default: the master recording's directory).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `master-site report`.
pub fn main(args: &ReportArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| {
        args.master
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), PathBuf::from)
    });
    let slave = args.slave.as_ref().or(args.slave_positional.as_ref());
    let (rep, files) = report::write_report(&args.master, slave.map(PathBuf::as_path), &out)?;
    master_site::cli::print_stdout(&report::human(&rep, &out, &files))?;
    Ok(())
}
