//! Real Zenoh sessions on loopback: the common flags open them, publishers and subscribers of
//! the protocol's topics carry CDR messages, liveliness tokens show presence, and bad endpoints
//! or configs give errors that name the flag or the endpoint.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;
use std::time::Duration;

use teleop_protocol::{Axes, CdrMessage, CommandMode, SessionName, SiteName, SlaveCommand, Topic};
use teleop_site::qos::{subscribe, TopicPublisher};
use teleop_site::zenoh::Wait;
use teleop_site::{session, CommonArgs, LatestSlot, PeerWatch, SiteError};

use procs::free_port;
use testkit::procs;

fn args(session: &str) -> CommonArgs {
    CommonArgs::new(session.parse().unwrap())
}

/// Polls `cond` every millisecond until it holds or `timeout` passes.
fn eventually(timeout: Duration, cond: impl FnMut() -> bool) -> bool {
    procs::eventually(timeout, Duration::from_millis(1), cond)
}

#[test]
fn two_sites_see_each_other_and_exchange_commands() {
    let port = free_port();
    let name: SessionName = format!("sess-{port}").parse().unwrap();
    let mut a_args = args(name.as_str());
    a_args.listen = vec![format!("tcp/127.0.0.1:{port}")];
    let mut b_args = args(name.as_str());
    b_args.connect = vec![format!("tcp/127.0.0.1:{port}")];
    let a = session::open(&a_args).unwrap();
    let b = session::open(&b_args).unwrap();
    let (slave, master): (SiteName, SiteName) =
        ("slave".parse().unwrap(), "master".parse().unwrap());
    let a_watch = PeerWatch::start(&a, &name, &slave, &master).unwrap();
    let b_watch = PeerWatch::start(&b, &name, &master, &slave).unwrap();
    assert!(eventually(Duration::from_secs(5), || a_watch.peer_alive()
        && b_watch.peer_alive()));
    assert_eq!((a_watch.appearances(), a_watch.disappearances()), (1, 0));

    let slot = Arc::new(LatestSlot::<SlaveCommand>::new());
    let sink = Arc::clone(&slot);
    let _sub = subscribe(&a, &name, Topic::Cmd, move |bytes| {
        if let Ok(cmd) = SlaveCommand::decode(bytes) {
            sink.store(cmd);
        }
    })
    .unwrap();
    let mut publisher = TopicPublisher::declare(&b, &name, Topic::Cmd).unwrap();
    assert_eq!(publisher.key(), format!("teleop/{name}/cmd"));
    let mut seq = 0;
    let got = eventually(Duration::from_secs(5), || {
        seq += 1;
        let cmd = SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: name,
            seq,
            send_time_ns: 0,
            mode: CommandMode::Engage,
            f_sa: Axes::from_slice(&[1.5, -2.0]).unwrap(),
        };
        publisher.put(&cmd).unwrap();
        slot.load().is_some()
    });
    assert!(got, "no command arrived");
    let (cmd, _) = slot.load().unwrap();
    assert_eq!(cmd.f_sa.as_slice(), &[1.5, -2.0]);
    assert!(cmd.seq >= 1 && cmd.seq <= seq);

    // The master leaves: the slave sees its token go.
    drop(publisher);
    drop(b_watch);
    b.close().wait().unwrap();
    assert!(eventually(Duration::from_secs(5), || !a_watch.peer_alive()));
    assert_eq!(a_watch.disappearances(), 1);
}

#[test]
fn a_malformed_endpoint_names_its_flag() {
    let mut a = args("e1");
    a.connect = vec!["not-an-endpoint".into()];
    let e = session::open(&a).unwrap_err();
    assert!(e.is_usage(), "{e}");
    assert!(e.to_string().contains("--connect"), "{e}");
    let mut a = args("e2");
    a.listen = vec!["tcp-127.0.0.1".into()];
    let e = session::open(&a).unwrap_err();
    assert!(e.to_string().contains("--listen"), "{e}");
}

#[test]
fn a_busy_listen_endpoint_is_named_with_the_reason() {
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = held.local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut a = args("busy");
    a.listen = vec![endpoint.clone()];
    let e = session::open(&a).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, SiteError::Endpoint { .. }), "{text}");
    assert!(text.contains(&endpoint), "{text}");
    assert!(text.to_lowercase().contains("in use"), "{text}");
    assert!(!e.is_usage());
}

#[test]
fn a_bad_config_file_names_the_flag_and_the_file() {
    let dir = std::env::temp_dir().join(format!("teleop-site-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json5");
    std::fs::write(&bad, "{ mode: \"peer\", listen: { endpoints: [ 42 ] } }").unwrap();
    let mut a = args("cfg");
    a.config = Some(bad.clone());
    let e = session::open(&a).unwrap_err();
    let text = e.to_string();
    assert!(
        e.is_usage() && text.contains("--config") && text.contains("bad.json5"),
        "{text}"
    );
    a.config = Some(dir.join("missing.json5"));
    let e = session::open(&a).unwrap_err();
    assert!(
        e.is_usage() && e.to_string().contains("missing.json5"),
        "{e}"
    );
    // The embedded default parses and has no endpoint of its own.
    let c = session::config(&args("dflt")).unwrap();
    assert_eq!(
        c.get_json("listen/endpoints").unwrap().replace(' ', ""),
        "[]"
    );
    assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    std::fs::remove_dir_all(&dir).unwrap();
}
