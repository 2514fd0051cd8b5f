//! Interoperability with a reader nobody here wrote: writes the sample recording and runs
//! `tests/python/read_recording.py` (the `mcap` and `mcap-ros2-support` packages) on it.
//!
//! The Python interpreter comes from `TELEOP_PYTHON`. Without it the test prints a notice and
//! passes, except under CI (`CI` set), where a missing interpreter fails it.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use teleop_protocol::McapReader;

use testkit::python;
#[path = "../examples/common/sample.rs"]
mod sample;

#[test]
fn python_mcap_reads_every_message() {
    let Some(python) = python::mcap_python() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("teleop-interop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("sample.mcap");
    let stats = sample::write(&path).unwrap();
    assert_eq!(stats.dropped, 0);

    // Our own reader agrees with the sample first.
    let expected = sample::messages().unwrap();
    let read = McapReader::open(&path).unwrap().read_recovering();
    assert!(read.truncated.is_none());
    assert_eq!(read.messages.len(), expected.len());

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_recording.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg(&path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}{stderr}");
    assert!(
        out.status.success(),
        "read_recording.py failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains(" 0 failed"), "{stdout}");
    std::fs::remove_dir_all(dir).unwrap();
}
