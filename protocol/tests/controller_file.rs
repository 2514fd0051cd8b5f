//! Controller file: round trip, hash, and validation errors that name the field.

// Helpers outside #[test] functions unwrap and panic too: that is a failed test (clippy.toml).
#![allow(clippy::unwrap_used, clippy::panic)]

use teleop_protocol::controller_file::{FORMAT_VERSION, MAX_AXES};
use teleop_protocol::*;

fn matrix(rows: usize, cols: usize, seed: f64) -> Vec<Vec<f64>> {
    (0..rows)
        .map(|i| {
            (0..cols)
                .map(|j| seed + (i * cols + j) as f64 * 0.37 - 1.1e-7)
                .collect()
        })
        .collect()
}

fn system(n: usize, m: usize, p: usize, seed: f64) -> StateSpaceMatrices {
    StateSpaceMatrices {
        a: matrix(n, n, seed),
        b: matrix(n, m, seed + 1.0),
        c: matrix(p, n, seed + 2.0),
        d: matrix(p, m, seed + 3.0),
    }
}

fn sample() -> ControllerFile {
    let mut f = ControllerFile {
        format_version: FORMAT_VERSION,
        content_hash: String::new(),
        ts_s: 0.001,
        gamma: 1.83,
        beta: 0.32,
        design_delay_s: 0.0,
        pade_order: 0,
        n_p: 10.0,
        n_f: 40.0,
        axes: 1,
        inputs: vec!["x_m".into(), "x_s".into()],
        outputs: vec!["f_ma".into(), "f_sa".into()],
        provenance: Provenance {
            source: "preset:kappa1".into(),
            tool_version: "teleop-synth 0.1.0".into(),
            created_unix_s: 1_700_000_000,
        },
        continuous: system(12, 2, 2, -3.5),
        discrete: system(12, 2, 2, 0.25),
    };
    f.seal().unwrap();
    f
}

/// A change to a controller file.
type Change = Box<dyn Fn(&mut ControllerFile)>;

fn field_of(err: ProtocolError) -> String {
    match err {
        ProtocolError::ControllerFile { field, .. } => field,
        other => panic!("expected a field error, got {other}"),
    }
}

