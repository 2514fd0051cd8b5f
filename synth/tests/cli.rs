//! The `teleop-synth` binary as a user runs it: JSON outputs checked against the reference
//! fixtures, bad input giving exit status 2 and a message naming the cause.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

use common::{fixtures, reference_dir, rel, vector};
use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teleop-synth"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run teleop-synth")
}

fn json_of(args: &[&str]) -> Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("teleop-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn fixture_path(sub: &str, name: &str) -> String {
    reference_dir()
        .join(sub)
        .join(name)
        .to_string_lossy()
        .into_owned()
}

#[test]
fn hinfnorm_json_matches_slicot() {
    for (name, fx) in fixtures("hinfnorm") {
        let out = json_of(&[
            "hinfnorm",
            "--system",
            &fixture_path("hinfnorm", &name),
            "--json",
        ]);
        let got = out["hinf_norm"].as_f64().unwrap();
        let want = fx["hinf_norm"].as_f64().unwrap();
        assert!(rel(got, want) < 1e-6, "{name}: {got} vs {want}");
        assert!(out["peak_frequency_rad_s"].is_number(), "{name}");
    }
}

#[test]
fn balred_json_matches_slicot_hsv() {
    for (name, fx) in fixtures("balred") {
        let order = fx["order"].as_u64().unwrap().to_string();
        let out = json_of(&[
            "balred",
            "--system",
            &fixture_path("balred", &name),
            "--order",
            &order,
            "--json",
        ]);
        let got = vector(&out["hankel_singular_values"]);
        let want = vector(&fx["hankel_singular_values"]);
        assert_eq!(got.len(), want.len(), "{name}");
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() <= 1e-6 * want[0], "{name}: {g} vs {w}");
        }
        let n = out["system"]["a"].as_array().unwrap().len();
        assert!(
            n <= fx["order"].as_u64().unwrap() as usize,
            "{name}: order {n}"
        );
    }
}

