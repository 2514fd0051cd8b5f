//! `master-site demo | report | replay` are this crate's commands, run by the real-time binary
//! handing its command line over to `teleop-tools` beside it (`master_site::tools`): the help,
//! the errors and the exit status a user sees through `master-site` are the tool's own.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// `master-site`, built beside this package's binary (`cargo test --workspace` builds both).
fn master_site() -> PathBuf {
    let tools = PathBuf::from(env!("CARGO_BIN_EXE_teleop-tools"));
    let path = tools.with_file_name("master-site");
    assert!(
        path.is_file(),
        "{} not built: run `cargo build --release -p master-site`",
        path.display()
    );
    path
}

fn run(exe: &PathBuf, args: &[&str]) -> Output {
    Command::new(exe).args(args).output().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn each_tool_command_through_master_site_is_the_tools_own() {
    let tools = PathBuf::from(env!("CARGO_BIN_EXE_teleop-tools"));
    for command in ["demo", "report", "replay"] {
        let via = run(&master_site(), &[command, "--help"]);
        let direct = run(&tools, &[command, "--help"]);
        assert!(via.status.success(), "{command}: {}", text(&via));
        // The same help, but for the name it was called by.
        assert_eq!(
            text(&via),
            text(&direct).replace("teleop-tools", "master-site"),
            "master-site {command} --help"
        );
        // The usage names the command as the user typed it.
        assert!(
            text(&via).contains(&format!("Usage: master-site {command}")),
            "{}",
            text(&via)
        );
    }
}

#[test]
fn a_tools_error_and_exit_status_reach_the_user_through_master_site() {
    let o = run(&master_site(), &["report", "/nonexistent/master.mcap"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("/nonexistent/master.mcap"),
        "{}",
        text(&o)
    );
    // The operating system's reason once, not once per layer of context.
    assert_eq!(text(&o).matches("os error 2").count(), 1, "{}", text(&o));
    // A bad flag is a usage error (2), named.
    let o = run(&master_site(), &["demo", "--duration-s", "soon"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--duration-s"), "{}", text(&o));
}

#[test]
fn without_the_tools_binary_master_site_says_how_to_build_it() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hand_over_alone");
    std::fs::create_dir_all(&dir).unwrap();
    let alone = dir.join("master-site");
    std::fs::copy(master_site(), &alone).unwrap();
    let o = run(&alone, &["demo"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("teleop-tools") && t.contains("cargo build"),
        "{t}"
    );
    // The site's own command still runs without it.
    let o = run(&alone, &["run", "--help"]);
    assert!(o.status.success(), "{}", text(&o));
}
