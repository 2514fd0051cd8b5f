//! The numbers of a report; see the module above for where each comes from.

use std::collections::{BTreeMap, HashMap};

use anyhow::Result;
use serde::Serialize;
use teleop_protocol::{EventKind, FaultCode, MasterMode, SlaveMode};
use teleop_synth::sim::Trace;

use super::extract::{MasterData, SlaveData};
use crate::safety::{RELEASED, SLAVE_SAFE};
use crate::stats::exact_quantiles;

/// Contact threshold for the force-scale fit, N: below it the slave is taken as in free space
/// (the demo's contact forces are tens of mN: n_f = 40 turns them into about a newton).
pub const MIN_CONTACT_N: f64 = 0.002;

/// p50, p99 and max of a sample (and how many), in the unit its name says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// Number of samples.
    pub count: u64,
}

impl Spread {
    /// From samples.
    pub fn of(values: &[f64]) -> Self {
        let q = exact_quantiles(values);
        Self {
            p50: q.p50,
            p99: q.p99,
            max: q.max,
            count: q.count,
        }
    }
}

/// The slave's side, from its recording.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SlaveSide {
    /// Commands the slave received.
    pub commands_received: u64,
    /// States the slave sent.
    pub states_sent: u64,
    /// Time from receiving a command to sending the first state that echoes it, µs (slave
    /// clock): the part of the round trip spent waiting for the slave's tick.
    pub dwell_us: Spread,
    /// Rejected commands by reason, from the slave's events.
    pub rejected_by_reason: BTreeMap<String, u64>,
    /// Device faults (`FaultCode::Device`: a device on the UDP link silent, faulted or not
    /// ready), from the slave's events.
    pub device_faults: u64,
}

/// The report of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// Round-trip time (command sent → first state echoing it received, master clock), ms.
    pub rtt_ms: Spread,
    /// Round trip less the slave's dwell: the two network crossings and the stacks, ms (needs
    /// the slave's recording).
    pub transport_rtt_ms: Option<Spread>,
    /// Master loop period (tick to tick), µs.
    pub loop_period_us: Spread,
    /// Deadlines the master loop missed.
    pub deadline_misses: u64,
    /// Where `deadline_misses` came from: `loop` (its closing event) or `tick gaps`.
    pub deadline_misses_source: String,
    /// Of the misses, those while the loop's thread was kept from running — the machine's,
    /// not the loop's work (`teleop_site::ticker`); from the loop's closing event, `None` in
    /// recordings without it.
    pub deadline_misses_not_running: Option<u64>,
    /// Commands in the master's recording.
    pub commands_sent: u64,
    /// Slave states in the master's recording.
    pub states_received: u64,
    /// Messages rejected: commands by the slave, plus states by the master.
    pub rejected_messages: u64,
    /// Times the slave's watchdog put it in safe mode (from the slave's events; without its
    /// recording, entries into safe mode for `CommandTimeout` in the states received).
    pub watchdog_trips: u64,
    /// RMS of x_m − n_p·x_s over the engaged ticks, m (x_s as the master received it).
    pub position_tracking_rms_m: Option<f64>,
    /// Least-squares slope of f_ma against f_e in contact (the design asks for n_f).
    pub force_scale_achieved: Option<f64>,
    /// Motion scaling the controller was designed for.
    pub n_p: f64,
    /// Force scaling the controller was designed for.
    pub n_f: f64,
    /// The controller that ran.
    pub controller: String,
    /// How the sites were linked (the demo notes it: direct, or linkem with its delay).
    pub link: String,
    /// Its content hash.
    pub controller_hash: String,
    /// Time from the first to the last master tick, s.
    pub duration_s: f64,
    /// Time spent engaged, s.
    pub engaged_s: f64,
    /// Times the master left Engaged for a fault (stale state, peer lost, slave safe,
    /// divergence, its own device).
    pub master_faults: u64,
    /// Of those, its device's (`FaultCode::Device`: a master device on the UDP link silent,
    /// faulted or outside its workspace).
    pub master_device_faults: u64,
    /// Times the operator released the master device's enable while engaged (fades, not
    /// faults).
    pub enable_releases: u64,
    /// Times the master's divergence detector caught the closed loop diverging (its
    /// transitions into Fading with fault `Divergence`); each stopped the run.
    pub divergence_trips: u64,
    /// The slave's side, when its recording was given.
    pub slave: Option<SlaveSide>,
    /// Whether a recording ended early (killed process), per site.
    pub truncated: BTreeMap<String, String>,
}

