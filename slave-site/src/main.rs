//! `slave-site`: not yet built (issue 5). It exits non-zero so nobody mistakes it for working.

fn main() -> anyhow::Result<()> {
    anyhow::bail!("slave-site is not implemented yet (see issue 5)")
}
