//! Neither site's real-time binary links a plotting, font or progress-bar crate (issue 15 §4):
//! `cargo tree -p slave-site` and `-p master-site` — the crates each build resolves by itself —
//! hold none of them. The same query for teleop-tools (whose demo and report draw plots, and
//! which `master-site demo | report | replay` hand over to) finds them, so the check is one that
//! can fail.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

/// Crates of the design tools: plots, their font and glyph rasterizer, PNG output, progress bars.
const TOOL_CRATES: [&str; 6] = [
    "plotters",
    "dejavu",
    "ab_glyph",
    "png",
    "indicatif",
    "console",
];

/// The package names `cargo tree -p package -e normal` lists.
fn normal_dependencies(package: &str) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--offline",
            "-p",
            package,
            "-e",
            "normal",
            "--prefix",
            "none",
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
        .collect()
}

/// Fails naming the first tool crate `package`'s normal dependencies hold.
fn assert_links_no_tool_crate(package: &str) {
    let deps = normal_dependencies(package);
    assert!(deps.iter().any(|c| c == "teleop-synth"), "{deps:?}");
    for c in TOOL_CRATES {
        assert!(!deps.iter().any(|d| d == c), "{package} depends on {c}");
    }
}

#[test]
fn neither_site_links_a_plotting_font_or_progress_bar_crate() {
    assert_links_no_tool_crate("slave-site");
    assert_links_no_tool_crate("master-site");
    let tools = normal_dependencies("teleop-tools");
    for c in ["plotters", "dejavu", "indicatif"] {
        assert!(
            tools.iter().any(|d| d == c),
            "teleop-tools without {c}: {tools:?}"
        );
    }
}