fn round_trips(m: &MasterData) -> Vec<(u64, u64)> {
    let sent: HashMap<u64, u64> = m.commands.iter().map(|c| (c.msg.seq, c.log_ns)).collect();
    let mut last = 0;
    let mut out = Vec::new();
    for s in &m.states {
        let seq = s.msg.applied_cmd_seq;
        if seq == 0 || seq <= last {
            continue;
        }
        last = seq;
        if let Some(t) = sent.get(&seq) {
            out.push((seq, s.log_ns.saturating_sub(*t)));
        }
    }
    out
}

fn dwell_ns(s: &SlaveData) -> HashMap<u64, u64> {
    let recv: HashMap<u64, u64> = s.commands.iter().map(|c| (c.msg.seq, c.log_ns)).collect();
    let mut last = 0;
    let mut out = HashMap::new();
    for st in &s.states {
        let seq = st.msg.applied_cmd_seq;
        if seq == 0 || seq <= last {
            continue;
        }
        last = seq;
        if let Some(t) = recv.get(&seq) {
            out.insert(seq, st.log_ns.saturating_sub(*t));
        }
    }
    out
}

/// The value of `key=` in an event reason such as `stopped: ticks=5000 deadline_misses=0`.
pub fn reason_field(reason: &str, key: &str) -> Option<u64> {
    reason.split_whitespace().find_map(|w| {
        w.strip_prefix(key)?
            .strip_prefix('=')?
            .trim_end_matches(',')
            .parse()
            .ok()
    })
}

fn deadline_misses(m: &MasterData) -> (u64, String) {
    let from_loop = m
        .events
        .iter()
        .rev()
        .find_map(|e| reason_field(e.msg.reason.as_str(), "deadline_misses"));
    if let Some(n) = from_loop {
        return (n, "loop".into());
    }
    let gaps = m
        .ticks
        .windows(2)
        .map(|w| w[1].msg.seq.saturating_sub(w[0].msg.seq).saturating_sub(1))
        .sum();
    (gaps, "tick gaps".into())
}

fn tracking(m: &MasterData, n_p: f64) -> (Option<f64>, Option<f64>, f64) {
    let mut tr = Trace::default();
    let mut engaged_ticks = 0u64;
    for t in &m.ticks {
        let (MasterMode::Engaged, Some(s)) = (t.msg.mode, t.msg.slave_state) else {
            continue;
        };
        engaged_ticks += 1;
        let axes = t.msg.x_m.as_slice().iter().zip(t.msg.f_ma.as_slice());
        for (i, (x_m, f_ma)) in axes.enumerate() {
            let x_s = s.x_s.as_slice().get(i).copied().unwrap_or(f64::NAN);
            let f_e = s.f_e.as_slice().get(i).copied().unwrap_or(f64::NAN);
            tr.x_m_m.push(*x_m);
            tr.x_s_m.push(x_s);
            tr.f_ma_n.push(*f_ma);
            tr.f_e_n.push(f_e);
        }
    }
    let period_s = median_period_s(m);
    let engaged_s = engaged_ticks as f64 * period_s;
    if tr.x_m_m.is_empty() {
        return (None, None, 0.0);
    }
    let rms = tr.position_tracking_rms_m(n_p);
    (
        rms.is_finite().then_some(rms),
        tr.force_scale_achieved(MIN_CONTACT_N),
        engaged_s,
    )
}

fn periods_ns(m: &MasterData) -> Vec<f64> {
    m.ticks
        .windows(2)
        .map(|w| {
            w[1].msg
                .master_time_ns
                .saturating_sub(w[0].msg.master_time_ns) as f64
        })
        .collect()
}

fn median_period_s(m: &MasterData) -> f64 {
    Spread::of(&periods_ns(m)).p50 * 1e-9
}

fn watchdog_trips(states: &[super::extract::Logged<teleop_protocol::SlaveState>]) -> u64 {
    let mut trips = 0;
    let mut prev: Option<(SlaveMode, FaultCode)> = None;
    for s in states {
        let now = (s.msg.mode, s.msg.fault);
        let tripped = now == (SlaveMode::Safe, FaultCode::CommandTimeout);
        if tripped && prev != Some(now) {
            trips += 1;
        }
        prev = Some(now);
    }
    trips
}

