//! The offline twin (`teleop_tools::twin`): both sites' tick cores and simulated devices over
//! delay lines, built from the sites' own flags. Checked against an oracle that is not the
//! twin: the design-side simulator `teleop_synth::sim::simulate`, a plain closed loop written
//! on its own (its own loop, hold and delay lines; no supervisor, limiter or detector). Where
//! nothing limits — the engaged stretch, a rate limit out of reach — the two must give the
//! same trajectory; where the sites' safety layer acts (a divergence), the twin shows what the
//! sites do and the simulator cannot.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use clap::Parser;
use master_site::cli::{Cli, Command};
use master_site::cmd::run::RunArgs;
use slave_site::cli::SlaveConfig;
use teleop_protocol::MasterMode;
use teleop_synth::control::StateSpaceController;
use teleop_synth::sim::{simulate, SignalLayout, SimSetup};
use teleop_tools::twin::{self, TwinLink, TwinRun};
use testkit::sites::rms;

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cache() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("controller-cache")
}

/// The demo's free-then-wall scenario for `duration_s`, as a file both sites read.
fn scenario_file(d: &Path, duration_s: f64) -> PathBuf {
    let mut s = master_site::scenarios::scenario("free-then-wall").unwrap();
    s.duration_s = duration_s;
    let p = d.join("scenario.toml");
    std::fs::write(&p, toml::to_string(&s).unwrap()).unwrap();
    p
}

fn master_args(extra: &[&str]) -> RunArgs {
    let argv = ["master-site", "run"]
        .into_iter()
        .chain(extra.iter().copied());
    match Cli::try_parse_from(argv).unwrap().command {
        Command::Run(a) => *a,
        other => panic!("{other:?}"),
    }
}

fn slave_config(scenario: &Path) -> SlaveConfig {
    let cli =
        slave_site::Cli::try_parse_from(["slave-site", "--scenario", scenario.to_str().unwrap()])
            .unwrap();
    SlaveConfig::from_cli(cli).unwrap()
}

fn kappa1_twin(d: &Path, duration_s: f64, loop_delay: u64) -> TwinRun {
    let scenario = scenario_file(d, duration_s);
    let cache = cache();
    let args = master_args(&[
        "--preset",
        "kappa1",
        "--cache-dir",
        cache.to_str().unwrap(),
        "--scenario",
        scenario.to_str().unwrap(),
        "--rate-limit-n-per-s",
        "1e12",
    ]);
    let link = TwinLink::with_loop_delay(loop_delay).unwrap();
    twin::run(&args, &slave_config(&scenario), link).unwrap()
}

#[test]
fn where_nothing_limits_the_twin_runs_the_simulators_loop() {
    let d = dir("twin-vs-sim");
    let duration_s = 4.0;
    for loop_delay in [1, 4, 11] {
        let run = kappa1_twin(&d, duration_s, loop_delay);
        assert_eq!(run.stopped_by, "duration");
        assert_eq!(run.master.divergence_trips, 0);
        assert_eq!(run.slave_watchdog_trips, 0);
        let k0 = run.engaged_at.expect("the twin engaged");
        let engaged: Vec<_> = run.ticks[k0..]
            .iter()
            .take_while(|t| t.master_mode == MasterMode::Engaged)
            .collect();
        assert!(
            engaged.len() as f64 >= 0.99 * duration_s / 1e-3,
            "{}",
            engaged.len()
        );
        let (sys, layout) = testkit::sites::cached_kappa1(&cache());
        let mut scenario = master_site::scenarios::scenario("free-then-wall").unwrap();
        scenario.duration_s = engaged.len() as f64 * 1e-3;
        let sim = |delay: u64| {
            let setup = SimSetup {
                ts_s: 1e-3,
                delay_cmd_samples: delay as usize,
                delay_meas_samples: 0,
                substeps: 4,
                layout: layout.clone(),
            };
            let mut c = StateSpaceController::new("kappa1", sys.clone());
            simulate(&setup, &scenario, &mut c).unwrap()
        };
        let same = sim(loop_delay);
        let n = engaged.len().min(same.len());
        let scale = rms(same.x_m_m[..n].iter().copied());
        let diff = |x: &[f64]| rms((0..n).map(|i| engaged[i].x_m - x[i])) / scale;
        let err = diff(&same.x_m_m);
        // What one period of loop delay changes: the scale of a timing mistake.
        let one_period = diff(&sim(loop_delay + 1).x_m_m);
        eprintln!(
            "loop delay {loop_delay}: rms(twin − sim)/rms(x_m) = {err:.2e} over {n} ticks; \
             one period more in the twin's place {one_period:.2e}"
        );
        // The same loop, so the same arithmetic: bit for bit (0 measured), far inside what a
        // timing mistake of one period would show.
        assert!(err <= 1e-12, "loop delay {loop_delay}: {err:e}");
        assert!(one_period > 1e-6, "{one_period:e}");
    }
}

