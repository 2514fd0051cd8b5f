//! The MCAP recorder and reader: round trip through an in-memory cursor, metadata and summary,
//! truncated files, a SIGKILLed recording process, and a full queue that drops and counts.

// Helpers outside #[test] functions unwrap too: a failed unwrap is a failed test (clippy.toml).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::io::{BufRead, BufReader, Cursor, Seek, SeekFrom, Write};
use std::process::{Command, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use teleop_protocol::reader::Recording;
use teleop_protocol::recorder::{METADATA_NAME, STATS_METADATA_NAME};
use teleop_protocol::*;

fn session() -> SessionName {
    SessionName::new("rec-test").unwrap()
}

fn metadata() -> RecordingMetadata {
    RecordingMetadata {
        controller_hash: "ab".repeat(32),
        configuration: "loop_hz = 1000".into(),
        host: "test-host".into(),
        versions: "teleop-protocol 0.1.0".into(),
        extra: [("site".to_owned(), "master".to_owned())].into(),
    }
}

/// `n` random messages (all kinds, 1 to 6 axes), their session set to the recorder's.
fn messages(n: usize, seed: u64) -> Vec<(u64, Message)> {
    let mut r = common::rng(seed);
    (0..n)
        .map(|i| {
            let mut m = common::message(&mut r);
            match &mut m {
                Message::SlaveCommand(c) => c.session = session(),
                Message::SlaveState(s) => s.session = session(),
                Message::MasterState(s) => s.session = session(),
                Message::Event(e) => e.session = session(),
            }
            (1_000_000 * i as u64 + 17, m)
        })
        .collect()
}

fn record_in_memory(msgs: &[(u64, Message)], config: RecorderConfig) -> (RecorderStats, Vec<u8>) {
    let rec = Recorder::new(Cursor::new(Vec::new()), &session(), &metadata(), config).unwrap();
    for &(t, m) in msgs {
        assert!(rec.push(t, m));
    }
    let (stats, cursor) = rec.finish_into_inner().unwrap();
    (stats, cursor.into_inner())
}

fn big_queue() -> RecorderConfig {
    RecorderConfig {
        queue_capacity: 1 << 16,
        ..RecorderConfig::default()
    }
}

fn assert_is_prefix(read: &[RecordedMessage], written: &[(u64, Message)]) {
    assert!(read.len() <= written.len());
    for (got, (t, m)) in read.iter().zip(written) {
        assert_eq!(got.log_time_ns, *t);
        assert_eq!(got.publish_time_ns, m.stamp_ns());
        assert_eq!(got.topic, m.topic().key(&session()));
        // Compare encodings: NaN-free here, but this is the wire-level identity anyway.
        assert_eq!(got.message, *m);
    }
}

#[test]
fn round_trip_through_an_in_memory_cursor() {
    let msgs = messages(5_000, 11);
    let (stats, bytes) = record_in_memory(&msgs, big_queue());
    assert_eq!(
        stats,
        RecorderStats {
            written: 5_000,
            dropped: 0
        }
    );

    let reader = McapReader::from_bytes(bytes.clone());
    let read: Vec<RecordedMessage> = reader.messages().map(Result::unwrap).collect();
    assert_eq!(read.len(), msgs.len());
    assert_is_prefix(&read, &msgs);

    // Typed iteration by topic.
    let cmd_topic = keys::cmd(&session());
    let on_cmd: Vec<_> = reader.messages_on(&cmd_topic).map(Result::unwrap).collect();
    let expected = msgs
        .iter()
        .filter(|(_, m)| matches!(m, Message::SlaveCommand(_)))
        .count();
    assert_eq!(on_cmd.len(), expected);
    assert!(on_cmd
        .iter()
        .all(|m| matches!(m.message, Message::SlaveCommand(_))));

    let all = reader.read_recovering();
    assert!(all.truncated.is_none(), "{:?}", all.truncated);
    assert!(all.undecodable.is_empty());
    check_metadata(&all, 5_000, 0);
    check_summary(&bytes, 5_000);
}

fn check_metadata(rec: &Recording, written: u64, dropped: u64) {
    let m = rec.metadata_named(METADATA_NAME).unwrap();
    assert_eq!(m["controller_hash"], "ab".repeat(32));
    assert_eq!(m["configuration"], "loop_hz = 1000");
    assert_eq!(m["host"], "test-host");
    assert_eq!(m["versions"], "teleop-protocol 0.1.0");
    assert_eq!(m["session"], "rec-test");
    assert_eq!(m["site"], "master");
    let s = rec.metadata_named(STATS_METADATA_NAME).unwrap();
    assert_eq!(s["written"], written.to_string());
    assert_eq!(s["dropped"], dropped.to_string());
}

/// The summary section (written by `finish`) agrees with the content.
fn check_summary(bytes: &[u8], messages: u64) {
    let summary = mcap::Summary::read(bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.stats.as_ref().unwrap().message_count, messages);
    assert_eq!(summary.channels.len(), 4);
    let mut topics: Vec<_> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    assert_eq!(
        topics,
        [
            "teleop/rec-test/cmd",
            "teleop/rec-test/events",
            "teleop/rec-test/master",
            "teleop/rec-test/state"
        ]
    );
    for c in summary.channels.values() {
        assert_eq!(c.message_encoding, "cdr");
        let s = c.schema.as_ref().unwrap();
        assert_eq!(s.encoding, "ros2msg");
        assert!(s.name.starts_with("teleop_msgs/msg/"));
    }
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
    assert_eq!(summary.metadata_indexes.len(), 2);
}

#[test]
fn truncated_recording_reads_a_prefix() {
    // Small chunks, so that truncation points fall between and inside many chunks.
    let config = RecorderConfig {
        chunk_size_bytes: 8 * 1024,
        ..big_queue()
    };
    let msgs = messages(4_000, 12);
    let (_, bytes) = record_in_memory(&msgs, config);
    let full = McapReader::from_bytes(bytes.clone())
        .read_recovering()
        .messages
        .len();
    assert_eq!(full, msgs.len());
    let mut prefix_lengths = Vec::new();
    for k in 0..=60 {
        let cut = bytes.len() * k / 61 + k; // spread over the file, not on a round boundary
        let rec =
            McapReader::from_bytes(bytes[..cut.min(bytes.len() - 1)].to_vec()).read_recovering();
        assert!(rec.truncated.is_some(), "cut at {cut} not reported");
        assert!(rec.undecodable.is_empty());
        assert_is_prefix(&rec.messages, &msgs);
        prefix_lengths.push(rec.messages.len());
    }
    // More of the file gives more messages, and most cuts keep something.
    assert!(
        prefix_lengths.windows(2).all(|w| w[0] <= w[1]),
        "{prefix_lengths:?}"
    );
    assert!(prefix_lengths[30] > 1_000, "{prefix_lengths:?}");
    assert!(
        *prefix_lengths.last().unwrap() > 3_500,
        "{prefix_lengths:?}"
    );
}

#[test]
fn dropping_the_recorder_still_writes_a_complete_file() {
    let msgs = messages(100, 13);
    let rec = Recorder::new(
        Cursor::new(Vec::new()),
        &session(),
        &metadata(),
        big_queue(),
    )
    .unwrap();
    let handle = rec.handle();
    for &(t, m) in &msgs {
        assert!(handle.push(t, m));
    }
    let dir = temp_dir("drop");
    let path = dir.join("drop.mcap");
    let file_rec = Recorder::create(&path, &session(), &metadata(), big_queue()).unwrap();
    for &(t, m) in &msgs {
        assert!(file_rec.push(t, m));
    }
    drop(file_rec);
    drop(rec);
    let bytes = std::fs::read(&path).unwrap();
    check_summary(&bytes, 100);
    let all = McapReader::open(&path).unwrap().read_recovering();
    assert!(all.truncated.is_none());
    assert_is_prefix(&all.messages, &msgs);
    assert_eq!(all.messages.len(), 100);
    std::fs::remove_dir_all(dir).unwrap();
}

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("teleop-rec-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A stream whose writes wait while the gate is closed: a stalled disk.
#[derive(Clone)]
struct Gate {
    inner: Arc<(Mutex<bool>, Condvar)>,
    data: Arc<Mutex<Cursor<Vec<u8>>>>,
}

impl Gate {
    fn new() -> Self {
        Self {
            inner: Arc::new((Mutex::new(true), Condvar::new())),
            data: Arc::new(Mutex::new(Cursor::new(Vec::new()))),
        }
    }
    fn set_open(&self, open: bool) {
        *self.inner.0.lock().unwrap() = open;
        self.inner.1.notify_all();
    }
    fn wait_open(&self) {
        let mut open = self.inner.0.lock().unwrap();
        while !*open {
            open = self.inner.1.wait(open).unwrap();
        }
    }
}

impl Write for Gate {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.wait_open();
        self.data.lock().unwrap().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.wait_open();
        Ok(())
    }
}

impl Seek for Gate {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.wait_open();
        self.data.lock().unwrap().seek(pos)
    }
}

