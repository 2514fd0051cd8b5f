//! `linkem`: the link emulator binary. Parses flags (and the TOML file), runs the emulator
//! until SIGINT or SIGTERM, then prints the counters as JSON on stdout and exits 0. A bad
//! configuration exits 2 with the offending field named on stderr. Once listening it prints
//! one JSON line on stderr: the bound addresses and its start time on the wall clock
//! (`started_unix_ns`, the origin of scheduled outages).

use std::process::ExitCode;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context;
use clap::Parser;
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use teleop_tests::linkem::cli::Args;
use teleop_tests::linkem::Linkem;

fn main() -> ExitCode {
    let args = Args::parse();
    let config = match args.to_config() {
        Ok(config) => config,
        Err(e) => {
            eprintln!("linkem: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("linkem: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(config: &teleop_tests::linkem::LinkConfig) -> anyhow::Result<()> {
    // Registered before the sockets open, so a signal right after the ready line is caught.
    let mut signals = Signals::new([SIGINT, SIGTERM]).context("install signal handlers")?;
    let link = Linkem::start(config).context("start linkem")?;
    // The start on the wall clock, so a scheduled outage can be placed on other processes'
    // time lines (on one host: to microseconds).
    let since_start = link.started().elapsed();
    let started_unix_ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
        .saturating_sub(since_start)
        .as_nanos();
    let ready = serde_json::json!({
        "listening": link.listen().to_string(),
        "target": config.target.to_string(),
        "control": link.control_addr().map(|a| format!("tcp/{a}")),
        "started_unix_ns": u64::try_from(started_unix_ns).unwrap_or(u64::MAX),
    });
    eprintln!("{ready}");
    signals.forever().next();
    let stats = link.shutdown();
    println!("{}", serde_json::to_string(&stats).context("encode stats")?);
    Ok(())
}
