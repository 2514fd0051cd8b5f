//! A networked run (both binaries, loopback Zenoh, H∞ kappa1) against the deterministic
//! simulator `teleop_synth::sim::simulate` with the same scenario, controller and delay.
//!
//! The delay: `x_m` depends only on the total loop delay D (commands plus measurements) — the
//! slave's response enters the master only through the measurement path — so the simulation
//! needs D alone, measured from the recording: at master tick k the controller used a slave
//! state whose position was integrated under command s' (the command the slave applied in
//! its previous tick, known from the previous state's echo), which in the simulator's terms is
//! D = k − 1 − s'. The real loop's D jitters by a sample and its sampling phase differs from
//! the master's by a fraction of a period, so the tolerance is what one sample of delay does:
//! the RMS difference of x_m between simulations at D and D ± 1 (relative to the RMS of x_m),
//! with a factor 1.5 for the fraction of ticks that sit a sample off.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::time::Duration;

use common::*;
use teleop_protocol::MasterMode;
use teleop_synth::control::StateSpaceController;
use teleop_synth::sim::{simulate, SignalLayout, SimSetup};

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0.0);
    for x in v {
        s += x * x;
        n += 1.0;
    }
    (s / n).sqrt()
}

/// Runs both sites for 4 s of scenario with kappa1; returns the master's recording. A run in
/// which the host held a site beyond `SITE_STALL_LIMIT_MS` is repeated (a CI run's 35 ms VM
/// stall let the master's state go stale: a fault that says nothing about the loop).
fn networked_run() -> MasterData {
    let cache = cache_dir();
    let ((), dir) = run_unstalled("sim-agreement", |dir| {
        let (name, port) = (session("simagree"), free_port());
        scenario_file(dir, 4.0);
        let mut slave = spawn_slave(&name, port, dir, &[]);
        let mut master = spawn_master(
            &name,
            port,
            dir,
            &[
                "--preset",
                "kappa1",
                "--cache-dir",
                cache.to_str().unwrap(),
                "--rate-limit-n-per-s",
                "1e12",
            ],
        );
        assert!(wait_exit(&mut master, Duration::from_secs(30), "master-site run").success());
        assert!(interrupt(&mut slave, Duration::from_secs(5), "slave-site").success());
    });
    let summary = json(&dir.join("master.json"));
    assert_eq!(
        summary["faults"].as_u64(),
        Some(0),
        "the run had a fault: {summary}"
    );

    MasterData::from_recording(&read_recording(&dir.join("master.mcap")).unwrap())
}

/// The dominant total loop delay D in samples (see the module documentation).
fn loop_delay(m: &MasterData, k0: u64) -> i64 {
    let delays = loop_delay_histogram(m, k0);
    let (&d, &count) = delays.iter().max_by_key(|(_, c)| **c).unwrap();
    let total: usize = delays.values().sum();
    eprintln!("loop delay histogram (samples: ticks): {delays:?}");
    assert!(
        count as f64 >= 0.5 * total as f64,
        "no dominant loop delay: {delays:?}"
    );
    d
}

/// The kappa1 controller the run used (from the shared cache) and its signal layout.
fn kappa1() -> (teleop_synth::DSs, SignalLayout) {
    let req = master_site::design_source::DesignRequest {
        preset: "kappa1".into(),
        ts_s: 1e-3,
        delay_s: 0.0,
        pade_order: 2,
    };
    let path = master_site::design_source::cache_path(&cache_dir(), &req).unwrap();
    let file = teleop_protocol::ControllerFile::load(path).unwrap();
    let (sys, _) = master_site::controller::discrete_system(&file, 1e-3).unwrap();
    (
        sys,
        SignalLayout::from_names(&file.inputs, &file.outputs).unwrap(),
    )
}

#[test]
fn networked_run_agrees_with_the_simulator() {
    let m = networked_run();
    let engaged: Vec<_> = m
        .ticks
        .iter()
        .filter(|t| t.msg.mode == MasterMode::Engaged)
        .collect();
    let k0 = engaged[0].msg.seq;
    let d = loop_delay(&m, k0);
    // Tick seq of the engaged stretch is simulator tick seq − k0 (after a missed deadline the
    // master device integrates the skipped periods, so time stays aligned; the controller
    // stepped once for them, a real difference the tolerance has to cover): few may be missing.
    let span = engaged.last().unwrap().msg.seq - k0 + 1;
    assert!(
        engaged.len() as f64 >= 0.99 * span as f64,
        "{} of {span} ticks",
        engaged.len()
    );
    let (sys, layout) = kappa1();
    let mut scenario = master_site::demo::scenario("free-then-wall").unwrap();
    scenario.duration_s = span as f64 * 1e-3;
    let sim = |delay: i64| {
        let setup = SimSetup {
            ts_s: 1e-3,
            delay_cmd_samples: delay.max(0) as usize,
            delay_meas_samples: 0,
            substeps: 4,
            layout: layout.clone(),
        };
        let mut k = StateSpaceController::new("kappa1", sys.clone());
        simulate(&setup, &scenario, &mut k).unwrap()
    };
    let base = sim(d);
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
    let b = signals(&base);
    let others: Vec<_> = [d - 1, d + 1]
        .into_iter()
        .filter(|x| *x >= 0)
        .map(|x| signals(&sim(x)))
        .collect();
    for (j, name) in ["x_m", "x_s (as received)"].into_iter().enumerate() {
        let scale = rms(idx.iter().map(|i| b[j][*i]));
        let diff = |a: &[f64]| rms(idx.iter().map(|i| a[*i] - b[j][*i])) / scale;
        let err = diff(&net[j]);
        let one_sample = others.iter().map(|o| diff(&o[j])).fold(0.0, f64::max);
        let tol = 1.5 * one_sample;
        eprintln!(
            "{name}, D = {d}: rms(net − sim)/rms = {err:.5}; one sample of delay moves it {one_sample:.5}; tolerance {tol:.5}"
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
