//! A networked run (both binaries, loopback Zenoh, H∞ kappa1) against the deterministic
//! simulator `teleop_synth::sim::simulate` with the same scenario, controller and delay — and
//! that simulator's fixed-delay loop against the offline twin of the run (`teleop_tools::twin`:
//! the two sites' own tick cores and devices over delay lines, from the run's flags), which
//! must be bit for bit the same, so the comparison is with what the sites' code does.
//!
//! The delay: `x_m` depends only on the total loop delay D (commands plus measurements) — the
//! slave's response enters the master only through the measurement path — so the simulation
//! needs D alone, measured from the recording: at master tick k the controller used a slave
//! state whose position was integrated under command s' (the command the slave applied in
//! its previous tick, known from the previous state's echo), which in the simulator's terms is
//! D = k − 1 − s'.
//!
//! The timing the run had is fed to the simulator (`simulate_observed`): the deadlines at
//! which the master ticked (a host that holds the process past deadlines makes it skip them;
//! the master then catches its controller up on held inputs, and so does the simulator) and
//! the delay D observed at each tick. So a run on a host that steals CPU is compared with the
//! loop it actually ran, and a loop whose software differs from the simulator's still fails.
//! What remains is the sampling phase between the sites (a fraction of a period) and the
//! ticks at which D is not observed, so the tolerance is what one sample of delay does: the
//! RMS difference of x_m between fixed-delay simulations at D and D ± 1 (relative to the RMS
//! of x_m, D the median), with a factor 1.5.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::*;
use teleop_protocol::MasterMode;
use teleop_synth::control::StateSpaceController;
use teleop_synth::sim::{simulate, simulate_observed, SimSetup};
use testkit::sites::rms;

/// The master's flags of the run (and of its twin): kappa1 from the shared cache, the rate limit
/// out of reach.
fn master_flags(cache: &Path) -> [&str; 6] {
    [
        "--preset",
        "kappa1",
        "--cache-dir",
        cache.to_str().unwrap(),
        "--rate-limit-n-per-s",
        "1e12",
    ]
}

/// Runs both sites for 4 s of scenario with kappa1; returns the master's recording. A run in
/// which the host held a site beyond `SITE_STALL_LIMIT_MS` is repeated (a CI run's 35 ms VM
/// stall let the master's state go stale: a fault that says nothing about the loop).
fn networked_run() -> (MasterData, serde_json::Value, PathBuf) {
    let cache = cache_dir();
    let ((), dir) = run_unstalled("sim-agreement", |dir| {
        let (name, port) = (session("simagree"), free_port());
        scenario_file(dir, 4.0);
        let mut slave = spawn_slave(&name, port, dir, &[]);
        let mut master = spawn_master(&name, port, dir, &master_flags(&cache));
        assert!(wait_exit(&mut master, Duration::from_secs(30), "master-site run").success());
        assert!(interrupt(&mut slave, Duration::from_secs(5), "slave-site").success());
    });
    let summary = json(&dir.join("master.json"));
    assert_eq!(
        summary["faults"].as_u64(),
        Some(0),
        "the run had a fault: {summary}"
    );

    let m = MasterData::from_recording(&read_recording(&dir.join("master.mcap")).unwrap());
    (m, summary, dir)
}

/// The offline twin, built from this run's flags, gives the fixed-delay simulation's x_m bit
/// for bit.
fn assert_the_twin_runs_the_simulators_loop(dir: &Path, d: i64, x_m: &[f64]) {
    let twin = twin_x_m(dir, d);
    let n = twin.len().min(x_m.len());
    let err = rms((0..n).map(|i| twin[i] - x_m[i])) / rms(x_m[..n].iter().copied());
    eprintln!("twin (both cores) against the fixed-delay simulation at D = {d}: {err:.2e}");
    assert!(
        err <= 1e-12,
        "the twin's loop is not the simulator's: {err:e}"
    );
}

/// x_m of the offline twin (`teleop_tools::twin`: both sites' tick cores and simulated devices)
/// run with the networked run's flags at a loop delay of `d` periods, from its first engage.
fn twin_x_m(dir: &Path, d: i64) -> Vec<f64> {
    use clap::Parser;
    let scenario = dir.join("scenario.toml");
    let cache = cache_dir();
    let argv = ["master-site", "run"]
        .into_iter()
        .chain(master_flags(&cache))
        .chain(["--scenario", scenario.to_str().unwrap()]);
    let master_site::cli::Command::Run(args) =
        master_site::cli::Cli::try_parse_from(argv).unwrap().command
    else {
        panic!("not run")
    };
    let slave =
        slave_site::Cli::try_parse_from(["slave-site", "--scenario", scenario.to_str().unwrap()])
            .unwrap();
    let slave = slave_site::cli::SlaveConfig::from_cli(slave).unwrap();
    let link = teleop_tools::twin::TwinLink::with_loop_delay(d.max(1) as u64).unwrap();
    let run = teleop_tools::twin::run(&args, &slave, link).unwrap();
    let k0 = run.engaged_at.unwrap();
    run.ticks[k0..].iter().map(|t| t.x_m).collect()
}

