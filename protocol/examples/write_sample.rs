//! Writes a sample recording with known content and its JSON sidecar, for
//! `protocol/tests/python/read_recording.py`:
//!
//! ```sh
//! cargo run --release -p teleop-protocol --example write_sample -- out/sample.mcap
//! python3 protocol/tests/python/read_recording.py out/sample.mcap
//! ```

use std::path::PathBuf;

#[path = "common/sample.rs"]
mod sample;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path: PathBuf = std::env::args_os()
        .nth(1)
        .ok_or("usage: write_sample <recording.mcap>")?
        .into();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let stats = sample::write(&path)?;
    println!(
        "wrote {} ({} records, {} dropped) and {}.json",
        path.display(),
        stats.written,
        stats.dropped,
        path.display()
    );
    Ok(())
}
