//! Helpers of the device scenarios (`device_link.rs`, `master_device_link.rs`,
//! `ros2_robot.rs`): the demo run into a directory, its success with the stderr when it failed,
//! the report's tracking, and the slave's way to safe mode when its device died.

use std::path::Path;
use std::process::{Command, Output};

use teleop_protocol::{FaultCode, SlaveMode};

use super::{json, master_bin, slave_data};

/// `master-site demo --quiet --duration-s SECS --out OUT EXTRA…`; its exit status is the
/// caller's to judge.
pub fn demo(out: &Path, secs: &str, extra: &[&str]) -> Output {
    Command::new(master_bin())
        .args(["demo", "--quiet", "--duration-s", secs, "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Fails with the demo's stderr unless it exited 0.
pub fn assert_succeeded(o: &Output) {
    assert!(
        o.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `position_tracking_rms_m` of the demo's `report.json` in `out`, m.
pub fn tracking_m(out: &Path) -> f64 {
    let r = json(&out.join("report.json"));
    r["position_tracking_rms_m"].as_f64().unwrap()
}

/// Runs the simulated device's demo of `secs` s with `extra` into `sim` and checks that the
/// demo in `out`, through `what`, tracked within ±25 % of it (the device processes integrate on
/// their own clocks, and a reading a tick uses is up to a period older; a broken link leaves
/// the slave still, or unstable, and the tracking error the size of the master's motion).
/// Returns both, m.
pub fn assert_tracks_as_simulated(
    out: &Path,
    sim: &Path,
    secs: &str,
    extra: &[&str],
    what: &str,
) -> (f64, f64) {
    assert_succeeded(&demo(sim, secs, extra));
    let (t_dev, t_sim) = (tracking_m(out), tracking_m(sim));
    println!("tracking rms: {what} {t_dev:.5} m, simulated {t_sim:.5} m");
    assert!(
        (0.8..=1.25).contains(&(t_dev / t_sim)),
        "tracking {t_dev} m through {what} against {t_sim} m simulated"
    );
    (t_dev, t_sim)
}

/// The slave of the demo in `out`, whose device died while engaged: its first device fault
/// after it engaged came within the device timeout (20 ms) plus two periods of the last tick
/// that used a new reading (the position changed), and the force then ramped to zero within
/// the ramp (20 ms) and a period, never rising. Returns that gap, ms.
pub fn assert_safe_after_the_device_died(out: &Path) -> f64 {
    let s = slave_data(out, "slave.mcap").expect("the slave's recording");
    let states: Vec<_> = s.states.iter().map(|l| l.msg).collect();
    // Before its device's first reading the slave is safe with a device fault too.
    let engaged = states
        .iter()
        .position(|st| st.mode == SlaveMode::Engaged)
        .expect("the slave engaged on its device");
    let safe = engaged
        + states[engaged..]
            .iter()
            .position(|st| st.mode == SlaveMode::Safe && st.fault == FaultCode::Device)
            .expect("a device fault after the device died");
    let last_new = (1..safe)
        .rev()
        .find(|&i| states[i].x_s != states[i - 1].x_s)
        .expect("the slave moved before");
    let gap_ms = (states[safe].slave_time_ns - states[last_new].slave_time_ns) as f64 / 1e6;
    assert!(
        gap_ms <= 20.0 + 2.0 + 1.0,
        "safe mode {gap_ms} ms after the last reading"
    );
    let f = |i: usize| states[i].f_sa_applied.as_slice()[0].abs();
    let zero_at = (safe..states.len())
        .find(|&i| f(i) == 0.0)
        .expect("the force reaches 0");
    let ramp_ms = (states[zero_at].slave_time_ns - states[safe].slave_time_ns) as f64 / 1e6;
    assert!(ramp_ms <= 21.0, "ramp took {ramp_ms} ms");
    assert!(
        (safe..zero_at).all(|i| f(i + 1) <= f(i) + 1e-12),
        "the ramp rose"
    );
    gap_ms
}
