//! `deploy/devices/example_device.c`, the C reference device, compiled with `cc -std=c99 -O2
//! -Wall -Wextra -Werror` for the tests and benches that run it as a real process.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Compiles the C reference device into `dir` (a target's tmp directory) and returns the
/// binary's path; fails the caller when it does not build warning-free.
pub fn example_device(dir: &Path) -> PathBuf {
    let out = dir.join("example_device");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/devices/example_device.c");
    let status = Command::new("cc")
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&out)
        .arg(src)
        .arg("-lm")
        .status()
        .expect("cc runs (gcc is on every CI machine)");
    assert!(
        status.success(),
        "cc -Wall -Wextra -Werror example_device.c failed"
    );
    out
}
