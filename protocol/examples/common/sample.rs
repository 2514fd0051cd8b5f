//! A sample recording with known content, for the interoperability check: every message type,
//! 1, 3 and 6 axes, a master state before any slave state, UTF-8 and empty reasons, a NaN.
//!
//! Next to the recording it writes `<recording>.json`: the expected content of every message in
//! the shape a ROS 2 decoder gives (enumerations as integers, `slave_state` as a list of 0 or 1,
//! NaN as the string `"NaN"`), the count per topic and the metadata.

use std::collections::BTreeMap;
use std::error::Error;
use std::path::Path;

use serde_json::{json, Value};
use teleop_protocol::*;

/// Session of the sample.
pub const SESSION: &str = "sample";

fn axes(v: &[f64]) -> Result<Axes, ProtocolError> {
    Axes::from_slice(v)
}

/// Deterministic, non-round values for tick `k`, axis `i`.
fn value(k: u64, i: usize, scale: f64) -> f64 {
    scale * ((k as f64) * 0.001 + (i as f64) * 0.25) - 0.125
}

fn series(k: u64, n: usize, scale: f64) -> Result<Axes, ProtocolError> {
    axes(&(0..n).map(|i| value(k, i, scale)).collect::<Vec<_>>())
}

/// One master tick `k` with `n` axes: the command sent, the master state, the slave state
/// received 600 µs after the command went out.
fn tick(
    session: SessionName,
    k: u64,
    n: usize,
    last_state: Option<SlaveState>,
) -> Result<[(u64, Message); 3], ProtocolError> {
    let t = k * 1_000_000;
    let energy = |scale: f64| PortEnergy {
        in_j: scale * k as f64,
        out_j: 0.5 * scale * k as f64,
        dissipated_j: 0.25 * scale * k as f64,
    };
    let cmd = SlaveCommand {
        passivity: if k.is_multiple_of(2) {
            Passivity::Control
        } else {
            Passivity::Observe
        },
        energy: energy(1e-3),
        session,
        seq: k,
        send_time_ns: t,
        mode: CommandMode::Engage,
        f_sa: series(k, n, 2.0)?,
    };
    let mut f_h = series(k, n, -1.0)?;
    if k == 30 {
        f_h.as_mut_slice()[0] = f64::NAN; // recorded as it was, read back as NaN
    }
    let master = MasterState {
        energy: energy(1e-3),
        session,
        seq: k,
        master_time_ns: t + 10,
        x_m: series(k, n, 0.1)?,
        f_h,
        f_ma: series(k, n, 40.0)?,
        mode: MasterMode::Engaged,
        slave_state: last_state,
        slave_state_age_ns: if last_state.is_some() { 400_000 } else { 0 },
        device: DeviceStatus::Ready,
        device_axis: 0,
        peer_alive: true,
        deadlines_skipped: 0,
        stopping: false,
    };
    let state = SlaveState {
        energy: energy(2e-3),
        session,
        seq: k + 1000,
        slave_time_ns: 5_000_000_000 + t,
        applied_cmd_seq: k,
        x_s: series(k, n, 0.01)?,
        v_s: series(k, n, -0.5)?,
        f_e: series(k, n, 3.0)?,
        f_sa_applied: series(k, n, 1.9)?,
        mode: SlaveMode::Engaged,
        fault: FaultCode::None,
    };
    Ok([
        (t, Message::SlaveCommand(cmd)),
        (t + 10, Message::MasterState(master)),
        (t + 600_000, Message::SlaveState(state)),
    ])
}

fn event(
    session: SessionName,
    site: &str,
    time_ns: u64,
    kind: EventKind,
    fault: FaultCode,
    reason: &str,
) -> Result<Message, ProtocolError> {
    Ok(Message::Event(Event {
        session,
        site: SiteName::new(site)?,
        time_ns,
        kind,
        fault,
        reason: Reason::truncated(reason),
    }))
}

/// The sample's records: `(log_time_ns, message)`. Three phases of 1, 3 and 6 axes, each an
/// event and 20 ticks; the first master state of each phase has no slave state yet.
pub fn messages() -> Result<Vec<(u64, Message)>, ProtocolError> {
    let session = SessionName::new(SESSION)?;
    let mut out = Vec::new();
    let mut k = 0u64;
    for (phase, n) in [1usize, 3, 6].into_iter().enumerate() {
        let reason = format!("idle -> engaged, {n} axes (phase {phase})");
        let t = k * 1_000_000;
        out.push((
            t,
            event(
                session,
                "master",
                t,
                EventKind::Transition,
                FaultCode::None,
                &reason,
            )?,
        ));
        let mut last_state = None;
        for _ in 0..20 {
            k += 1;
            let records = tick(session, k, n, last_state)?;
            if let (_, Message::SlaveState(s)) = records[2] {
                last_state = Some(s);
            }
            out.extend(records);
        }
    }
    let t = k * 1_000_000;
    let timeout = "no command for 50 ms — ramping f_sa to 0 (é, ü, ✓)";
    out.push((
        t + 1,
        event(
            session,
            "slave",
            7,
            EventKind::Fault,
            FaultCode::CommandTimeout,
            timeout,
        )?,
    ));
    out.push((
        t + 2,
        event(session, "slave", 8, EventKind::Warning, FaultCode::None, "")?,
    ));
    Ok(out)
}

