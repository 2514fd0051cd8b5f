//! `master-site demo --compare` (issue 14): the paper's story over one emulated link — real
//! sites, real linkem at 30 ms each way, the soft1 devices. The delay-free H∞ design is caught
//! by the divergence detector (the slave disengaged to idle, the run's exit status 3 recorded)
//! and the comparison goes on; the design for the delay with Padé holds; the PD with
//! time-domain passivity holds, and the network's energy — recomputed from the two
//! recordings by `tests/python/net_energy.py` with the `mcap` and `mcap-ros2-support`
//! readers — never goes below zero in its run; every run keeps its own files; the table,
//! compare.json and the overlay plots are written.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use testkit::procs::retry_if_host_stole;
use testkit::python;

/// The network's energy of one run from its recordings, by the independent script; `None`
/// without a Python with the mcap readers (outside CI).
fn net_energy(run: &serde_json::Value) -> Option<serde_json::Value> {
    let python = python::mcap_python()?;
    let dir = PathBuf::from(run["dir"].as_str().unwrap());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/net_energy.py");
    let o = Command::new(python)
        .arg(script)
        .arg(dir.join("master.mcap"))
        .arg(dir.join("slave.mcap"))
        .arg("--n-p")
        .arg(run["n_p"].to_string())
        .arg("--n-f")
        .arg(run["n_f"].to_string())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "net_energy.py on {}: {}",
        run["name"],
        String::from_utf8_lossy(&o.stderr)
    );
    Some(serde_json::from_slice(&o.stdout).unwrap())
}

/// What TDPA guarantees, from the recordings: the network's energy stays ≥ 0 in its run
/// (to 1e-9 J of rounding: its energies are of order 1e-4 J); a run that diverged drew its
/// energy from the network (below zero: so the check can fail). The project's own
/// recomputation in compare.json agrees with the script's.
fn check_energy(c: &serde_json::Value) {
    let tdpa = run(c, "tdpa");
    assert!(
        tdpa["energy"]["dissipated_j"].as_f64().unwrap() > 0.0,
        "TDPA's controllers never acted at 30 ms: {tdpa}"
    );
    for r in c["runs"].as_array().unwrap() {
        let Some(e) = net_energy(r) else { return };
        let min = e["min_net_j"].as_f64().unwrap();
        let ours = r["energy"]["min_net_j"].as_f64().unwrap();
        assert!(
            (min - ours).abs() <= 1e-12,
            "{}: {e} against {r}",
            r["name"]
        );
        if r["name"] == "tdpa" {
            assert!(min >= -1e-9, "TDPA's network put out energy: {e}");
        }
        if r["verdict"] == "diverged" {
            assert!(
                min < 0.0,
                "{} diverged on a passive network? {e}",
                r["name"]
            );
        }
    }
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d); // a previous run's files, if any
    d
}

/// Runs the comparison into `out`; returns compare.json and stdout.
fn compare(out: &Path) -> (serde_json::Value, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_teleop-tools"))
        .args(["demo", "--compare", "--duration-s", "5", "--quiet", "--out"])
        .arg(out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "the comparison failed: {stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let json = std::fs::read_to_string(out.join("compare.json")).unwrap();
    (serde_json::from_str(&json).unwrap(), stdout)
}

fn run<'a>(c: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    c["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("no run {name}: {c}"))
}

/// The verdicts (in order) of one comparison, after checking what every comparison must hold.
fn verdicts(out: &Path) -> Vec<String> {
    let (c, stdout) = compare(out);
    assert_eq!(c["delay_ms"], 30.0, "{c}");
    let free = run(&c, "hinf-delay-free");
    assert_eq!(free["verdict"], "diverged", "{free}");
    assert_eq!(free["exit_status"], 3, "{free}");
    assert_eq!(free["slave_final_mode"], "idle", "{free}");
    assert!(
        free["stopped_by"]
            .as_str()
            .unwrap()
            .contains("divergence detector"),
        "{free}"
    );
    let pade = run(&c, "hinf-pade");
    assert_eq!(pade["verdict"], "stable", "{pade}");
    assert_eq!(pade["exit_status"], 0, "{pade}");
    assert!(pade["engaged_s"].as_f64().unwrap() > 4.5, "{pade}");
    let tdpa = run(&c, "tdpa");
    assert_eq!(tdpa["verdict"], "stable", "{tdpa}");
    assert!(tdpa["engaged_s"].as_f64().unwrap() > 4.5, "{tdpa}");
    check_energy(&c);
    for r in c["runs"].as_array().unwrap() {
        let dir = PathBuf::from(r["dir"].as_str().unwrap());
        for f in [
            "master.mcap",
            "slave.mcap",
            "report.json",
            "run-summaries.json",
        ] {
            assert!(dir.join(f).is_file(), "{}: no {f}", r["name"]);
        }
    }
    for stem in [
        "compare_x_m",
        "compare_x_s",
        "compare_f_ma",
        "compare_f_e",
        "compare_energy",
    ] {
        for ext in ["png", "svg"] {
            assert!(out.join(format!("{stem}.{ext}")).is_file(), "{stem}.{ext}");
        }
    }
    assert!(
        stdout.contains("| H∞ designed without delay | diverged |"),
        "{stdout}"
    );
    c["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| format!("{}: {}", r["name"], r["verdict"]))
        .collect()
}

#[test]
fn the_delay_free_design_is_caught_and_the_pade_design_and_tdpa_hold_over_one_link() {
    retry_if_host_stole("compare", |_| {
        verdicts(&out_dir("compare"));
    });
}

/// The same verdicts three times (issue 14 §3): `cargo test --release -p teleop-tools --test
/// compare -- --ignored` (a minute of runs).
#[test]
#[ignore = "three whole comparisons: a minute"]
fn the_comparison_gives_the_same_verdicts_three_times() {
    let first = verdicts(&out_dir("compare-repeat-0"));
    for i in 1..3 {
        assert_eq!(verdicts(&out_dir(&format!("compare-repeat-{i}"))), first);
    }
}
