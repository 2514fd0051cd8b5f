//! The streaming report (issue 16 §2) against an oracle written here: a master and a slave
//! recording written by teleop's recorder — jittered round trips, lost echoes, a slave that
//! echoes some commands late — and the report's numbers recomputed from the raw messages with
//! exact quantiles (sorted copies), hash-map joins and `teleop_synth`'s `Trace`. Counts, maxima
//! and the tracking metrics must agree exactly, quantiles within the histogram's 1/1024.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::HashMap;
use std::path::Path;

use teleop_protocol::*;
use teleop_synth::sim::Trace;
use teleop_tools::report::{compute, read_recording, write_report, MasterData, SlaveData};

/// A small deterministic generator (no dependency for a test's jitter).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

fn axes(v: f64) -> Axes {
    Axes::from_slice(&[v]).unwrap()
}

const T0: u64 = 1_700_000_000_000_000_000;
const TICKS: u64 = 20_000;

fn recorder(path: &Path, site: &str) -> Recorder<std::io::BufWriter<std::fs::File>> {
    let metadata = RecordingMetadata {
        extra: [
            ("n_p".to_owned(), "10".to_owned()),
            ("n_f".to_owned(), "40".to_owned()),
            ("site".to_owned(), site.to_owned()),
        ]
        .into(),
        ..RecordingMetadata::default()
    };
    let config = RecorderConfig {
        queue_capacity: 1 << 16,
        ..RecorderConfig::default()
    };
    Recorder::create(path, &SessionName::new("s").unwrap(), &metadata, config).unwrap()
}

fn push(rec: &Recorder<std::io::BufWriter<std::fs::File>>, t: u64, m: Message) {
    while !rec.push(t, m) {
        std::thread::yield_now();
    }
}

type Msgs = Vec<(u64, Message)>;

fn command(seq: u64, t: u64) -> Message {
    Message::SlaveCommand(SlaveCommand {
        passivity: teleop_protocol::Passivity::Observe,
        energy: teleop_protocol::PortEnergy::default(),
        session: SessionName::new("s").unwrap(),
        seq,
        send_time_ns: t,
        mode: CommandMode::Engage,
        f_sa: axes(0.0),
    })
}

/// The master's commands, one a tick (ticks 7000–7400 missing: a stalled loop; one period
/// 4 ms long), and when each reaches the slave (0.2–5 ms later), in arrival order.
fn commands(rng: &mut Lcg) -> (Msgs, Vec<(u64, u64)>) {
    let (mut sent, mut at_slave) = (Vec::new(), Vec::new());
    let mut time = T0;
    for seq in 1..=TICKS {
        time += if seq == 3000 { 4_000_000 } else { 1_000_000 };
        if (7000..7400).contains(&seq) {
            continue;
        }
        sent.push((time, command(seq, time)));
        at_slave.push((time + 200_000 + rng.next() % 4_800_000, seq));
    }
    at_slave.sort_unstable();
    (sent, at_slave)
}

/// The slave's recording (commands received, a state a tick echoing the newest command it
/// has) and the states that reach the master (0.2–5 ms later, 3 % lost), by arrival.
fn slave_states(rng: &mut Lcg, at_slave: &[(u64, u64)]) -> (Msgs, Vec<(u64, SlaveState)>) {
    let mut recorded: Msgs = at_slave
        .iter()
        .map(|(t, seq)| (*t, command(*seq, 0)))
        .collect();
    let (mut newest, mut next) = (0u64, 0usize);
    let mut to_master = Vec::new();
    for tick in 1..=(TICKS + 10) {
        let t = T0 + tick * 1_000_000 + 300_000;
        while next < at_slave.len() && at_slave[next].0 <= t {
            newest = newest.max(at_slave[next].1);
            next += 1;
        }
        let x = 0.01 * (tick as f64 * 1e-3).sin();
        let st = SlaveState {
            energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new("s").unwrap(),
            seq: tick,
            slave_time_ns: t,
            applied_cmd_seq: newest,
            x_s: axes(x / 10.0 + 1e-5 * (rng.next() % 100) as f64),
            v_s: axes(0.0),
            f_e: axes(if x > 0.007 { 100.0 * (x - 0.007) } else { 0.0 }),
            f_sa_applied: axes(0.0),
            mode: SlaveMode::Engaged,
            fault: FaultCode::None,
        };
        recorded.push((t, Message::SlaveState(st)));
        if rng.next() % 100 >= 3 {
            to_master.push((t + 200_000 + rng.next() % 4_800_000, st));
        }
    }
    to_master.sort_by_key(|(t, _)| *t);
    (recorded, to_master)
}

