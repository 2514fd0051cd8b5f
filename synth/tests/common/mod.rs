//! Shared helpers for the integration tests: locate `../shared/reference` (read in place) and
//! turn its JSON into nalgebra matrices and systems.
//!
//! The fixtures are required: a missing reference directory is a test failure, never a skip.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde_json::Value;
use teleop_synth::Ss;

/// The reference directory: `$TELEOP_REFERENCE_DIR`, or `shared/reference` beside the checkout.
pub fn reference_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("TELEOP_REFERENCE_DIR") {
        return PathBuf::from(dir);
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/reference");
    assert!(
        dir.is_dir(),
        "reference fixtures not found at {} (set TELEOP_REFERENCE_DIR)",
        dir.display()
    );
    dir
}

/// Every `*.json` file in `reference/<sub>`, sorted by name; panics if there are none.
pub fn fixtures(sub: &str) -> Vec<(String, Value)> {
    let dir = reference_dir().join(sub);
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no fixtures in {}", dir.display());
    paths
        .into_iter()
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                load(&p),
            )
        })
        .collect()
}

/// Parse one JSON file.
pub fn load(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A row-major nested array as a matrix; `[]` is 0×0 and `[[]]`-style rows give r×0.
pub fn matrix(v: &Value) -> DMatrix<f64> {
    let rows = v.as_array().expect("matrix must be an array of rows");
    let r = rows.len();
    let c = rows
        .first()
        .map_or(0, |row| row.as_array().expect("row").len());
    DMatrix::from_fn(r, c, |i, j| rows[i][j].as_f64().expect("number"))
}

/// A vector of numbers.
pub fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// A continuous system `{"a","b","c","d"}`, shaping empty blocks from `d` and `a`.
pub fn system(v: &Value) -> Ss {
    let d = matrix(&v["d"]);
    let a = matrix(&v["a"]);
    let n = a.nrows();
    let (p, m) = d.shape();
    let fix = |mat: DMatrix<f64>, r: usize, c: usize| {
        if mat.is_empty() {
            DMatrix::zeros(r, c)
        } else {
            mat
        }
    };
    Ss::new(
        fix(a, n, n),
        fix(matrix(&v["b"]), n, m),
        fix(matrix(&v["c"]), p, n),
        d,
    )
    .expect("fixture system is well formed")
}

/// Relative difference |a − b| / max(|b|, floor).
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}
