//! Zenoh's own log, on stderr, when `RUST_LOG` asks for it.
//!
//! Zenoh logs through `tracing`, which prints nothing until a subscriber is installed. A site
//! installs one when it opens its session ([`crate::session::open`], [`crate::router`]): with
//! `RUST_LOG` unset nothing changes (the sites' own messages are their `eprintln!`s); with, say,
//! `RUST_LOG=zenoh=debug` Zenoh's transport and routing events appear on stderr — never on
//! stdout, which carries the sites' JSON summaries. The subscriber runs on whichever thread
//! logs (Zenoh's); the control loops never log through it.

use std::sync::Once;

use tracing_subscriber::EnvFilter;

/// Installs the stderr subscriber once per process if `RUST_LOG` is set (and valid; an invalid
/// filter is reported once and logging stays off).
pub fn init_from_env() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let Ok(spec) = std::env::var(EnvFilter::DEFAULT_ENV) else {
            return;
        };
        match EnvFilter::try_new(&spec) {
            Ok(filter) => {
                // Fails only if another subscriber is installed already; that one then logs.
                let _ = tracing_subscriber::fmt()
                    .with_env_filter(filter)
                    .with_writer(std::io::stderr)
                    // Colours only on a terminal, not into a journal or a log file.
                    .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                    .with_thread_names(true)
                    .try_init();
            }
            Err(e) => eprintln!(
                "warning: RUST_LOG={spec:?} is not a valid filter ({e}); Zenoh's log stays off"
            ),
        }
    });
}
