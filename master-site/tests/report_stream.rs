//! The streaming report (issue 16 §2) against an oracle written here: a master and a slave
//! recording written by teleop's recorder — jittered round trips, lost echoes, a slave that
//! echoes some commands late — and the report's numbers recomputed from the raw messages with
//! exact quantiles (sorted copies), hash-map joins and `teleop_synth`'s `Trace`. Counts, maxima
//! and the tracking metrics must agree exactly, quantiles within the histogram's 1/1024.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::HashMap;
use std::path::Path;

use master_site::report::{compute, read_recording, write_report, MasterData, SlaveData};
use teleop_protocol::*;
use teleop_synth::sim::Trace;

/// A small deterministic generator (no dependency for a test's jitter).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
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

/// Writes both recordings: each master tick a command and a master state; the slave receives
/// each command after 0.2–5 ms, and each slave tick's state echoes the newest command it has,
/// reaching the master 0.2–5 ms later unless lost (3 %). Ticks 7000–7400 of the master are
/// missing (a stalled loop), one period is 4 ms long.
fn write_pair(dir: &Path) {
    let session = SessionName::new("s").unwrap();
    let (m, s) = (
        recorder(&dir.join("master.mcap"), "master"),
        recorder(&dir.join("slave.mcap"), "slave"),
    );
    let mut rng = Lcg(7);
    // Events of each site (filtered by site in the report).
    let ev = |site: &str, t: u64, reason: &str| Event {
        session: session.clone(),
        site: SiteName::new(site).unwrap(),
        time_ns: t,
        kind: EventKind::Transition,
        fault: FaultCode::None,
        reason: Reason::truncated(reason),
    };
    push(&m, T0, Message::Event(ev("master", T0, "Idle -> Engaged")));
    push(&s, T0, Message::Event(ev("slave", T0, "idle -> engaged")));
    // (arrival at the slave, seq) of every command, in arrival order.
    let mut at_slave = Vec::new();
    let mut master_msgs: Vec<(u64, Message)> = Vec::new();
    let mut slave_msgs: Vec<(u64, Message)> = Vec::new();
    let mut time = T0;
    for seq in 1..=TICKS {
        time += if seq == 3000 { 4_000_000 } else { 1_000_000 };
        if (7000..7400).contains(&seq) {
            continue;
        }
        master_msgs.push((
            time,
            Message::SlaveCommand(SlaveCommand {
                session: session.clone(),
                seq,
                send_time_ns: time,
                mode: CommandMode::Engage,
                f_sa: axes(0.0),
            }),
        ));
        at_slave.push((time + 200_000 + rng.next() % 4_800_000, seq, time));
    }
    at_slave.sort_unstable();
    for (arrive, seq, _) in &at_slave {
        slave_msgs.push((
            *arrive,
            Message::SlaveCommand(SlaveCommand {
                session: session.clone(),
                seq: *seq,
                send_time_ns: 0,
                mode: CommandMode::Engage,
                f_sa: axes(0.0),
            }),
        ));
    }
    // The slave's ticks: each echoes the highest seq arrived so far.
    let (mut newest, mut next) = (0u64, 0usize);
    let mut states_at_master: Vec<(u64, SlaveState)> = Vec::new();
    for tick in 1..=(TICKS + 10) {
        let t = T0 + tick * 1_000_000 + 300_000;
        while next < at_slave.len() && at_slave[next].0 <= t {
            newest = newest.max(at_slave[next].1);
            next += 1;
        }
        let x = 0.01 * (tick as f64 * 1e-3).sin();
        let st = SlaveState {
            session: session.clone(),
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
        slave_msgs.push((t, Message::SlaveState(st)));
        if rng.next() % 100 >= 3 {
            states_at_master.push((t + 200_000 + rng.next() % 4_800_000, st));
        }
    }
    states_at_master.sort_by_key(|(t, _)| *t);
    let mut newest_state: Option<SlaveState> = None;
    let mut si = 0;
    let commands: Vec<(u64, u64)> = master_msgs
        .iter()
        .map(|(t, msg)| match msg {
            Message::SlaveCommand(c) => (c.seq, *t),
            _ => unreachable!(),
        })
        .collect();
    for (seq, t) in commands {
        while si < states_at_master.len() && states_at_master[si].0 <= t {
            master_msgs.push((states_at_master[si].0, Message::SlaveState(states_at_master[si].1)));
            newest_state = Some(states_at_master[si].1);
            si += 1;
        }
        let x_m = 0.01 * (seq as f64 * 1e-3).sin();
        let f_e = newest_state.map_or(0.0, |s| s.f_e.as_slice()[0]);
        master_msgs.push((
            t + 50_000,
            Message::MasterState(MasterState {
                session: session.clone(),
                seq,
                master_time_ns: t,
                x_m: axes(x_m),
                f_h: axes(0.0),
                f_ma: axes(40.0 * f_e + 0.01),
                mode: if seq < 100 {
                    MasterMode::Idle
                } else {
                    MasterMode::Engaged
                },
                slave_state: newest_state,
                slave_state_age_ns: 0,
                device: DeviceStatus::Ready,
                device_axis: 0,
                peer_alive: true,
                deadlines_skipped: 0,
                stopping: false,
            }),
        ));
    }
    master_msgs.sort_by_key(|(t, _)| *t);
    slave_msgs.sort_by_key(|(t, _)| *t);
    for (t, msg) in master_msgs {
        push(&m, t, msg);
    }
    for (t, msg) in slave_msgs {
        push(&s, t, msg);
    }
    m.finish().unwrap();
    s.finish().unwrap();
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

use master_site::report::Logged;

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
    let (report, files) =
        write_report(&dir.join("master.mcap"), Some(&dir.join("slave.mcap")), &dir).unwrap();
    assert_eq!(files.len(), 9, "report.json and four plots as PNG and SVG: {files:?}");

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
    assert_eq!((report.loop_period_us.count, report.loop_period_us.max), (n, max));
    assert!(max > 400_000.0, "the stalled stretch is in the periods: {max} µs");
    close("period p50", report.loop_period_us.p50, p50);
    close("period p99", report.loop_period_us.p99, p99);
    assert_eq!(report.deadline_misses, 400, "the tick numbers' gap (no closing event)");
    assert_eq!(report.deadline_misses_source, "tick gaps");

    let mut tr = Trace::default();
    for t in &m.ticks {
        if let (MasterMode::Engaged, Some(st)) = (t.msg.mode, t.msg.slave_state) {
            tr.x_m_m.push(t.msg.x_m.as_slice()[0]);
            tr.x_s_m.push(st.x_s.as_slice()[0]);
            tr.f_ma_n.push(t.msg.f_ma.as_slice()[0]);
            tr.f_e_n.push(st.f_e.as_slice()[0]);
        }
    }
    assert_eq!(report.position_tracking_rms_m, Some(tr.position_tracking_rms_m(10.0)));
    let scale = tr.force_scale_achieved(master_site::report::MIN_CONTACT_N);
    assert!(scale.is_some_and(|s| s > 30.0), "{scale:?}");
    assert_eq!(report.force_scale_achieved, scale);
    assert_eq!(
        (report.commands_sent, report.states_received),
        (m.commands.len() as u64, m.states.len() as u64)
    );
    std::fs::remove_dir_all(&dir).ok();
}