#[test]
fn full_queue_drops_and_counts_without_blocking() {
    let gate = Gate::new();
    let config = RecorderConfig {
        queue_capacity: 64,
        chunk_size_bytes: 4 * 1024,
        ..RecorderConfig::default()
    };
    let rec = Recorder::new(gate.clone(), &session(), &metadata(), config).unwrap();
    gate.set_open(false); // the disk stalls
    let msgs = messages(50_000, 14);
    let start = Instant::now();
    let accepted = msgs.iter().filter(|&&(t, m)| rec.push(t, m)).count() as u64;
    let push_time = start.elapsed();
    // The writer is stuck, yet pushing went on: 50,000 pushes in far less than a second.
    assert!(push_time < Duration::from_millis(500), "{push_time:?}");
    let dropped = rec.dropped();
    assert!(dropped > 0);
    assert_eq!(accepted + dropped, 50_000);
    gate.set_open(true);
    let (stats, out) = rec.finish_into_inner().unwrap();
    assert_eq!(
        stats,
        RecorderStats {
            written: accepted,
            dropped
        }
    );
    let bytes = out.data.lock().unwrap().get_ref().clone();
    let all = McapReader::from_bytes(bytes).read_recovering();
    assert_eq!(all.messages.len() as u64, accepted);
    check_metadata(&all, accepted, dropped);
}

