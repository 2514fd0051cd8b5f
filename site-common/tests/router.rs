//! `teleop-router` as a real process: it routes between a Zenoh client (deploy/client.json5)
//! and a peer (the sites' default configuration), prints its endpoints and the sites whose
//! liveliness tokens appear, stops cleanly on SIGINT, and refuses bad flags with status 2. The
//! runs with a real router repeat when they fail while the hypervisor steals the CPU
//! (`retry_if_host_stole`): a router's shutdown on a host stealing a quarter of the CPU took
//! longer than the 10 s it is given (the CI under `teleop-steal` 10 %, 2026-12-20).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use teleop_protocol::{SessionName, SiteName, Topic};
use teleop_site::qos::{subscribe, TopicPublisher};
use teleop_site::{session, CommonArgs, PeerWatch};

use procs::{free_port, retry_if_host_stole, wait_exit};
use testkit::procs;

/// Polls `cond` every 5 ms until it holds or `timeout` passes.
fn eventually(timeout: Duration, cond: impl FnMut() -> bool) -> bool {
    procs::eventually(timeout, Duration::from_millis(5), cond)
}

const BIN: &str = env!("CARGO_BIN_EXE_teleop-router");

fn client_json5() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/client.json5")
}

#[test]
fn routes_between_a_client_and_a_peer_and_stops_on_sigint() {
    retry_if_host_stole("routes_between_a_client_and_a_peer", routes_once);
}

fn routes_once(attempt: usize) {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut router = Command::new(BIN)
        .args(["--listen", &endpoint])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        eventually(Duration::from_secs(10), || {
            std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()
        }),
        "the router never listened on {endpoint}"
    );
    let log = drain(router.stderr.take());
    let name: SessionName = format!("router-{}-{attempt}", std::process::id())
        .parse()
        .unwrap();
    // The slave side: a peer (the sites' default config) connecting to the router.
    let mut peer = CommonArgs::new(name);
    peer.connect = vec![endpoint.clone()];
    let zp = session::open(&peer).unwrap();
    // The master side: a client (deploy/client.json5).
    let mut client = CommonArgs::new(name);
    client.config = Some(client_json5());
    client.connect = vec![endpoint.clone()];
    let zc = session::open(&client).unwrap();

    let got = Arc::new(AtomicU64::new(0));
    let seen = Arc::clone(&got);
    let _sub = subscribe(&zp, &name, Topic::Cmd, move |_| {
        seen.fetch_add(1, Ordering::Relaxed);
    })
    .unwrap();
    let slave = SiteName::new("slave").unwrap();
    let master = SiteName::new("master").unwrap();
    let watch_master = PeerWatch::start(&zp, &name, &slave, &master).unwrap();
    let watch_slave = PeerWatch::start(&zc, &name, &master, &slave).unwrap();
    let mut publisher = TopicPublisher::declare(&zc, &name, Topic::Cmd).unwrap();
    assert!(
        eventually(Duration::from_secs(5), || {
            let _ = publisher.put_bytes(b"through the router");
            got.load(Ordering::Relaxed) > 10
        }),
        "nothing crossed the router"
    );
    assert!(eventually(Duration::from_secs(5), || {
        watch_master.peer_alive() && watch_slave.peer_alive()
    }));
    drop((watch_master, watch_slave, publisher));
    drop((zc, zp));

    let pid = rustix::process::Pid::from_child(&router);
    rustix::process::kill_process(pid, rustix::process::Signal::INT).unwrap();
    let status = wait_exit(&mut router, Duration::from_secs(10), "teleop-router");
    assert!(status.success(), "{status}");
    let log = log.join().unwrap();
    assert!(
        log.contains(&format!("listening on [\"{endpoint}\"]")),
        "{log}"
    );
    for site in ["master", "slave"] {
        let line = format!("site {site} of session {name} present");
        assert!(log.contains(&line), "no {line:?} in:\n{log}");
    }
    assert!(log.contains("stopping"), "{log}");
}

#[test]
fn bad_flags_and_configs_exit_2_naming_them() {
    let cases: [(&[&str], &str); 3] = [
        (&["--listen", "nonsense"], "--listen"),
        (&["--config", "/nonexistent/router.json5"], "--config"),
        (&["--bogus"], "--bogus"),
    ];
    for (args, named) in cases {
        let out = Command::new(BIN).args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(named), "{args:?}: {stderr}");
    }
    // A peer configuration cannot route.
    let peer = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/peer-loopback.json5");
    let out = Command::new(BIN)
        .arg("--config")
        .arg(&peer)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("must be \"router\""), "{stderr}");
}

/// `RUST_LOG` turns Zenoh's own log on, on stderr (stdout is for the programs' JSON), and an
/// invalid filter is a warning, not a failure.
/// Reads a child's pipe to its end on a thread of its own.
fn drain(pipe: Option<impl Read + Send + 'static>) -> std::thread::JoinHandle<String> {
    let mut pipe = pipe.expect("a piped stream");
    std::thread::spawn(move || {
        let mut text = String::new();
        let _ = pipe.read_to_string(&mut text);
        text
    })
}

#[test]
fn rust_log_shows_zenohs_log_on_stderr_only() {
    retry_if_host_stole("rust_log_shows_zenohs_log", |_| rust_log_once());
}

fn rust_log_once() {
    for (filter, expect_log) in [("zenoh=info", true), ("zenoh=[bad", false)] {
        let port = free_port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut router = Command::new(BIN)
            .args(["--listen", &endpoint, "--quiet"])
            .env("RUST_LOG", filter)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        assert!(eventually(Duration::from_secs(10), || {
            std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()
        }));
        // Both pipes are drained while the router runs: at info level Zenoh may write more than
        // a pipe holds, and a router blocked on a full stderr cannot exit.
        let (out, err) = (drain(router.stdout.take()), drain(router.stderr.take()));
        let pid = rustix::process::Pid::from_child(&router);
        rustix::process::kill_process(pid, rustix::process::Signal::INT).unwrap();
        let status = wait_exit(&mut router, Duration::from_secs(10), "teleop-router");
        assert!(status.success(), "{filter}: {status}");
        let (out, err) = (out.join().unwrap(), err.join().unwrap());
        assert!(out.is_empty(), "{filter}: stdout got {out:?}");
        if expect_log {
            // Zenoh logs the endpoint it can be reached at, at info level, from its runtime.
            assert!(
                err.contains("zenoh::net::runtime") && err.contains(&endpoint),
                "{filter}: no Zenoh log on stderr:\n{err}"
            );
        } else {
            assert!(err.contains("is not a valid filter"), "{filter}:\n{err}");
            assert!(!err.contains("zenoh::net::runtime"), "{filter}:\n{err}");
        }
    }
}