/// The position–position PD with k_p = 1500 N/m, k_d = 5 N·s/m at 20 ms each way: unstable
/// (tests/tests/divergence.rs, where the networked run shows the same). The simulator's plain
/// loop, without limits, runs away; the twin's cores catch it as the sites do — the master's
/// divergence detector trips, fades out and disengages, the slave ramps to zero and idles.
#[test]
fn where_the_loop_goes_unstable_the_twin_stops_it_as_the_sites_do() {
    let d = dir("twin-divergence");
    let scenario = scenario_file(&d, 6.0);
    let args = master_args(&[
        "--controller-kind",
        "pd",
        "--pd-kp",
        "1500",
        "--pd-kd",
        "5",
        "--scenario",
        scenario.to_str().unwrap(),
    ]);
    let loop_delay = 41;
    let run = twin::run(
        &args,
        &slave_config(&scenario),
        TwinLink::with_loop_delay(loop_delay).unwrap(),
    )
    .unwrap();
    assert_eq!(run.stopped_by, "divergence");
    assert_eq!(run.master.divergence_trips, 1);
    let last = run.ticks.last().unwrap();
    assert_eq!(last.master_mode, MasterMode::Safe, "{last:?}");
    assert_eq!(
        last.slave_mode,
        teleop_protocol::SlaveMode::Idle,
        "{last:?}"
    );
    assert_eq!(last.f_sa_applied, 0.0, "{last:?}");
    let worst = run
        .ticks
        .iter()
        .map(|t| t.x_m.abs().max(t.x_s.abs()))
        .fold(0.0, f64::max);
    // The detector's workspace bound (m) is what it allows; the runaway loop leaves 1 m.
    assert!(worst < 0.5, "positions reached {worst} m");
    let k0 = run.engaged_at.unwrap();
    let tripped_s = (run.ticks.len() - k0) as f64 * 1e-3;
    // The same law, the simulator's loop, no limits: it leaves ±1 m.
    let mut sc = master_site::scenarios::scenario("free-then-wall").unwrap();
    sc.duration_s = 8.0;
    sc.force_limit_n = None;
    let layout = SignalLayout::positions_only();
    let setup = SimSetup {
        ts_s: 1e-3,
        delay_cmd_samples: loop_delay as usize,
        delay_meas_samples: 0,
        substeps: 4,
        layout,
    };
    let cutoff = master_site::controller::PdGains::default().cutoff_rad_s;
    let mut pd =
        teleop_synth::control::PositionPd::new(1500.0, 5.0, 10.0, 40.0, 1e-3, cutoff).unwrap();
    let sim = simulate(&setup, &sc, &mut pd).unwrap();
    eprintln!(
        "twin: tripped and stopped {tripped_s:.2} s after engaging, positions within {worst:.3} m; \
         the simulator's loop diverged at {:?} s",
        sim.diverged_at_s
    );
    assert!(sim.diverged_at_s.is_some());
}

/// `master-site twin` (`teleop-tools twin`): the verdict, `twin.json` and the plots, exit 3 on
/// a divergence as `demo`; a bad flag is named, exit 2.
#[test]
fn the_twin_command_says_the_verdict_writes_its_files_and_exits_as_demo() {
    let out = dir("twin-cli");
    let exe = env!("CARGO_BIN_EXE_teleop-tools");
    let o = std::process::Command::new(exe)
        .args([
            "twin",
            "--controller-kind",
            "pd",
            "--pd-kp",
            "1500",
            "--pd-kd",
            "5",
        ])
        .args(["--link-delay-ms", "20", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        text.contains("DIVERGED") && text.contains("41 periods"),
        "{text}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("twin.json")).unwrap()).unwrap();
    assert_eq!(summary["diverged"], true, "{summary}");
    assert_eq!(summary["stopped_by"], "divergence", "{summary}");
    for f in [
        "twin_positions.png",
        "twin_positions.svg",
        "twin_forces.png",
        "twin_forces.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let o = std::process::Command::new(exe)
        .args(["twin", "--link-delay-ms", "-1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--link-delay-ms"));
}

/// The network's stored energy after each period of a twin run, recomputed from its trace with
/// `teleop_site::tdpa`'s definition (work f·Δx per period, the master's in slave-equivalent
/// units): its lowest value.
fn lowest_network_energy_j(run: &TwinRun) -> f64 {
    let scale_m = 1.0 / (run.n_f * run.n_p);
    let (mut net, mut lowest) = (0.0_f64, f64::INFINITY);
    for w in run.ticks.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        net -= scale_m * b.f_ma * (b.x_m - a.x_m) + b.f_sa_applied * (b.x_s - a.x_s);
        lowest = lowest.min(net);
    }
    lowest
}

/// Time-domain passivity offline (issue 14): on the floating soft1 devices at 30 ms each way
/// the PD diverges and is stopped, and its network put out energy nobody put in; the same PD
/// with both sites' passivity observers and controllers holds for the whole scenario, and its
/// network's energy never goes below zero.
#[test]
fn time_domain_passivity_holds_the_pd_that_diverges_at_30_ms() {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../synth/scenarios/soft1-free-then-wall.toml")
        .canonicalize()
        .unwrap();
    let twin_of = |kind: &str| {
        let args = master_args(&[
            "--controller-kind",
            kind,
            "--scenario",
            scenario.to_str().unwrap(),
        ]);
        twin::run(
            &args,
            &slave_config(&scenario),
            TwinLink::with_loop_delay(61).unwrap(),
        )
        .unwrap()
    };
    let pd = twin_of("pd");
    assert_eq!(pd.stopped_by, "divergence");
    let pd_lowest = lowest_network_energy_j(&pd);
    assert!(
        pd_lowest < 0.0,
        "the PD diverged on a passive network? {pd_lowest}"
    );
    let tdpa = twin_of("tdpa");
    assert_eq!(tdpa.stopped_by, "duration");
    assert_eq!(tdpa.master.divergence_trips, 0);
    let lowest = lowest_network_energy_j(&tdpa);
    // Rounding only: the energies are of order 1e-4 J.
    assert!(lowest >= -1e-12, "TDPA's network put out {lowest} J");
    let k0 = tdpa.engaged_at.unwrap();
    let engaged = &tdpa.ticks[k0..];
    let tracking = rms(engaged.iter().map(|t| t.x_m - tdpa.n_p * t.x_s));
    eprintln!(
        "twin at 30 ms: PD diverged (network energy down to {pd_lowest:.4} J); TDPA held, \
         network energy ≥ {lowest:.2e} J, tracking rms {:.2} mm",
        tracking * 1e3
    );
}
