//! Helpers for tests that run the sites (`master-site`, `slave-site`) as processes: the
//! demo scenario file and the files of one site run. For test crates that depend on
//! master-site; included by path, e.g. from `<crate>/tests/common/mod.rs`:
//!
//! ```ignore
//! #[path = "../../../testkit/sites.rs"]
//! mod sites;
//! ```

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// Writes the demo's free-then-wall scenario with `duration_s` to `dir/scenario.toml`.
pub fn scenario_file(dir: &Path, duration_s: f64) -> PathBuf {
    let mut s = master_site::demo::scenario("free-then-wall").unwrap();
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
