//! Helpers for tests that run the sites (`master-site`, `slave-site`) as processes: the demo
//! scenario file, the files of one site run, and the timing a run had, for the simulator
//! (feature `sites`: it needs master-site's report readers and synth's simulator).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use teleop_synth::sim::{TickPattern, Trace};
use teleop_tools::report::MasterData;

/// Writes the demo's free-then-wall scenario with `duration_s` to `dir/scenario.toml`.
pub fn scenario_file(dir: &Path, duration_s: f64) -> PathBuf {
    let mut s = master_site::scenarios::scenario("free-then-wall").unwrap();
    s.duration_s = duration_s;
    let p = dir.join("scenario.toml");
    std::fs::write(&p, toml::to_string(&s).unwrap()).unwrap();
    p
}

/// Starts the site `cmd` (its session and endpoints already given) with `dir/scenario.toml`,
/// recording to `dir/<stem>.mcap` and summarizing to `dir/<stem>.json`, then `extra`; its
/// stdout dropped, its stderr passed through.
pub fn spawn_site(mut cmd: Command, dir: &Path, stem: &str, extra: &[&str]) -> Child {
    cmd.args(["--scenario", dir.join("scenario.toml").to_str().unwrap()])
        .args([
            "--record",
            dir.join(format!("{stem}.mcap")).to_str().unwrap(),
        ])
        .args([
            "--summary",
            dir.join(format!("{stem}.json")).to_str().unwrap(),
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

/// The run's timing from sim step 0 (= master seq `k0`) over `span` steps, all from the
/// master's recording (both sites' clocks are this host's):
/// - where the master ticked (its tick sequence numbers are grid indices + 1);
/// - the command the slave applied in each period: each slave state, stamped with its
///   tick's deadline, names the command it applied from then on; a period with no state (the
///   slave skipped it) holds the last command, as the slave's actuator did;
/// - the age of the state the master used at each tick, in periods.
///
/// Sim step i starts at the master's grid deadline of seq k0 + i: the earliest wake less its
/// grid offset (a wake is never before its deadline).
pub fn tick_pattern(m: &MasterData, k0: u64, span: usize) -> TickPattern {
    const TS_NS: f64 = 1e6;
    let engaged: Vec<_> = m
        .ticks
        .iter()
        .filter(|t| t.msg.mode == teleop_protocol::MasterMode::Engaged && t.msg.seq >= k0)
        .collect();
    let origin_ns = engaged
        .iter()
        .map(|t| t.msg.master_time_ns as f64 - (t.msg.seq - k0) as f64 * TS_NS)
        .fold(f64::INFINITY, f64::min);
    let step_of = |ns: u64| ((ns as f64 - origin_ns) / TS_NS).round() as i64;
    let mut ran = vec![false; span];
    let mut meas = vec![0usize; span];
    for t in &engaged {
        let i = (t.msg.seq - k0) as usize;
        if i < span {
            ran[i] = true;
            if let Some(s) = t.msg.slave_state {
                meas[i] = usize::try_from(i as i64 - step_of(s.slave_time_ns)).unwrap_or(0);
            }
        }
    }
    // The sim index of the command applied from each step on (None: not yet known).
    let mut applied: Vec<Option<i64>> = vec![None; span];
    for s in &m.states {
        let j = step_of(s.msg.slave_time_ns);
        if let Ok(j) = usize::try_from(j) {
            if j < span {
                applied[j] = Some(s.msg.applied_cmd_seq as i64 - k0 as i64);
            }
        }
    }
    let mut last = applied.iter().flatten().next().copied().unwrap_or(0);
    let cmd_delay_samples = applied
        .iter()
        .enumerate()
        .map(|(j, a)| {
            last = a.unwrap_or(last);
            usize::try_from(j as i64 - last).unwrap_or(0)
        })
        .collect();
    TickPattern {
        ran,
        cmd_delay_samples,
        meas_delay_samples: meas,
        catch_up: true,
    }
}

/// The slave position of an observed simulation as its master saw it: at each step, the
/// measurement `pattern.meas_delay_samples` old (what a networked master records and the
/// report's tracking error uses).
pub fn x_s_as_seen(trace: &Trace, pattern: &TickPattern) -> Vec<f64> {
    (0..trace.len())
        .map(|i| {
            let age = pattern.meas_delay_samples.get(i).copied().unwrap_or(0);
            trace.x_s_m[i.saturating_sub(age)]
        })
        .collect()
}

/// The delay-free kappa1 the sites design at 1 ms, loaded from `cache` (a run with
/// `--preset kappa1 --cache-dir cache` filled it), as the simulator takes it: the discrete
/// controller and its signal layout.
pub fn cached_kappa1(cache: &Path) -> (teleop_synth::DSs, teleop_synth::sim::SignalLayout) {
    let req = master_site::design_source::DesignRequest {
        preset: "kappa1".into(),
        ts_s: 1e-3,
        delay_s: 0.0,
        pade_order: 2,
        delay_variation_s: 0.0,
        back_off: None,
    };
    let path = master_site::design_source::cache_path(cache, &req).unwrap();
    let file = teleop_protocol::ControllerFile::load(path).unwrap();
    let (sys, _) = master_site::controller::discrete_system(&file, 1e-3).unwrap();
    let layout = teleop_synth::sim::SignalLayout::from_names(&file.inputs, &file.outputs).unwrap();
    (sys, layout)
}

/// Root mean square of `v` (NaN when empty).
pub fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0.0);
    for x in v {
        s += x * x;
        n += 1.0;
    }
    (s / n).sqrt()
}
