//! The Python with the third-party MCAP readers (`mcap`, `mcap-ros2-support`) and the
//! WebSocket client (`websockets`, the live view's test) that the interoperability tests run: `TELEOP_PYTHON` (`.ci/run` installs them into a venv and sets it).

/// `TELEOP_PYTHON`, or None with a notice on stderr. Under CI (`CI` set) a missing interpreter
/// fails the test: there the third-party reader is a requirement, not an option.
pub fn mcap_python() -> Option<std::ffi::OsString> {
    let python = std::env::var_os("TELEOP_PYTHON");
    if python.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but TELEOP_PYTHON is not: point it to a python with `mcap` and \
             `mcap-ros2-support` installed"
        );
        eprintln!("SKIPPED the Python reader: set TELEOP_PYTHON to a python with mcap and mcap-ros2-support");
    }
    python
}
