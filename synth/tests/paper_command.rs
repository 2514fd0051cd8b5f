//! `teleop-synth paper`: the claims table and the figures for every device set, and the
//! README's "Results beside the paper" table is the command's own output (it fails when they
//! drift apart).

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::Command;

#[test]
fn the_readme_shows_the_claims_table_the_command_writes() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("paper-command");
    let o = Command::new(env!("CARGO_BIN_EXE_teleop-synth"))
        .args(["paper", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = std::fs::read_to_string(out.join("claims.md")).unwrap();
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    assert!(
        readme.contains(table.trim_end()),
        "README's claims table differs from `teleop-synth paper`'s:\n{table}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("claims.json")).unwrap()).unwrap();
    let sets: Vec<&str> = j["sets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["key"].as_str().unwrap())
        .collect();
    assert_eq!(sets, ["kappa", "soft1", "paper"]);
    for set in sets {
        for fig in ["fig8", "fig10", "fig11", "fig13"] {
            for what in ["force", "position"] {
                for ext in ["png", "svg"] {
                    let f = out.join(set).join(format!("{fig}_{what}.{ext}"));
                    assert!(f.is_file(), "{}", f.display());
                }
            }
        }
    }
}

#[test]
fn one_device_set_alone() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("paper-command-soft1");
    let o = Command::new(env!("CARGO_BIN_EXE_teleop-synth"))
        .args(["paper", "--devices", "soft1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = std::fs::read_to_string(out.join("claims.md")).unwrap();
    assert_eq!(table.lines().count(), 4, "{table}");
    assert!(table.contains("| soft1 (assumed) |"), "{table}");
}
