//! linkem's TCP proxy through real loopback sockets: a TCP echo server behind the emulator.
//! Delay and jitter keep the byte stream intact and in order; a `stall` outage holds data and
//! delivers it when the link comes back; a `reset` outage cuts the connection.

// Test helpers fail the test on error, with a location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::thread;
use std::time::{Duration, Instant};

use testkit::procs;

use teleop_tests::linkem::probe::TcpEcho;
use teleop_tests::linkem::{Command, Linkem, RawConfig};

fn tcp_link(echo: &TcpEcho, extra: &str) -> Linkem {
    let text = format!(
        "listen = \"tcp/127.0.0.1:0\"\ntarget = \"tcp/{}\"\nseed = 3\n{extra}\n",
        echo.addr()
    );
    Linkem::start(
        &RawConfig::from_toml("test", &text)
            .unwrap()
            .validate()
            .unwrap(),
    )
    .unwrap()
}

fn connect(link: &Linkem) -> TcpStream {
    let stream = TcpStream::connect(link.listen().addr).unwrap();
    stream.set_nodelay(true).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(3)))
        .unwrap();
    stream
}

/// Round trip of a small message.
fn ping(stream: &mut TcpStream, tag: u8) -> Duration {
    let msg = [tag; 16];
    let start = Instant::now();
    stream.write_all(&msg).unwrap();
    let mut back = [0u8; 16];
    stream.read_exact(&mut back).unwrap();
    assert_eq!(back, msg);
    start.elapsed()
}

/// The round trip through the test's own threads (echo server, pinger) is on the wall clock and
/// cannot be stated relative to what the machine delivered: a run that fails while the host
/// stole the CPU is run again ([`procs::retry_if_host_stole`]), the bounds as strict.
#[test]
fn tcp_delay_is_applied_to_the_stream() {
    procs::retry_if_host_stole("tcp delay", |_| tcp_delay_once());
}

fn tcp_delay_once() {
    let echo = TcpEcho::start().unwrap();
    let link = tcp_link(&echo, "[a_to_b]\ndelay_ms = 20");
    let mut stream = connect(&link);
    let mut rtts: Vec<Duration> = (0..15).map(|i| ping(&mut stream, i)).collect();
    rtts.sort();
    let (min, median) = (rtts[0], rtts[rtts.len() / 2]);
    eprintln!("TCP RTT with a_to_b 20 ms: min {min:?}, median {median:?}");
    assert!(min >= Duration::from_millis(20), "released early: {min:?}");
    assert!(median < Duration::from_millis(21), "median {median:?}");
}

#[test]
fn tcp_bytes_arrive_intact_and_in_order_under_jitter() {
    let echo = TcpEcho::start().unwrap();
    let link = tcp_link(
        &echo,
        "[a_to_b]\ndelay_ms = 10\njitter_ms = 8\n[b_to_a]\ndelay_ms = 3\njitter_ms = 3",
    );
    let stream = connect(&link);
    let total = 2 * 1024 * 1024;
    let data: Vec<u8> = (0..total).map(|i| (i * 7 + i / 251) as u8).collect();
    let mut writer = stream.try_clone().unwrap();
    let to_send = data.clone();
    // Written in uneven pieces so the reader sees many chunks, each with its own delay draw.
    let sender = thread::spawn(move || {
        for piece in to_send.chunks(7919) {
            writer.write_all(piece).unwrap();
        }
        writer.shutdown(std::net::Shutdown::Write).unwrap();
    });
    let mut back = Vec::with_capacity(total);
    let mut reader = stream;
    reader.read_to_end(&mut back).unwrap();
    sender.join().unwrap();
    let stats = link.shutdown();
    assert_eq!(back.len(), total, "bytes lost or added");
    assert!(back == data, "stream corrupted or reordered");
    assert!(
        stats.a_to_b.packets_in > 10,
        "too few chunks to test ordering"
    );
    assert_eq!(stats.a_to_b.bytes_forwarded, total as u64);
}

#[test]
fn tcp_stall_outage_delays_delivery_by_the_outage_length() {
    let echo = TcpEcho::start().unwrap();
    let t0 = Instant::now();
    let link = tcp_link(&echo, "outages = [{ start_s = 0.4, duration_s = 0.6 }]");
    let started_by = Instant::now();
    let mut stream = connect(&link);
    assert!(
        ping(&mut stream, 1) < Duration::from_millis(50),
        "link slow before the outage"
    );
    // Wait (polling, with a deadline) for the window to open, then write into it.
    let deadline = t0 + Duration::from_secs(2);
    while !link.stats().outage {
        assert!(Instant::now() < deadline, "outage never began");
        thread::sleep(Duration::from_millis(1));
    }
    let msg = [9u8; 64];
    stream.write_all(&msg).unwrap();
    let mut back = [0u8; 64];
    stream.read_exact(&mut back).unwrap();
    let arrived = Instant::now();
    assert_eq!(back, msg);
    // Held until the window closed, [t0 + 1.0 s, started_by + 1.0 s], then delivered at once.
    assert!(
        arrived >= t0 + Duration::from_millis(1000),
        "delivered during the outage"
    );
    assert!(
        arrived < started_by + Duration::from_millis(1050),
        "delivered {:?} after the outage ended",
        arrived - (started_by + Duration::from_millis(1000))
    );
    assert!(
        ping(&mut stream, 2) < Duration::from_millis(50),
        "link slow after the outage"
    );
}

#[test]
fn tcp_reset_outage_cuts_the_connection_and_new_ones_work_after() {
    let echo = TcpEcho::start().unwrap();
    let link = tcp_link(&echo, "outage_mode = \"reset\"");
    let mut stream = connect(&link);
    ping(&mut stream, 1);
    link.command(&Command::Outage(true)).unwrap();
    let mut buf = [0u8; 16];
    let cut = match stream.read(&mut buf) {
        Ok(0) => true,
        Ok(n) => panic!("{n} bytes arrived through a cut link"),
        Err(e) => e.kind() != ErrorKind::WouldBlock && e.kind() != ErrorKind::TimedOut,
    };
    assert!(cut, "connection not cut within the read timeout");
    link.command(&Command::Outage(false)).unwrap();
    let mut again = connect(&link);
    assert!(ping(&mut again, 2) < Duration::from_millis(50));
}

#[test]
fn tcp_refuses_packet_impairments() {
    let echo = TcpEcho::start().unwrap();
    let text = format!(
        "listen = \"tcp/127.0.0.1:0\"\ntarget = \"tcp/{}\"\n[b_to_a]\nloss = 0.1\n",
        echo.addr()
    );
    let err = RawConfig::from_toml("test", &text)
        .unwrap()
        .validate()
        .unwrap_err();
    assert!(err.to_string().contains("b_to_a.loss"), "{err}");
    let link = tcp_link(&echo, "");
    let err = link
        .command(&Command::parse("duplicate 0.1").unwrap())
        .unwrap_err();
    assert!(err.to_string().contains("duplicate"), "{err}");
}
