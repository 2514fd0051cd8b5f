//! Helpers of the device-link scenarios (`device_link.rs`, `master_device_link.rs`): the demo
//! run into a directory, its success with the stderr when it failed, and the report's tracking.

use std::path::Path;
use std::process::{Command, Output};

use super::{json, master_bin};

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
