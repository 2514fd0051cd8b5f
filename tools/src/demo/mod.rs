//! The demo's orchestration: child processes and the two-site pair (the built-in scenarios and
//! the controller choice are the site's: `master_site::scenarios`).

pub mod children;
pub mod pair;