/// The master's states received and its tick states (each with the newest state received),
/// engaged from tick 100.
fn master_states(sent: &Msgs, received: &[(u64, SlaveState)]) -> Msgs {
    let mut out = Vec::new();
    let mut newest: Option<SlaveState> = None;
    let mut si = 0;
    for (t, msg) in sent {
        let Message::SlaveCommand(c) = msg else {
            continue;
        };
        while si < received.len() && received[si].0 <= *t {
            out.push((received[si].0, Message::SlaveState(received[si].1)));
            newest = Some(received[si].1);
            si += 1;
        }
        let f_e = newest.map_or(0.0, |s| s.f_e.as_slice()[0]);
        out.push((
            t + 50_000,
            Message::MasterState(MasterState {
                energy: teleop_protocol::PortEnergy::default(),
                session: SessionName::new("s").unwrap(),
                seq: c.seq,
                master_time_ns: *t,
                x_m: axes(0.01 * (c.seq as f64 * 1e-3).sin()),
                f_h: axes(0.0),
                f_ma: axes(40.0 * f_e + 0.01),
                mode: if c.seq < 100 {
                    MasterMode::Idle
                } else {
                    MasterMode::Engaged
                },
                slave_state: newest,
                slave_state_age_ns: 0,
                device: DeviceStatus::Ready,
                device_axis: 0,
                peer_alive: true,
                deadlines_skipped: 0,
                stopping: false,
            }),
        ));
    }
    out
}

fn transition(site: &str, reason: &str) -> Message {
    Message::Event(Event {
        session: SessionName::new("s").unwrap(),
        site: SiteName::new(site).unwrap(),
        time_ns: T0,
        kind: EventKind::Transition,
        fault: FaultCode::None,
        reason: Reason::truncated(reason),
    })
}

/// Writes both recordings (see the pieces above), each in log-time order.
fn write_pair(dir: &Path) {
    let mut rng = Lcg(7);
    let (sent, at_slave) = commands(&mut rng);
    let (mut slave, to_master) = slave_states(&mut rng, &at_slave);
    let mut master = master_states(&sent, &to_master);
    master.extend(sent);
    master.push((T0, transition("master", "Idle -> Engaged")));
    slave.push((T0, transition("slave", "idle -> engaged")));
    for (msgs, name) in [(master, "master"), (slave, "slave")] {
        let mut msgs = msgs;
        msgs.sort_by_key(|(t, _)| *t);
        let rec = recorder(&dir.join(format!("{name}.mcap")), name);
        for (t, m) in msgs {
            push(&rec, t, m);
        }
        rec.finish().unwrap();
    }
}

fn exact(mut v: Vec<f64>) -> (f64, f64, f64, u64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    (at(0.5), at(0.99), v[v.len() - 1], v.len() as u64)
}

/// First echo of each rising sequence number, joined with its command's time.
fn first_echoes(cmds: &[Logged<SlaveCommand>], states: &[Logged<SlaveState>]) -> HashMap<u64, u64> {
    let sent: HashMap<u64, u64> = cmds.iter().map(|c| (c.msg.seq, c.log_ns)).collect();
    let mut last = 0;
    let mut out = HashMap::new();
    for s in states {
        let seq = s.msg.applied_cmd_seq;
        if seq > last {
            last = seq;
            if let Some(t) = sent.get(&seq) {
                out.insert(seq, s.log_ns - t);
            }
        }
    }
    out
}

use teleop_tools::report::Logged;

