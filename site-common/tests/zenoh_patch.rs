//! The vendored zenoh-link-tls (the workspace's `[patch.crates-io]`, upstream
//! eclipse-zenoh/zenoh#2557) is the one linked: `Cargo.lock` resolves `zenoh-link-tls` to the
//! path crate (no `source`), at the version of `vendor/zenoh-link-tls`, and `zenoh` to that same
//! version. A `cargo update` or a loosened pin that moved zenoh on would resolve zenoh-link-tls
//! from crates.io instead — cargo only warns that the patch is unused — and fail here.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

/// `(version, source)` of every `[[package]]` named `name` in a lockfile.
fn locked(lock: &str, name: &str) -> Vec<(String, Option<String>)> {
    lock.split("[[package]]")
        .filter_map(|block| {
            let field = |key: &str| {
                block.lines().find_map(|l| {
                    l.strip_prefix(&format!("{key} = \""))
                        .and_then(|v| v.strip_suffix('"'))
                        .map(str::to_owned)
                })
            };
            (field("name")? == name).then(|| (field("version").unwrap(), field("source")))
        })
        .collect()
}

fn vendored_version(root: &Path) -> String {
    let toml = std::fs::read_to_string(root.join("vendor/zenoh-link-tls/Cargo.toml")).unwrap();
    toml.lines()
        .find_map(|l| {
            l.strip_prefix("version = \"")
                .and_then(|v| v.strip_suffix('"'))
        })
        .expect("vendor/zenoh-link-tls/Cargo.toml has a package version")
        .to_owned()
}

#[test]
fn the_linked_zenoh_link_tls_is_the_vendored_patch() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let lock = std::fs::read_to_string(root.join("Cargo.lock")).unwrap();
    let version = vendored_version(root);
    let tls = locked(&lock, "zenoh-link-tls");
    assert_eq!(
        tls,
        vec![(version.clone(), None)],
        "zenoh-link-tls must resolve to vendor/zenoh-link-tls {version} only (a registry source \
         means the patch is no longer applied)"
    );
    let zenoh = locked(&lock, "zenoh");
    assert_eq!(zenoh.len(), 1, "{zenoh:?}");
    assert_eq!(
        zenoh[0].0, version,
        "zenoh and its patched TLS link must be the same release"
    );
}

#[test]
fn the_lockfile_reader_sees_registry_sources() {
    // The parser is what the test above relies on: a registry package has its source.
    let lock = "[[package]]\nname = \"a\"\nversion = \"1.0.0\"\nsource = \"registry+x\"\n\n\
                [[package]]\nname = \"b\"\nversion = \"2.0.0\"\n";
    assert_eq!(
        locked(lock, "a"),
        vec![("1.0.0".into(), Some("registry+x".into()))]
    );
    assert_eq!(locked(lock, "b"), vec![("2.0.0".into(), None)]);
    assert!(locked(lock, "c").is_empty());
}
