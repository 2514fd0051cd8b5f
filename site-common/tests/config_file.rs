//! `--config FILE`: relative TLS certificate paths are taken from the file's directory, a
//! missing one is a usage error naming it, and every configuration in deploy/ is valid Zenoh 1.10
//! configuration (Zenoh refuses unknown fields) of the mode and access control it says it has.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use teleop_site::session::load_config_file;

fn deploy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy")
        .join(name)
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("certs")).unwrap();
    d
}

/// Empty stand-ins for the certificate files gen-certs.sh makes (the loader only opens them).
fn fake_certs(d: &Path) {
    for name in ["ca", "teleop-master", "teleop-slave", "teleop-router"] {
        for ext in ["pem", "key"] {
            std::fs::write(d.join("certs").join(format!("{name}.{ext}")), "").unwrap();
        }
    }
}

fn get(c: &teleop_site::zenoh::Config, key: &str) -> String {
    c.get_json(key).unwrap()
}

#[test]
fn relative_tls_paths_are_taken_from_the_config_files_directory() {
    let d = dir("cfg-relative");
    fake_certs(&d);
    let abs = d.join("certs/ca.pem");
    std::fs::write(
        d.join("c.json5"),
        format!(
            r#"{{ mode: "peer", transport: {{ link: {{ tls: {{
                root_ca_certificate: "{}", listen_certificate: "certs/teleop-slave.pem" }} }} }} }}"#,
            abs.display()
        ),
    )
    .unwrap();
    // From another working directory, as a service would be.
    let c = load_config_file(&d.join("c.json5")).unwrap();
    let listen = get(&c, "transport/link/tls/listen_certificate");
    assert_eq!(
        listen,
        format!("\"{}\"", d.join("certs/teleop-slave.pem").display())
    );
    // Absolute paths stay as they are.
    let ca = get(&c, "transport/link/tls/root_ca_certificate");
    assert_eq!(ca, format!("\"{}\"", abs.display()));
}

#[test]
fn a_missing_certificate_is_a_usage_error_naming_it() {
    let d = dir("cfg-missing");
    std::fs::write(
        d.join("c.json5"),
        r#"{ mode: "peer", transport: { link: { tls: { listen_private_key: "certs/none.key" } } } }"#,
    )
    .unwrap();
    let e = load_config_file(&d.join("c.json5")).unwrap_err();
    assert!(e.is_usage(), "{e}");
    let text = e.to_string();
    assert!(text.starts_with("--config"), "{text}");
    assert!(text.contains("listen_private_key"), "{text}");
    assert!(text.contains("certs/none.key"), "{text}");
}

#[test]
fn every_deploy_config_is_valid_and_of_the_stated_mode() {
    let d = dir("cfg-deploy");
    fake_certs(&d);
    let cases = [
        ("peer-loopback.json5", "peer", false),
        ("client.json5", "client", false),
        ("router.json5", "router", false),
        ("master-tls.json5", "client", true),
        ("slave-tls.json5", "peer", true),
        ("router-tls.json5", "router", true),
    ];
    for (name, mode, tls) in cases {
        // Beside the (stand-in) certificates, as on a host in /etc/teleop.
        let copy = d.join(name);
        std::fs::copy(deploy(name), &copy).unwrap();
        let c = load_config_file(&copy).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(get(&c, "mode"), format!("\"{mode}\""), "{name}");
        assert_eq!(get(&c, "scouting/multicast/enabled"), "false", "{name}");
        assert_eq!(get(&c, "scouting/gossip/enabled"), "false", "{name}");
        let acl = get(&c, "access_control/enabled");
        assert_eq!(acl, tls.to_string(), "{name}: access control");
        if tls {
            assert_eq!(get(&c, "transport/link/tls/enable_mtls"), "true", "{name}");
            assert_eq!(
                get(&c, "access_control/default_permission"),
                "\"deny\"",
                "{name}"
            );
            let ca = get(&c, "transport/link/tls/root_ca_certificate");
            assert!(ca.contains(&d.display().to_string()), "{name}: {ca}");
        }
        // Zenoh parses it as a whole (field names and types; that the rules, subjects and
        // policies refer to each other is checked when a session opens: tests/tests/security.rs).
        assert!(
            teleop_site::zenoh::Config::from_json5(&std::fs::read_to_string(&copy).unwrap())
                .is_ok(),
            "{name}"
        );
    }
}