/// The tracking metrics exactly as `Trace` computes them, and the message counts.
fn check_tracking_and_counts(report: &teleop_tools::report::Report, m: &MasterData) {
    let mut tr = Trace::default();
    for t in &m.ticks {
        if let (MasterMode::Engaged, Some(st)) = (t.msg.mode, t.msg.slave_state) {
            tr.x_m_m.push(t.msg.x_m.as_slice()[0]);
            tr.x_s_m.push(st.x_s.as_slice()[0]);
            tr.f_ma_n.push(t.msg.f_ma.as_slice()[0]);
            tr.f_e_n.push(st.f_e.as_slice()[0]);
        }
    }
    assert_eq!(
        report.position_tracking_rms_m,
        Some(tr.position_tracking_rms_m(10.0))
    );
    let scale = tr.force_scale_achieved(teleop_tools::report::MIN_CONTACT_N);
    assert!(scale.is_some_and(|s| s > 30.0), "{scale:?}");
    assert_eq!(report.force_scale_achieved, scale);
    assert_eq!(
        (report.commands_sent, report.states_received),
        (m.commands.len() as u64, m.states.len() as u64)
    );
}

fn close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= want.abs() / 1024.0,
        "{what}: {got} against the exact {want}"
    );
}

#[test]
fn the_streamed_report_agrees_with_an_exact_oracle() {
    let dir = std::env::temp_dir().join(format!("teleop-report-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_pair(&dir);
    let (report, files) = write_report(
        &dir.join("master.mcap"),
        Some(&dir.join("slave.mcap")),
        &dir,
    )
    .unwrap();
    assert_eq!(
        files.len(),
        9,
        "report.json and four plots as PNG and SVG: {files:?}"
    );

    let m = MasterData::from_recording(&read_recording(&dir.join("master.mcap")).unwrap());
    let s = SlaveData::from_recording(&read_recording(&dir.join("slave.mcap")).unwrap());
    // The in-memory path gives the same report.
    assert_eq!(compute(&m, Some(&s)).unwrap(), report);

    let rtt = first_echoes(&m.commands, &m.states);
    let dwell = first_echoes(&s.commands, &s.states);
    let (p50, p99, max, n) = exact(rtt.values().map(|v| *v as f64 * 1e-6).collect());
    assert_eq!((report.rtt_ms.count, report.rtt_ms.max), (n, max));
    close("rtt p50", report.rtt_ms.p50, p50);
    close("rtt p99", report.rtt_ms.p99, p99);
    let transport: Vec<f64> = rtt
        .iter()
        .filter_map(|(seq, r)| dwell.get(seq).map(|d| r.saturating_sub(*d) as f64 * 1e-6))
        .collect();
    let (p50, p99, max, n) = exact(transport);
    let t = report.transport_rtt_ms.unwrap();
    assert_eq!((t.count, t.max), (n, max));
    close("transport p50", t.p50, p50);
    close("transport p99", t.p99, p99);
    let side = report.slave.as_ref().unwrap();
    let (p50, _, max, n) = exact(dwell.values().map(|v| *v as f64 * 1e-3).collect());
    assert_eq!((side.dwell_us.count, side.dwell_us.max), (n, max));
    close("dwell p50", side.dwell_us.p50, p50);
    assert_eq!(
        (side.commands_received, side.states_sent),
        (s.commands.len() as u64, s.states.len() as u64)
    );

    let periods: Vec<f64> = m
        .ticks
        .windows(2)
        .map(|w| (w[1].msg.master_time_ns - w[0].msg.master_time_ns) as f64 * 1e-3)
        .collect();
    let (p50, p99, max, n) = exact(periods);
    assert_eq!(
        (report.loop_period_us.count, report.loop_period_us.max),
        (n, max)
    );
    assert!(
        max > 400_000.0,
        "the stalled stretch is in the periods: {max} µs"
    );
    close("period p50", report.loop_period_us.p50, p50);
    close("period p99", report.loop_period_us.p99, p99);
    assert_eq!(
        report.deadline_misses, 400,
        "the tick numbers' gap (no closing event)"
    );
    assert_eq!(report.deadline_misses_source, "tick gaps");

    check_tracking_and_counts(&report, &m);
    std::fs::remove_dir_all(&dir).ok();
}