#[test]
fn pade_json_matches_python_control() {
    for (name, fx) in fixtures("pade") {
        let t = fx["delay_s"].as_f64().unwrap().to_string();
        let n = fx["order"].as_u64().unwrap().to_string();
        let out = json_of(&["pade", "--delay-s", &t, "--order", &n, "--json"]);
        for key in ["num", "den"] {
            let (g, w) = (vector(&out[key]), vector(&fx[key]));
            assert_eq!(g.len(), w.len(), "{name} {key}");
            for (a, b) in g.iter().zip(&w) {
                assert!(
                    (a - b).abs() <= 1e-10 * b.abs().max(1e-300),
                    "{name} {key}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn c2d_json_carries_ts_and_matches_through_the_frequency_response() {
    use teleop_synth::io::system_file::{system_from_json, SystemFile};
    use teleop_synth::norms::freqresp::freqresp;
    for (name, fx) in fixtures("c2d") {
        let ts = fx["ts"].as_f64().unwrap();
        let mut args = vec![
            "c2d".to_string(),
            "--system".into(),
            fixture_path("c2d", &name),
            "--ts".into(),
            ts.to_string(),
            "--json".into(),
        ];
        if let Some(w) = fx["prewarp_rad_s"].as_f64() {
            args.extend(["--prewarp".into(), w.to_string()]);
        }
        let out = json_of(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(out["system"]["ts"].as_f64(), Some(ts), "{name}");
        let SystemFile::Discrete(ours) = system_from_json(&out["system"]).unwrap() else {
            panic!("{name}: not discrete")
        };
        let mut theirs_json = fx["discrete"].clone();
        theirs_json["ts"] = ts.into();
        let SystemFile::Discrete(theirs) = system_from_json(&theirs_json).unwrap() else {
            panic!()
        };
        for k in 1..=20 {
            let w = (std::f64::consts::PI / ts) * (k as f64 / 21.0);
            let (a, b) = (freqresp(&ours, w).unwrap(), freqresp(&theirs, w).unwrap());
            assert!(
                (&a - &b).norm() <= 1e-9 * b.norm().max(1e-12),
                "{name} at {w}"
            );
        }
    }
}

#[test]
fn design_presets_match_the_reference_beta_and_write_a_loadable_file() {
    let table = common::load(&reference_dir().join("paper/table.json"));
    for k in 1..=5 {
        let preset = format!("kappa{k}");
        let file = tmp(&format!("{preset}.toml"));
        let out = json_of(&[
            "design",
            "--preset",
            &preset,
            "-o",
            file.to_str().unwrap(),
            "--json",
        ]);
        let beta = out["beta"].as_f64().unwrap();
        let want = table["table"][&preset]["beta_opt"].as_f64().unwrap();
        assert!(rel(beta, want) < 5e-3, "{preset}: β {beta} vs {want}");
        let gamma = out["gamma"].as_f64().unwrap();
        assert!(gamma <= 1.0 + 1e-6, "{preset}: delivered γ {gamma}");
        assert!(out["controller"]["a"].is_array() && out["controller"]["d"].is_array());
        let cf = teleop_protocol::controller_file::ControllerFile::load(&file).unwrap();
        assert_eq!(cf.inputs, ["x_m", "x_s"]);
        assert_eq!(cf.outputs, ["f_ma", "f_sa"]);
        assert_eq!((cf.n_p, cf.n_f, cf.ts_s), (10.0, 40.0, 1e-3));
        assert_eq!(
            cf.provenance.source,
            preset.replace("kappa", "preset:kappa")
        );
        let (c, d) = teleop_synth::design::controllers(&cf).unwrap();
        assert_eq!(
            c.nstates(),
            out["controller_order"].as_u64().unwrap() as usize
        );
        assert_eq!(d.ts_s(), 1e-3);
    }
}

#[test]
fn hinfsyn_json_reports_gamma_and_time() {
    let (name, fx) = fixtures("hinfsyn").into_iter().next().unwrap();
    let nmeas = fx["nmeas"].as_u64().unwrap().to_string();
    let ncon = fx["ncon"].as_u64().unwrap().to_string();
    let out = json_of(&[
        "hinfsyn",
        "--plant",
        &fixture_path("hinfsyn", &name),
        "--nmeas",
        &nmeas,
        "--ncon",
        &ncon,
        "--json",
    ]);
    let g = out["gamma"].as_f64().unwrap();
    assert!(
        rel(g, fx["gamma_opt"].as_f64().unwrap()) < 1e-4,
        "{name}: {g}"
    );
    assert!(out["solve_seconds"].as_f64().unwrap() > 0.0);
    assert!(out["controller"]["a"].is_array());
}

fn expect_exit_2(args: &[&str], needle: &str) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
}

#[test]
fn bad_input_exits_2_naming_the_cause() {
    let bad_shape = tmp("bad_shape.json");
    std::fs::write(
        &bad_shape,
        r#"{"a": [[1, 2]], "b": [[1]], "c": [[1]], "d": [[0]]}"#,
    )
    .unwrap();
    expect_exit_2(
        &["hinfnorm", "--system", bad_shape.to_str().unwrap()],
        "\"a\" must be 1×1",
    );
    let no_d = tmp("no_d.json");
    std::fs::write(&no_d, r#"{"a": [[-1]], "b": [[1]], "c": [[1]]}"#).unwrap();
    expect_exit_2(
        &["balred", "--system", no_d.to_str().unwrap(), "--order", "1"],
        "missing field \"d\"",
    );
    expect_exit_2(
        &["hinfnorm", "--system", "/nonexistent/sys.json"],
        "cannot read",
    );
    let unstable = tmp("unstable.json");
    std::fs::write(
        &unstable,
        r#"{"a": [[1]], "b": [[1]], "c": [[1]], "d": [[0]]}"#,
    )
    .unwrap();
    expect_exit_2(
        &["hinfnorm", "--system", unstable.to_str().unwrap()],
        "unstable",
    );
    expect_exit_2(&["pade", "--delay-s", "-1", "--order", "2"], "delay");
    expect_exit_2(
        &["c2d", "--system", unstable.to_str().unwrap(), "--ts", "0"],
        "sample time",
    );
    expect_exit_2(&["design", "--preset", "kappa9"], "kappa9");
    let bad_cfg = tmp("bad_plant.toml");
    let text = teleop_synth::plant::preset_toml("kappa1")
        .unwrap()
        .replace("mass_kg = 0.8", "mass_kg = -0.8");
    std::fs::write(&bad_cfg, text).unwrap();
    expect_exit_2(
        &["design", "--config", bad_cfg.to_str().unwrap()],
        "master.mass_kg",
    );
    // clap's own usage errors use status 2 as well.
    expect_exit_2(
        &["design", "--preset", "kappa1", "--delay-ms", "20"],
        "--pade-order",
    );
    for bad in ["1", "-0.1", "NaN", "half"] {
        expect_exit_2(
            &["design", "--preset", "kappa1", "--back-off", bad],
            "--back-off",
        );
    }
}

#[test]
fn design_for_a_delay_variation_reports_its_small_gain_test_or_says_why_not() {
    let k5 = [
        "design",
        "--preset",
        "kappa5",
        "--delay-ms",
        "20",
        "--pade-order",
        "2",
    ];
    let fixed = json_of(&[&k5[..], &["--json"]].concat());
    let varied = json_of(&[&k5[..], &["--delay-variation-ms", "2", "--json"]].concat());
    assert!(fixed["variation_gain"].is_null());
    let g = varied["variation_gain"].as_f64().unwrap();
    assert!(g > 0.0 && g < 1.0, "{g}");
    assert!(varied["beta"].as_f64().unwrap() < fixed["beta"].as_f64().unwrap());
    for bad in ["0", "-1", "NaN"] {
        expect_exit_2(
            &[&k5[..], &["--delay-variation-ms", bad]].concat(),
            "--delay-variation-ms",
        );
    }
    // κ₅ at 20 ms has no design that passes the test for ±5 ms.
    expect_exit_2(
        &[&k5[..], &["--delay-variation-ms", "5"]].concat(),
        "delay variation of ±5 ms",
    );
}

#[test]
fn a_reader_that_goes_away_is_not_a_crash() {
    // `teleop-synth design … | head -1`: the pipe closes early; the output must then end the
    // program quietly (status 0), not in a panic.
    use std::process::Stdio;
    let mut child = bin()
        .args(["design", "--preset", "kappa1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Closed before the program has written anything (the design takes milliseconds), so
    // its first write already meets a closed pipe.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
    assert_eq!(out.status.code(), Some(0), "stderr: {err}");
}

/// κ₁ on the stiff devices is delay-independent (Section II, remark 1): jitter of every
/// amplitude of the grid leaves it stable.
fn check_delay_variation(v: &serde_json::Value) {
    assert_eq!(v["delay_samples"], 0, "{v}");
    assert_eq!(
        v["tolerated_jitter_ms"].as_f64(),
        teleop_synth::sim::jitter::JITTER_GRID_MS.last().copied(),
        "{v}"
    );
}

#[test]
fn simulate_and_analyze_write_their_outputs() {
    let file = tmp("k1-sim.toml");
    json_of(&[
        "design",
        "--preset",
        "kappa1",
        "-o",
        file.to_str().unwrap(),
        "--json",
    ]);
    let sim_dir = tmp("sim");
    let s = json_of(&[
        "simulate",
        "--controller",
        file.to_str().unwrap(),
        "--delay-ms",
        "20",
        "--out",
        sim_dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(s["steps"], 5000);
    assert_eq!(s["delay_samples"], 20);
    assert!(s["diverged_at_s"].is_null(), "{s}");
    // The built-in scenario pushes the slave into the wall: a force scale is measured.
    let scale = s["force_scale_achieved"]
        .as_f64()
        .expect("contact happened");
    assert!(scale > 0.0, "master pushes back against the wall: {scale}");
    for f in [
        "trace.csv",
        "positions.png",
        "positions.svg",
        "forces.png",
        "forces.svg",
        "summary.json",
    ] {
        assert!(sim_dir.join(f).is_file(), "{f}");
    }
    let an_dir = tmp("an");
    let a = json_of(&[
        "analyze",
        "--controller",
        file.to_str().unwrap(),
        "--out",
        an_dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(a.is_object(), "{a}");
    check_delay_variation(&a["delay_variation"]);
    for f in [
        "delay_variation.json",
        "bode.csv",
        "bode_force.png",
        "bode_position.svg",
        "stiffness_sweep.json",
        "delay_sweep.png",
        "summary.json",
    ] {
        assert!(an_dir.join(f).is_file(), "{f}");
    }
    expect_exit_2(
        &["simulate", "--controller", "/nonexistent.toml"],
        "nonexistent",
    );
    let bad_scn = tmp("bad_scenario.toml");
    std::fs::write(&bad_scn, "duration_s = -1.0\n[operator]\nmode = \"force\"\nforce = [[0.0, 1.0]]\n[environment]\nkind = \"free\"\n").unwrap();
    expect_exit_2(
        &[
            "simulate",
            "--controller",
            file.to_str().unwrap(),
            "--scenario",
            bad_scn.to_str().unwrap(),
        ],
        "duration_s",
    );
}