/// The median total loop delay D in samples (see the module documentation).
fn median_loop_delay(m: &MasterData, k0: u64) -> i64 {
    let delays = loop_delay_histogram(m, k0);
    eprintln!("loop delay histogram (samples: ticks): {delays:?}");
    let total: usize = delays.values().sum();
    let mut seen = 0;
    for (&d, &n) in &delays {
        seen += n;
        if 2 * seen >= total {
            return d;
        }
    }
    panic!("no loop delay observed")
}

/// Tick seq of the engaged stretch is simulator step seq − k0. Deadlines the host took (the
/// loop held from running past them) are skipped and fed to the simulator; those the loop
/// itself skipped (its own overrun) may be one in a hundred, no more.
fn assert_few_skipped_by_the_loop(ran: u64, span: u64, machine: u64) {
    let own = (span - ran).saturating_sub(machine);
    assert!(
        own as f64 <= 0.01 * span as f64,
        "{ran} of {span} ticks ran; the host took {machine}, so the loop skipped {own} itself"
    );
}

#[test]
fn networked_run_agrees_with_the_simulator() {
    retry_if_host_stole("networked_run_agrees_with_the_simulator", |_| {
        networked_run_agrees_with_the_simulator_once()
    });
}

fn networked_run_agrees_with_the_simulator_once() {
    let (m, summary, dir) = networked_run();
    let engaged: Vec<_> = m
        .ticks
        .iter()
        .filter(|t| t.msg.mode == MasterMode::Engaged)
        .collect();
    let k0 = engaged[0].msg.seq;
    let d = median_loop_delay(&m, k0);
    let span = engaged.last().unwrap().msg.seq - k0 + 1;
    let machine = summary["loop_timing"]["deadlines_skipped_not_running"]
        .as_u64()
        .unwrap();
    assert_few_skipped_by_the_loop(engaged.len() as u64, span, machine);
    let (sys, layout) = testkit::sites::cached_kappa1(&cache_dir());
    let mut scenario = master_site::scenarios::scenario("free-then-wall").unwrap();
    scenario.duration_s = span as f64 * 1e-3;
    let setup = |delay: i64| SimSetup {
        ts_s: 1e-3,
        delay_cmd_samples: delay.max(0) as usize,
        delay_meas_samples: 0,
        substeps: 4,
        layout: layout.clone(),
    };
    let controller = || StateSpaceController::new("kappa1", sys.clone());
    let sim = |delay: i64| simulate(&setup(delay), &scenario, &mut controller()).unwrap();
    let pattern = tick_pattern(&m, k0, span as usize);
    let skipped = pattern.ran.iter().filter(|r| !**r).count();
    eprintln!("{skipped} of {span} deadlines skipped (the host took {machine})");
    let base = simulate_observed(&setup(d), &scenario, &mut controller(), &pattern).unwrap();
    let meas_mean = pattern.meas_delay_samples.iter().sum::<usize>() as f64 / span as f64;
    eprintln!("measurement age at the master: mean {meas_mean:.2} periods");
    let fixed = sim(d);
    // Like with like: the simulator's fixed-delay loop is the sites' own cores' loop.
    assert_the_twin_runs_the_simulators_loop(&dir, d, &fixed.x_m_m);
    let idx: Vec<usize> = engaged
        .iter()
        .map(|t| (t.msg.seq - k0) as usize)
        .filter(|i| *i < base.len())
        .collect();
    // The slave position the controller used: with all of D on the command path the
    // simulator's x_s is exactly that measurement.
    let signals = |tr: &teleop_synth::sim::Trace| [tr.x_m_m.clone(), tr.x_s_m.clone()];
    let mut net = [vec![0.0; base.len()], vec![0.0; base.len()]];
    for t in &engaged {
        let i = (t.msg.seq - k0) as usize;
        if i < base.len() {
            net[0][i] = t.msg.x_m.as_slice()[0];
            net[1][i] = t.msg.slave_state.map_or(f64::NAN, |s| s.x_s.as_slice()[0]);
        }
    }
    let (mut b, f) = (signals(&base), signals(&fixed));
    // The observed simulation's x_s as its master saw it (its measurement delay at each step).
    b[1] = x_s_as_seen(&base, &pattern);
    let others: Vec<_> = [d - 1, d + 1]
        .into_iter()
        .filter(|x| *x >= 0)
        .map(|x| signals(&sim(x)))
        .collect();
    for (j, name) in ["x_m", "x_s (as received)"].into_iter().enumerate() {
        let scale = rms(idx.iter().map(|i| b[j][*i]));
        let diff = |a: &[f64], to: &[f64]| rms(idx.iter().map(|i| a[*i] - to[*i])) / scale;
        let err = diff(&net[j], &b[j]);
        let one_sample = others
            .iter()
            .map(|o| diff(&o[j], &f[j]))
            .fold(0.0, f64::max);
        let tol = 1.5 * one_sample;
        eprintln!(
            "{name}, D = {d}: rms(net − sim)/rms = {err:.5} (against a fixed-delay, every-tick \
             simulation {:.5}); one sample of delay moves it {one_sample:.5}; tolerance {tol:.5}",
            diff(&net[j], &f[j])
        );
        assert!(
            tol < 0.1,
            "{name}: the tolerance would not discriminate: {tol}"
        );
        assert!(
            err <= tol,
            "{name}: networked differs from the simulation by {err:.5} (> {tol:.5})"
        );
    }
}