#[test]
fn save_and_load_round_trip() {
    let f = sample();
    let dir = std::env::temp_dir().join(format!("teleop-cf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("k.toml");
    f.save(&path).unwrap();
    let back = ControllerFile::load(&path).unwrap();
    assert_eq!(back, f);
    // Bit-exact floats through TOML.
    assert_eq!(
        back.continuous.a[3][4].to_bits(),
        f.continuous.a[3][4].to_bits()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn extreme_floats_round_trip_bit_exactly() {
    let mut f = sample();
    f.discrete.d = vec![vec![1e-300, -0.0], vec![f64::MAX, f64::MIN_POSITIVE / 2.0]];
    f.continuous.d = vec![vec![0.1 + 0.2, -1.0 / 3.0], vec![1e300, 5e-324]];
    f.seal().unwrap();
    let back = ControllerFile::from_toml_str(&f.to_toml_string().unwrap()).unwrap();
    for (x, y) in back
        .discrete
        .d
        .iter()
        .flatten()
        .zip(f.discrete.d.iter().flatten())
    {
        assert_eq!(x.to_bits(), y.to_bits());
    }
    assert_eq!(back, f);
}

#[test]
fn toml_layout() {
    let text = sample().to_toml_string().unwrap();
    for key in [
        "format_version = 1",
        "ts_s = 0.001",
        "[provenance]",
        "[continuous]",
        "[discrete]",
    ] {
        assert!(text.contains(key), "{key} missing in\n{text}");
    }
    assert!(text.contains("source = \"preset:kappa1\""));
}

#[test]
fn hash_is_stable_and_covers_every_field() {
    let f = sample();
    assert_eq!(f.content_hash.len(), 64);
    assert_eq!(f.compute_hash(), f.content_hash);
    let changes: Vec<Change> = vec![
        Box::new(|f| f.ts_s = 0.002),
        Box::new(|f| f.gamma += 1e-12),
        Box::new(|f| f.beta = 0.33),
        Box::new(|f| f.n_p = 11.0),
        Box::new(|f| f.n_f = 41.0),
        Box::new(|f| f.axes = 2),
        Box::new(|f| f.inputs.swap(0, 1)),
        Box::new(|f| f.outputs[1] = "f_sb".into()),
        Box::new(|f| f.provenance.source = "config:a.toml".into()),
        Box::new(|f| f.provenance.tool_version = "x".into()),
        Box::new(|f| f.provenance.created_unix_s += 1),
        Box::new(|f| f.continuous.a[0][0] = -f.continuous.a[0][0]),
        Box::new(|f| f.discrete.d[1][1] = f64::from_bits(f.discrete.d[1][1].to_bits() ^ 1)),
        Box::new(|f| {
            f.design_delay_s = 0.05;
            f.pade_order = 2;
        }),
    ];
    let mut seen = std::collections::HashSet::new();
    seen.insert(f.content_hash.clone());
    for change in changes {
        let mut g = f.clone();
        change(&mut g);
        let h = g.compute_hash();
        assert!(seen.insert(h), "a change left the hash unchanged");
    }
}

#[test]
fn tampered_file_is_rejected() {
    let text = sample().to_toml_string().unwrap();
    let tampered = text.replacen("gamma = 1.83", "gamma = 1.5", 1);
    assert_ne!(tampered, text);
    let err = ControllerFile::from_toml_str(&tampered).unwrap_err();
    assert!(matches!(err, ProtocolError::HashMismatch { .. }), "{err}");
    let mut unsealed = sample();
    unsealed.beta = 0.5;
    assert!(matches!(
        unsealed.save("/nonexistent/x.toml"),
        Err(ProtocolError::HashMismatch { .. })
    ));
}

#[test]
fn wrong_shapes_name_the_field() {
    let mut f = sample();
    f.discrete.b = matrix(12, 3, 0.0);
    let err = f.validate().unwrap_err();
    assert_eq!(
        err.to_string(),
        "controller file: discrete.b: expected 12×2, got 12×3"
    );

    let mut f = sample();
    f.continuous.a[5].pop();
    assert!(f
        .validate()
        .unwrap_err()
        .to_string()
        .contains("continuous.a: row 5 has 11 entries"));

    let mut f = sample();
    f.continuous.c = matrix(3, 12, 0.0);
    assert_eq!(field_of(f.validate().unwrap_err()), "continuous.c");

    let mut f = sample();
    f.discrete.d = matrix(2, 1, 0.0);
    assert_eq!(field_of(f.validate().unwrap_err()), "discrete.d");

    let mut f = sample();
    f.inputs.push("f_e".into());
    assert_eq!(field_of(f.validate().unwrap_err()), "continuous.b");
}

#[test]
fn static_controller_with_no_states() {
    let mut f = sample();
    f.continuous = StateSpaceMatrices {
        a: vec![],
        b: vec![],
        c: vec![vec![], vec![]],
        d: matrix(2, 2, 1.0),
    };
    f.seal().unwrap();
    assert_eq!(
        ControllerFile::from_toml_str(&f.to_toml_string().unwrap()).unwrap(),
        f
    );
}

#[test]
fn non_finite_entries_name_the_entry() {
    let text = sample().to_toml_string().unwrap();
    let mut f: ControllerFile = toml_value(&text);
    f.discrete.a[2][7] = f64::NAN;
    assert_eq!(field_of(f.validate().unwrap_err()), "discrete.a[2][7]");
    // Also when the TOML spells it `nan` (checked before the hash).
    let mut g = sample();
    g.continuous.d[0][1] = f64::INFINITY;
    let text = toml::to_string(&g).unwrap();
    assert!(text.contains("inf"));
    assert_eq!(
        field_of(ControllerFile::from_toml_str(&text).unwrap_err()),
        "continuous.d[0][1]"
    );
}

fn toml_value(text: &str) -> ControllerFile {
    toml::from_str(text).unwrap()
}

#[test]
fn scalar_fields_are_checked() {
    let cases: Vec<(&str, Change)> = vec![
        ("format_version", Box::new(|f| f.format_version = 2)),
        ("ts_s", Box::new(|f| f.ts_s = 0.0)),
        ("ts_s", Box::new(|f| f.ts_s = f64::NAN)),
        ("gamma", Box::new(|f| f.gamma = -1.0)),
        ("beta", Box::new(|f| f.beta = f64::INFINITY)),
        ("n_p", Box::new(|f| f.n_p = 0.0)),
        ("n_f", Box::new(|f| f.n_f = f64::NAN)),
        ("design_delay_s", Box::new(|f| f.design_delay_s = -0.1)),
        ("pade_order", Box::new(|f| f.design_delay_s = 0.1)),
        ("pade_order", Box::new(|f| f.pade_order = 3)),
        ("axes", Box::new(|f| f.axes = 0)),
        ("axes", Box::new(|f| f.axes = MAX_AXES + 1)),
        ("inputs", Box::new(|f| f.inputs.clear())),
        ("inputs[1]", Box::new(|f| f.inputs[1] = "x_m".into())),
        ("outputs[0]", Box::new(|f| f.outputs[0] = "f ma".into())),
        (
            "provenance.source",
            Box::new(|f| f.provenance.source = "kappa1".into()),
        ),
        (
            "provenance.source",
            Box::new(|f| f.provenance.source = "preset:".into()),
        ),
        (
            "provenance.tool_version",
            Box::new(|f| f.provenance.tool_version.clear()),
        ),
    ];
    for (field, change) in cases {
        let mut f = sample();
        change(&mut f);
        assert_eq!(field_of(f.validate().unwrap_err()), field);
    }
}

#[test]
fn missing_and_unknown_fields_are_named() {
    let text = sample().to_toml_string().unwrap();
    let without: String = text
        .lines()
        .filter(|l| !l.starts_with("gamma"))
        .collect::<Vec<_>>()
        .join("\n");
    let err = ControllerFile::from_toml_str(&without)
        .unwrap_err()
        .to_string();
    assert!(err.contains("gamma"), "{err}");
    let extra = text.replacen("ts_s =", "tss = 1.0\nts_s =", 1);
    let err = ControllerFile::from_toml_str(&extra)
        .unwrap_err()
        .to_string();
    assert!(err.contains("tss"), "{err}");
}
