//! The numerics depend on nalgebra alone (issue 15 §4): the direct normal dependencies of
//! `teleop-numerics` are nalgebra, num-complex (nalgebra's complex type) and thiserror (the
//! crate's error enum), and nothing else — no serde, no protocol, no CLI or plotting crate.

// Test code: a failed unwrap is a failed test with a location (see clippy.toml).
#![allow(clippy::unwrap_used)]

use std::process::Command;

#[test]
fn the_numerics_depend_on_nalgebra_num_complex_and_thiserror_only() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let tree = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--offline",
            "-e",
            "normal",
            "--depth",
            "1",
            "--prefix",
            "depth",
        ])
        .args(["-p", "teleop-numerics"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&tree.stdout);
    assert!(
        tree.status.success(),
        "{}",
        String::from_utf8_lossy(&tree.stderr)
    );
    // `--prefix depth` starts each line with its depth: 0 for the crate, 1 for what it names.
    let mut direct: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix('1'))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    direct.sort_unstable();
    assert_eq!(direct, ["nalgebra", "num-complex", "thiserror"], "{text}");
}