/// The rejection's name in a slave event such as
/// `rejected command (seq 12): force_limit: |f_sa| = 80 N > 50 N` (slave-site records every
/// rejected command so, as a Warning).
fn rejection_name(kind: EventKind, reason: &str) -> Option<&str> {
    if kind != EventKind::Warning {
        return None;
    }
    let rest = reason.strip_prefix("rejected command")?;
    let after = rest.split_once("): ").map_or(rest, |(_, a)| a);
    Some(after.split(':').next().unwrap_or("unknown").trim())
}

/// Watchdog trips in the slave's events: faults whose reason names the watchdog.
fn watchdog_events(s: &SlaveData) -> u64 {
    s.events
        .iter()
        .filter(|e| {
            e.msg.kind == EventKind::Fault
                && e.msg.fault == FaultCode::CommandTimeout
                && e.msg.reason.as_str().contains("watchdog")
        })
        .count() as u64
}

fn slave_side(s: &SlaveData) -> SlaveSide {
    let dwell: Vec<f64> = dwell_ns(s).values().map(|d| *d as f64 * 1e-3).collect();
    let mut rejected = BTreeMap::new();
    for e in &s.events {
        if let Some(name) = rejection_name(e.msg.kind, e.msg.reason.as_str()) {
            *rejected.entry(name.to_owned()).or_insert(0) += 1;
        }
    }
    let device_faults = s
        .events
        .iter()
        .filter(|e| e.msg.kind == EventKind::Fault && e.msg.fault == FaultCode::Device)
        .count() as u64;
    SlaveSide {
        device_faults,
        commands_received: s.commands.len() as u64,
        states_sent: s.states.len() as u64,
        dwell_us: Spread::of(&dwell),
        rejected_by_reason: rejected,
    }
}

/// The master's transitions out of Engaged other than stopping, counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct FaultCounts {
    faults: u64,
    divergence: u64,
    device: u64,
    releases: u64,
}

/// The master's faults (its transitions out of Engaged, other than stopping and the operator
/// releasing the enable) and, of them, the divergence trips and device faults; and the
/// releases.
fn fault_counts(m: &MasterData) -> FaultCounts {
    let leaving = m.events.iter().filter(|e| {
        let r = e.msg.reason.as_str();
        e.msg.kind == EventKind::Transition
            && r.starts_with("Engaged -> Fading")
            && !r.ends_with("stopping")
    });
    let mut c = FaultCounts::default();
    for e in leaving {
        if e.msg.fault == FaultCode::None && e.msg.reason.as_str().ends_with(RELEASED) {
            c.releases += 1;
            continue;
        }
        c.faults += 1;
        c.divergence += u64::from(e.msg.fault == FaultCode::Divergence);
        // `Device` from the slave's safe mode is the slave's device, not the master's.
        let slaves = e.msg.reason.as_str().ends_with(SLAVE_SAFE);
        c.device += u64::from(e.msg.fault == FaultCode::Device && !slaves);
    }
    c
}