/// The metadata the sample is written with.
pub fn metadata() -> RecordingMetadata {
    RecordingMetadata {
        controller_hash: "0123456789abcdef".repeat(4),
        configuration: "sample = true\nloop_hz = 1000".into(),
        host: "sample-host".into(),
        versions: format!("teleop-protocol {}", env!("CARGO_PKG_VERSION")),
        extra: BTreeMap::new(),
    }
}

fn floats(a: &Axes) -> Value {
    Value::Array(
        a.as_slice()
            .iter()
            .map(|x| {
                if x.is_finite() {
                    json!(x)
                } else {
                    json!(x.to_string())
                }
            })
            .collect(),
    )
}

fn slave_state_json(s: &SlaveState) -> Value {
    json!({
        "session": s.session.as_str(), "seq": s.seq, "slave_time_ns": s.slave_time_ns,
        "applied_cmd_seq": s.applied_cmd_seq, "x_s": floats(&s.x_s), "v_s": floats(&s.v_s),
        "f_e": floats(&s.f_e), "f_sa_applied": floats(&s.f_sa_applied),
        "mode": s.mode.to_u8(), "fault": s.fault.to_u8(),
        "energy_in_j": s.energy.in_j, "energy_out_j": s.energy.out_j,
        "energy_dissipated_j": s.energy.dissipated_j,
    })
}

/// A message in the shape a ROS 2 decoder returns it.
pub fn ros_json(m: &Message) -> Value {
    match m {
        Message::SlaveCommand(c) => json!({
            "session": c.session.as_str(), "seq": c.seq, "send_time_ns": c.send_time_ns,
            "mode": c.mode.to_u8(), "f_sa": floats(&c.f_sa),
            "passivity": c.passivity.to_u8(), "energy_in_j": c.energy.in_j,
            "energy_out_j": c.energy.out_j, "energy_dissipated_j": c.energy.dissipated_j,
        }),
        Message::SlaveState(s) => slave_state_json(s),
        Message::MasterState(s) => json!({
            "session": s.session.as_str(), "seq": s.seq, "master_time_ns": s.master_time_ns,
            "x_m": floats(&s.x_m), "f_h": floats(&s.f_h), "f_ma": floats(&s.f_ma),
            "mode": s.mode.to_u8(),
            "slave_state": s.slave_state.iter().map(slave_state_json).collect::<Vec<_>>(),
            "slave_state_age_ns": s.slave_state_age_ns,
            "device": s.device.to_u8(), "device_axis": s.device_axis,
            "peer_alive": s.peer_alive, "deadlines_skipped": s.deadlines_skipped,
            "stopping": s.stopping, "energy_in_j": s.energy.in_j,
            "energy_out_j": s.energy.out_j, "energy_dissipated_j": s.energy.dissipated_j,
        }),
        Message::Event(e) => json!({
            "session": e.session.as_str(), "site": e.site.as_str(), "time_ns": e.time_ns,
            "kind": e.kind.to_u8(), "fault": e.fault.to_u8(), "reason": e.reason.as_str(),
        }),
    }
}

/// The sidecar: expected messages per topic (in order), counts and metadata.
pub fn expected(msgs: &[(u64, Message)], session: &SessionName) -> Value {
    let mut topics: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for (t, m) in msgs {
        topics
            .entry(m.topic().key(session))
            .or_default()
            .push(json!({
                "log_time": t, "publish_time": m.stamp_ns(), "schema": m.schema_name(),
                "fields": ros_json(m),
            }));
    }
    let counts: BTreeMap<&String, usize> = topics.iter().map(|(k, v)| (k, v.len())).collect();
    json!({
        "total": msgs.len(),
        "counts": counts,
        "metadata": { "teleop": metadata().to_map(session) },
        "messages": topics,
    })
}

/// Writes the sample recording to `path` and its sidecar to `<path>.json`.
pub fn write(path: &Path) -> Result<RecorderStats, Box<dyn Error>> {
    let session = SessionName::new(SESSION)?;
    let msgs = messages()?;
    let rec = Recorder::create(path, &session, &metadata(), RecorderConfig::default())?;
    for &(t, m) in &msgs {
        if !rec.push(t, m) {
            return Err("recorder queue full while writing the sample".into());
        }
    }
    let stats = rec.finish()?;
    let mut sidecar = path.as_os_str().to_owned();
    sidecar.push(".json");
    std::fs::write(
        &sidecar,
        serde_json::to_string_pretty(&expected(&msgs, &session))?,
    )?;
    Ok(stats)
}