/// Environment variable that turns `child_recording_process` into the killed child.
const CHILD_ENV: &str = "TELEOP_RECORDER_CHILD_PATH";

#[test]
#[ignore = "entry point of the child process of killed_process_loses_at_most_about_a_second"]
fn child_recording_process() {
    let Ok(path) = std::env::var(CHILD_ENV) else {
        return;
    };
    let config = RecorderConfig {
        flush_interval: Duration::from_millis(500),
        ..RecorderConfig::default()
    };
    let rec = Recorder::create(path, &session(), &metadata(), config).unwrap();
    let start = Instant::now();
    let f = Axes::from_slice(&[0.5, -0.5, 1.0]).unwrap();
    let mut out = std::io::stdout().lock();
    // A 1 kHz loop, for at most a minute if nobody kills it.
    for seq in 1..=60_000u64 {
        let t = start.elapsed().as_nanos() as u64;
        let cmd = SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: session(),
            seq,
            send_time_ns: t,
            mode: CommandMode::Engage,
            f_sa: f,
        };
        rec.push(t, cmd);
        if seq % 50 == 0 {
            writeln!(out, "pushed {seq} {t}").unwrap();
            out.flush().unwrap();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn killed_process_loses_at_most_about_a_second() {
    let dir = temp_dir("kill");
    let path = dir.join("killed.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_recording_process",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let (mut last_seq, mut last_t) = (0u64, 0u64);
    // Let it record about two and a half seconds, then SIGKILL it.
    while last_t < 2_500_000_000 {
        let line = lines.next().expect("child ended early").unwrap();
        let mut parts = line.split_whitespace();
        if parts.next() == Some("pushed") {
            last_seq = parts.next().unwrap().parse().unwrap();
            last_t = parts.next().unwrap().parse().unwrap();
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();

    let rec = McapReader::open(&path).unwrap().read_recovering();
    assert!(rec.truncated.is_some(), "a killed recording has no summary");
    assert!(rec.metadata_named(METADATA_NAME).is_some());
    let seqs: Vec<u64> = rec
        .messages
        .iter()
        .map(|m| match m.message {
            Message::SlaveCommand(c) => c.seq,
            _ => panic!("unexpected message"),
        })
        .collect();
    assert!(!seqs.is_empty());
    assert_eq!(
        seqs,
        (1..=seqs.len() as u64).collect::<Vec<_>>(),
        "a gap-free prefix"
    );
    let last = rec.messages.last().unwrap();
    let lost_s = last_t.saturating_sub(last.log_time_ns) as f64 * 1e-9;
    println!(
        "killed after seq {last_seq}; recovered {} records, lost the last {lost_s:.3} s",
        seqs.len()
    );
    assert!(lost_s <= 1.0, "lost {lost_s} s of records");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn pushes_after_finish_are_dropped_and_counted() {
    let rec = Recorder::new(
        Cursor::new(Vec::new()),
        &session(),
        &metadata(),
        big_queue(),
    )
    .unwrap();
    let handle = rec.handle();
    let msgs = messages(10, 15);
    assert!(handle.push(msgs[0].0, msgs[0].1));
    let stats = rec.finish().unwrap();
    assert_eq!(
        stats,
        RecorderStats {
            written: 1,
            dropped: 0
        }
    );
    assert!(!handle.push(msgs[1].0, msgs[1].1));
    assert!(!handle.try_push(recorder::Record {
        log_time_ns: 1,
        message: msgs[2].1
    }));
    assert_eq!(handle.dropped(), 1);
}

/// A stream that fails every write after the first `budget` bytes: a full or failing disk.
struct FailAfter {
    inner: Cursor<Vec<u8>>,
    budget: usize,
}

impl Write for FailAfter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.inner.get_ref().len() + buf.len() > self.budget {
            return Err(std::io::Error::other("disk full"));
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for FailAfter {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[test]
fn a_failing_disk_is_reported_and_never_blocks_the_loop() {
    let out = FailAfter {
        inner: Cursor::new(Vec::new()),
        budget: 20_000,
    };
    let config = RecorderConfig {
        queue_capacity: 256,
        chunk_size_bytes: 2048,
        ..RecorderConfig::default()
    };
    let rec = Recorder::new(out, &session(), &metadata(), config).unwrap();
    let msgs = messages(20_000, 16);
    let start = Instant::now();
    for &(t, m) in &msgs {
        rec.push(t, m);
    }
    assert!(start.elapsed() < Duration::from_millis(500));
    let deadline = Instant::now() + Duration::from_secs(10);
    while !rec.failed() && Instant::now() < deadline {
        std::thread::yield_now();
    }
    assert!(rec.failed(), "the writer should have hit the write error");
    let err = rec.finish().unwrap_err();
    assert!(matches!(err, ProtocolError::Mcap(_)), "{err}");
    let mut chain = Vec::new();
    let mut cause: Option<&dyn std::error::Error> = Some(&err);
    while let Some(c) = cause {
        chain.push(c.to_string());
        cause = c.source();
    }
    assert!(chain.iter().any(|c| c.contains("disk full")), "{chain:?}");
}

#[test]
fn corrupted_recordings_do_not_panic_the_reader() {
    let msgs = messages(300, 17);
    let config = RecorderConfig {
        chunk_size_bytes: 2048,
        ..big_queue()
    };
    let (_, bytes) = record_in_memory(&msgs, config);
    let mut r = common::rng(18);
    // Damaged lengths inside chunks once made the mcap crate's own stream reader try to
    // allocate exabytes and abort; the reader bounds every record by MAX_RECORD_LEN.
    let mut kept_most = 0;
    for _ in 0..3_000 {
        let mut b = bytes.clone();
        for _ in 0..4 {
            common::mutate(&mut r, &mut b);
        }
        let rec = McapReader::from_bytes(b).read_recovering();
        assert!(rec.messages.len() <= msgs.len());
        kept_most += usize::from(rec.messages.len() >= 150);
    }
    // Damage mostly costs the rest of the file, not all of it.
    assert!(kept_most > 300, "{kept_most}");
}

/// Emits a slave plot message for every tenth record, numbered by the records seen.
struct EveryTenth(u64);

impl recorder::Derive for EveryTenth {
    fn fold(&mut self, r: &recorder::Record) -> Option<(u64, Plot)> {
        self.0 += 1;
        self.0.is_multiple_of(10).then(|| {
            let plot = SlavePlot {
                t_s: self.0 as f64,
                seq: self.0,
                x_s: vec![0.5, -0.25],
                f_e: vec![],
                f_sa_applied: vec![1.0],
                command_age_ms: None,
                mode: "Engaged".into(),
                fault: String::new(),
                energy_in_j: 0.5,
                energy_out_j: 0.25,
                energy_dissipated_j: 0.0,
            };
            (r.log_time_ns, Plot::Slave(plot))
        })
    }
}

/// A recording with a plot channel (what the sites write for the live view's layout): the
/// channel is there with its ros2msg schema and every plot message, the stats count them, and
/// the reader passes over them — it returns exactly the records, as without plots.
#[test]
fn a_plot_channel_is_recorded_beside_the_records_and_the_reader_passes_over_it() {
    let msgs = messages(1_000, 5);
    let rec = Recorder::start(
        Cursor::new(Vec::new()),
        &session(),
        &metadata(),
        big_queue(),
        Some(Box::new(EveryTenth(0))),
    )
    .unwrap();
    for &(t, m) in &msgs {
        assert!(rec.push(t, m));
    }
    let (stats, cursor) = rec.finish_into_inner().unwrap();
    assert_eq!(stats.written, 1_000);
    let bytes = cursor.into_inner();

    let reader = McapReader::from_bytes(bytes.clone());
    let read: Vec<RecordedMessage> = reader.messages().map(Result::unwrap).collect();
    assert_eq!(read.len(), msgs.len());
    assert_is_prefix(&read, &msgs);
    let all = reader.read_recovering();
    assert!(all.undecodable.is_empty(), "{:?}", all.undecodable);
    let s = all.metadata_named(STATS_METADATA_NAME).unwrap();
    assert_eq!(s["plots"], "100");

    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 1_100);
    let plot = summary
        .channels
        .values()
        .find(|c| c.topic == plot::SLAVE_TOPIC)
        .expect("the plot channel");
    assert_eq!(plot.message_encoding, "cdr");
    let schema = plot.schema.as_ref().unwrap();
    assert_eq!(schema.name, plot::SLAVE_SCHEMA_NAME);
    assert_eq!(schema.encoding, "ros2msg");
    assert_eq!(schema.data.as_ref(), plot::SLAVE_ROS2MSG.as_bytes());
}