/// The report of a run from its master recording and, optionally, the slave's.
pub fn compute(m: &MasterData, s: Option<&SlaveData>) -> Result<Report> {
    let n_p = m.meta_f64("n_p").unwrap_or(10.0);
    let n_f = m.meta_f64("n_f").unwrap_or(40.0);
    let rtts = round_trips(m);
    let rtt_ms: Vec<f64> = rtts.iter().map(|(_, r)| *r as f64 * 1e-6).collect();
    let transport_rtt_ms = s.map(|s| {
        let dwell = dwell_ns(s);
        let v: Vec<f64> = rtts
            .iter()
            .filter_map(|(seq, r)| dwell.get(seq).map(|d| r.saturating_sub(*d) as f64 * 1e-6))
            .collect();
        Spread::of(&v)
    });
    let periods_us: Vec<f64> = periods_ns(m).iter().map(|p| p * 1e-3).collect();
    let (deadline_misses, source) = deadline_misses(m);
    let (rms, scale, engaged_s) = tracking(m, n_p);
    let slave = s.map(slave_side);
    let master_rejected = m
        .events
        .iter()
        .filter(|e| e.msg.kind == EventKind::Warning && e.msg.reason.as_str().contains("rejected"))
        .map(|e| reason_field(e.msg.reason.as_str(), "count").unwrap_or(1))
        .sum::<u64>();
    let slave_rejected: u64 = slave
        .as_ref()
        .map_or(0, |s| s.rejected_by_reason.values().sum());
    // The slave's events name the watchdog; without them, entries into (Safe, CommandTimeout)
    // in the states the master received (which also counts commands rejected as too old).
    let watchdog = s.map_or_else(|| watchdog_trips(&m.states), watchdog_events);
    let span = match (m.ticks.first(), m.ticks.last()) {
        (Some(a), Some(b)) => {
            b.msg.master_time_ns.saturating_sub(a.msg.master_time_ns) as f64 * 1e-9
        }
        _ => 0.0,
    };
    let mut truncated = BTreeMap::new();
    if let Some(t) = &m.truncated {
        truncated.insert("master".into(), t.clone());
    }
    if let Some(t) = s.and_then(|s| s.truncated.clone()) {
        truncated.insert("slave".into(), t);
    }
    let counts = fault_counts(m);
    Ok(Report {
        rtt_ms: Spread::of(&rtt_ms),
        transport_rtt_ms,
        loop_period_us: Spread::of(&periods_us),
        deadline_misses,
        deadline_misses_source: source,
        deadline_misses_not_running: m
            .events
            .iter()
            .rev()
            .find_map(|e| reason_field(e.msg.reason.as_str(), "deadline_misses_not_running")),
        commands_sent: m.commands.len() as u64,
        states_received: m.states.len() as u64,
        rejected_messages: master_rejected + slave_rejected,
        watchdog_trips: watchdog,
        position_tracking_rms_m: rms,
        force_scale_achieved: scale,
        n_p,
        n_f,
        controller: m.metadata.get("controller").cloned().unwrap_or_default(),
        link: m.metadata.get("link").cloned().unwrap_or_default(),
        controller_hash: m
            .metadata
            .get("controller_hash")
            .cloned()
            .unwrap_or_default(),
        duration_s: span,
        engaged_s,
        master_faults: counts.faults,
        master_device_faults: counts.device,
        enable_releases: counts.releases,
        divergence_trips: counts.divergence,
        slave,
        truncated,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::{fault_counts, reason_field, rejection_name, FaultCounts};
    use crate::report::extract::{Logged, MasterData};
    use teleop_protocol::{Event, EventKind, FaultCode, Reason, SessionName, SiteName};

    fn transition(fault: FaultCode, reason: &str) -> Logged<Event> {
        Logged {
            log_ns: 0,
            msg: Event {
                session: SessionName::new("s").unwrap(),
                site: SiteName::new("master").unwrap(),
                time_ns: 0,
                kind: EventKind::Transition,
                fault,
                reason: Reason::truncated(reason),
            },
        }
    }

    /// A release is not a fault; `Device` is the master's own device only when the reason is
    /// not the slave's safe mode (whose code is the slave's).
    #[test]
    fn releases_and_the_masters_device_faults_are_told_apart() {
        let events = vec![
            transition(
                FaultCode::None,
                "Engaged -> Fading: the operator released the enable",
            ),
            transition(
                FaultCode::Device,
                "Engaged -> Fading: no reading from the device within --device-timeout-ms",
            ),
            transition(
                FaultCode::Device,
                "Engaged -> Fading: slave fell to safe mode",
            ),
            transition(
                FaultCode::Divergence,
                "Engaged -> Fading: the closed loop diverged",
            ),
            transition(FaultCode::None, "Engaged -> Fading: stopping"),
        ];
        let m = MasterData {
            events,
            ..MasterData::default()
        };
        assert_eq!(
            fault_counts(&m),
            FaultCounts {
                faults: 3,
                divergence: 1,
                device: 1,
                releases: 1
            }
        );
    }

    #[test]
    fn rejection_names_parse() {
        let r = "rejected command (seq 12): force_limit: |f_sa| = 80 N > 50 N";
        assert_eq!(rejection_name(EventKind::Warning, r), Some("force_limit"));
        assert_eq!(rejection_name(EventKind::Fault, r), None);
        assert_eq!(
            rejection_name(EventKind::Warning, "engaged -> safe: x"),
            None
        );
    }

    #[test]
    fn reason_fields_parse() {
        let r = "stopped: ticks=5000 deadline_misses=3, rtt deadline_misses_not_running=2";
        assert_eq!(reason_field(r, "deadline_misses"), Some(3));
        assert_eq!(reason_field(r, "deadline_misses_not_running"), Some(2));
        assert_eq!(reason_field(r, "ticks"), Some(5000));
        assert_eq!(reason_field(r, "rtt"), None);
    }
}
