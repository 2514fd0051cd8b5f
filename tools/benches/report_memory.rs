//! What `master-site report` costs against a recording's length (issue 16 §2): peak resident
//! memory and wall time for a 10-second and a 10-minute session (or `-- MINUTES`), rounds
//! alternating, medians printed with their ratio.
//!
//! The recordings are written by teleop's own recorder, synthetic but shaped as a 1 kHz
//! master's: per tick a command, a slave state echoing the command sent 20 ticks before (a
//! 20 ms round trip, with a little jitter) and the master state carrying it, engaged, moving on
//! a sine into a wall; a few events and the loop's closing line. Each measurement is the
//! tools' binary (`teleop-tools report`, which `master-site report` execs) in a child process of its own: this bench re-runs itself with
//! `--measure`, which runs the report and prints `getrusage(RUSAGE_CHILDREN)`'s peak RSS of
//! that one child.
//!
//! `cargo bench -p teleop-tools --bench report_memory [-- MINUTES]`
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use teleop_protocol::*;

const RTT_TICKS: u64 = 20;

fn axes(v: f64) -> Axes {
    Axes::from_slice(&[v]).unwrap()
}

fn event(session: &SessionName, t: u64, reason: &str) -> Event {
    Event {
        session: *session,
        site: SiteName::new("master").unwrap(),
        time_ns: t,
        kind: EventKind::Transition,
        fault: FaultCode::None,
        reason: Reason::truncated(reason),
    }
}

/// A synthetic master recording of `seconds` at 1 kHz (see the module documentation).
fn write_recording(path: &Path, seconds: u64) {
    let session = SessionName::new("bench").unwrap();
    let metadata = RecordingMetadata {
        controller_hash: "ab".repeat(32),
        extra: [
            ("n_p".to_owned(), "10".to_owned()),
            ("n_f".to_owned(), "40".to_owned()),
        ]
        .into(),
        ..RecordingMetadata::default()
    };
    let config = RecorderConfig {
        queue_capacity: 1 << 16,
        ..RecorderConfig::default()
    };
    let rec = Recorder::create(path, &session, &metadata, config).unwrap();
    let push = |t: u64, m: Message| {
        while !rec.push(t, m) {
            std::thread::yield_now(); // the writer thread is behind: wait, drop nothing
        }
    };
    let t0 = 1_700_000_000_000_000_000u64;
    push(t0, Message::Event(event(&session, t0, "Idle -> Engaged")));
    let ticks = seconds * 1000;
    for seq in 1..=ticks {
        let t = t0 + seq * 1_000_000;
        let x = 0.01 * (seq as f64 * 1e-3).sin();
        let f_e = if x > 0.008 { 300.0 * (x - 0.008) } else { 0.0 };
        push(
            t,
            Message::SlaveCommand(SlaveCommand {
                passivity: teleop_protocol::Passivity::Observe,
                energy: teleop_protocol::PortEnergy::default(),
                session,
                seq,
                send_time_ns: t,
                mode: CommandMode::Engage,
                f_sa: axes(-2.0 * x),
            }),
        );
        let state = SlaveState {
            energy: teleop_protocol::PortEnergy::default(),
            session,
            seq,
            slave_time_ns: t,
            applied_cmd_seq: seq.saturating_sub(RTT_TICKS),
            x_s: axes(x / 10.0),
            v_s: axes(0.0),
            f_e: axes(f_e),
            f_sa_applied: axes(-2.0 * x),
            mode: SlaveMode::Engaged,
            fault: FaultCode::None,
        };
        push(t + 200_000 + (seq % 7) * 10_000, Message::SlaveState(state));
        push(
            t + 50_000,
            Message::MasterState(MasterState {
                energy: teleop_protocol::PortEnergy::default(),
                session,
                seq,
                master_time_ns: t,
                x_m: axes(x),
                f_h: axes(0.0),
                f_ma: axes(40.0 * f_e),
                mode: MasterMode::Engaged,
                slave_state: Some(state),
                slave_state_age_ns: 200_000,
                device: DeviceStatus::Ready,
                device_axis: 0,
                peer_alive: true,
                deadlines_skipped: 0,
                stopping: false,
            }),
        );
    }
    let end = t0 + (ticks + 1) * 1_000_000;
    let closing = format!("stopped (duration): ticks={ticks} deadline_misses=0");
    push(end, Message::Event(event(&session, end, &closing)));
    rec.finish().unwrap();
}

/// Child mode: runs `args` and prints the peak RSS (KiB) of that one child.
fn measure(args: &[String]) {
    let status = Command::new(&args[0]).args(&args[1..]).status().unwrap();
    assert!(status.success(), "{args:?}: {status}");
    let usage =
        nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN).unwrap();
    println!("{}", usage.max_rss());
}

/// Peak RSS (KiB) and wall time (s) of `master-site report` on `mcap`.
fn report_cost(mcap: &Path, out: &Path) -> (u64, f64) {
    let bin = env!("CARGO_BIN_EXE_teleop-tools");
    let start = Instant::now();
    let o = Command::new(std::env::current_exe().unwrap())
        .arg("--measure")
        .arg(bin)
        .arg("report")
        .arg(mcap)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let wall = start.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let kib = text
        .lines()
        .last()
        .and_then(|l| l.trim().parse().ok())
        .unwrap();
    (kib, wall)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--measure") {
        measure(&args[1..]);
        return;
    }
    let minutes = args
        .iter()
        .find_map(|a| a.parse::<u64>().ok())
        .unwrap_or(10);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report_memory");
    std::fs::create_dir_all(&dir).unwrap();
    let lengths = [
        ("short", 10u64),
        ("mid", minutes * 12),
        ("long", minutes * 60),
    ];
    let mut files = Vec::new();
    for (name, seconds) in lengths {
        let path = dir.join(format!("{name}.mcap"));
        let t = Instant::now();
        write_recording(&path, seconds);
        let mb = std::fs::metadata(&path).unwrap().len() as f64 / 1e6;
        println!(
            "{name}: {seconds} s at 1 kHz, {mb:.1} MB written in {:.1} s",
            t.elapsed().as_secs_f64()
        );
        files.push((name, seconds, path));
    }
    let mut results: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); files.len()];
    for round in 1..=3 {
        for (i, (name, _, path)) in files.iter().enumerate() {
            let (kib, wall) = report_cost(path, &dir.join(format!("{name}-out")));
            println!(
                "round {round} {name:>5}: peak RSS {:.1} MiB, {wall:.2} s",
                kib as f64 / 1024.0
            );
            results[i].0.push(kib as f64);
            results[i].1.push(wall);
        }
    }
    let rss: Vec<f64> = results
        .iter()
        .map(|r| median(r.0.clone()) / 1024.0)
        .collect();
    let wall: Vec<f64> = results.iter().map(|r| median(r.1.clone())).collect();
    let len: Vec<f64> = files.iter().map(|f| f.1 as f64).collect();
    println!(
        "medians of 3: peak RSS {:.1} / {:.1} / {:.1} MiB for {} / {} / {} s: long against \
         short {:.3}",
        rss[0],
        rss[1],
        rss[2],
        files[0].1,
        files[1].1,
        files[2].1,
        rss[2] / rss[0],
    );
    println!(
        "wall {:.2} / {:.2} / {:.2} s; per recorded second: {:.1} µs from short to mid, {:.1} µs \
         from mid to long (linear: equal)",
        wall[0],
        wall[1],
        wall[2],
        (wall[1] - wall[0]) / (len[1] - len[0]) * 1e6,
        (wall[2] - wall[1]) / (len[2] - len[1]) * 1e6,
    );
}
