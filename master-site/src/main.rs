//! `master-site`: not yet built (issue 5). It exits non-zero so nobody mistakes it for working.

fn main() -> anyhow::Result<()> {
    anyhow::bail!("master-site is not implemented yet (see issue 5)")
}
