//! The numbers of a report; see the module above for where each comes from.

use std::collections::BTreeMap;

use anyhow::Result;
use serde::Serialize;
use teleop_protocol::{Event, EventKind, FaultCode};

use super::accumulate::{Join, MasterAcc, SlaveAcc};
use super::extract::{Logged, MasterData, SlaveData};
use master_site::safety::{RELEASED, SLAVE_SAFE};
use teleop_site::histogram::Quantiles;

/// Contact threshold for the force-scale fit, N: below it the slave is taken as in free space
/// (the demo's contact forces are tens of mN: n_f = 40 turns them into about a newton).
pub const MIN_CONTACT_N: f64 = 0.002;

/// The slave's side, from its recording.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SlaveSide {
    /// Commands the slave received.
    pub commands_received: u64,
    /// States the slave sent.
    pub states_sent: u64,
    /// Time from receiving a command to sending the first state that echoes it, µs (slave
    /// clock): the part of the round trip spent waiting for the slave's tick.
    pub dwell_us: Quantiles,
    /// Rejected commands by reason, from the slave's events.
    pub rejected_by_reason: BTreeMap<String, u64>,
    /// Device faults (`FaultCode::Device`: a device on the UDP link silent, faulted or not
    /// ready), from the slave's events.
    pub device_faults: u64,
}

/// What the idle loop beside the master's measured (its event in the recording).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FloorFigures {
    /// Ticks it ran.
    pub ticks: u64,
    /// Deadlines it missed.
    pub deadline_misses: u64,
    /// |period − Ts| p99, µs.
    pub period_error_p99_us: f64,
}

/// The loop against the floor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct AgainstFloor {
    /// The loop's share of deadlines missed over the floor's (`None` when the floor missed
    /// none: the ratio is then undefined and the loop's own count stands alone).
    pub deadline_miss_ratio: Option<f64>,
    /// The loop's |period − Ts| p99 over the floor's.
    pub period_error_p99_ratio: Option<f64>,
}

/// The floor's event and the loop's own p99 period error, with the ratios.
fn floor_figures(
    events: &[Logged<Event>],
    loop_misses: u64,
) -> (Option<f64>, Option<FloorFigures>, Option<AgainstFloor>) {
    let Some(r) = events
        .iter()
        .rev()
        .map(|e| e.msg.reason.as_str())
        .find(|r| reason_field(r, "floor_ticks").is_some())
    else {
        return (None, None, None);
    };
    let us = |key: &str| reason_field(r, key).map(|ns| ns as f64 * 1e-3);
    let loop_p99 = us("loop_period_error_p99_ns");
    let floor = FloorFigures {
        ticks: reason_field(r, "floor_ticks").unwrap_or(0),
        deadline_misses: reason_field(r, "floor_deadline_misses").unwrap_or(0),
        period_error_p99_us: us("floor_period_error_p99_ns").unwrap_or(f64::NAN),
    };
    let loop_ticks = events
        .iter()
        .rev()
        .find_map(|e| reason_field(e.msg.reason.as_str(), "ticks"));
    let against = AgainstFloor::of(loop_misses, loop_ticks, loop_p99, &floor);
    (loop_p99, Some(floor), Some(against))
}

impl AgainstFloor {
    /// A loop's misses of `ticks` and p99 period error (µs) against `floor`'s.
    pub fn of(misses: u64, ticks: Option<u64>, p99_us: Option<f64>, floor: &FloorFigures) -> Self {
        let share = |misses: u64, ticks: u64| misses as f64 / ticks.max(1) as f64;
        Self {
            deadline_miss_ratio: ticks
                .filter(|_| floor.deadline_misses > 0)
                .map(|t| share(misses, t) / share(floor.deadline_misses, floor.ticks)),
            period_error_p99_ratio: p99_us
                .filter(|_| floor.period_error_p99_us > 0.0)
                .map(|l| l / floor.period_error_p99_us),
        }
    }
}

/// The report of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// Round-trip time (command sent → first state echoing it received, master clock), ms.
    pub rtt_ms: Quantiles,
    /// Round trip less the slave's dwell: the two network crossings and the stacks, ms (needs
    /// the slave's recording).
    pub transport_rtt_ms: Option<Quantiles>,
    /// Master loop period (tick to tick), µs.
    pub loop_period_us: Quantiles,
    /// Deadlines the master loop missed.
    pub deadline_misses: u64,
    /// Where `deadline_misses` came from: `loop` (its closing event) or `tick gaps`.
    pub deadline_misses_source: String,
    /// Of the misses, those while the loop's thread was kept from running — the machine's,
    /// not the loop's work (`teleop_site::ticker`); from the loop's closing event, `None` in
    /// recordings without it.
    pub deadline_misses_not_running: Option<u64>,
    /// The loop's |period − Ts| p99, µs, as the loop measured it (its closing event; `None` in
    /// recordings without it).
    pub loop_period_error_p99_us: Option<f64>,
    /// The machine's floor, measured beside the loop (`demo`, `run --floor-probe`): an idle
    /// loop's ticks, misses and period error (`teleop_site::floor`).
    pub floor: Option<FloorFigures>,
    /// The loop's figures as ratios to the floor's (issue 16 §5: target ≤ 1.2).
    pub against_floor: Option<AgainstFloor>,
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

fn deadline_misses(m: &MasterAcc) -> (u64, String) {
    let from_loop = m
        .events
        .iter()
        .rev()
        .find_map(|e| reason_field(e.msg.reason.as_str(), "deadline_misses"));
    match from_loop {
        Some(n) => (n, "loop".into()),
        None => (m.tick_gaps, "tick gaps".into()),
    }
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
fn watchdog_events(events: &[Logged<Event>]) -> u64 {
    events
        .iter()
        .filter(|e| {
            e.msg.kind == EventKind::Fault
                && e.msg.fault == FaultCode::CommandTimeout
                && e.msg.reason.as_str().contains("watchdog")
        })
        .count() as u64
}

fn slave_side(s: &SlaveAcc) -> SlaveSide {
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
        commands_received: s.commands,
        states_sent: s.states,
        dwell_us: s.dwell.quantiles_us(),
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
fn fault_counts(events: &[Logged<Event>]) -> FaultCounts {
    let leaving = events.iter().filter(|e| {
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

/// A run's recordings, accumulated ([`super::accumulate`]).
#[derive(Debug)]
pub struct Accumulated {
    /// The master recording's `teleop` metadata.
    pub metadata: BTreeMap<String, String>,
    /// The master's recording.
    pub master: MasterAcc,
    /// The slave's, when given.
    pub slave: Option<SlaveAcc>,
    /// Round trips against the slave's dwells.
    pub join: Join,
    /// Why a recording ended early, per site.
    pub truncated: BTreeMap<String, String>,
}

impl Accumulated {
    /// Ready for a master recording with `metadata` (and a slave's, if `with_slave`).
    pub fn new(metadata: BTreeMap<String, String>, with_slave: bool) -> Self {
        let num = |k: &str, default: f64| {
            metadata
                .get(k)
                .and_then(|v| v.parse().ok())
                .unwrap_or(default)
        };
        Self {
            master: MasterAcc::new(
                num("n_p", DEFAULT_N_P),
                num("n_f", DEFAULT_N_F),
                MIN_CONTACT_N,
            ),
            slave: with_slave.then(SlaveAcc::default),
            join: Join::default(),
            truncated: BTreeMap::new(),
            metadata,
        }
    }

    /// One message of the master's recording.
    pub fn push_master(&mut self, log_ns: u64, message: &teleop_protocol::Message) {
        if let Some((seq, rtt)) = self.master.push(log_ns, message) {
            if self.slave.is_some() {
                self.join.rtt(seq, rtt);
            }
        }
    }

    /// One message of the slave's recording.
    pub fn push_slave(&mut self, log_ns: u64, message: &teleop_protocol::Message) {
        let Some(s) = &mut self.slave else {
            return;
        };
        if let Some((seq, dwell)) = s.push(log_ns, message) {
            self.join.dwell(seq, dwell);
        }
    }
}

/// Scales assumed when a recording has no metadata (the κ presets').
const DEFAULT_N_P: f64 = 10.0;
const DEFAULT_N_F: f64 = 40.0;

/// The report of a run from its master recording and, optionally, the slave's, in memory (the
/// same accumulators as the streaming [`super::write_report`]).
pub fn compute(m: &MasterData, s: Option<&SlaveData>) -> Result<Report> {
    use teleop_protocol::Message as M;
    let mut acc = Accumulated::new(m.metadata.clone(), s.is_some());
    // In log-time order, as the recording holds them (a command before the states echoing
    // it: its send precedes their receipt), so the accumulators see what a stream shows them.
    let mut order: Vec<(u64, u8, usize)> = Vec::new();
    order.extend(m.commands.iter().enumerate().map(|(i, c)| (c.log_ns, 0, i)));
    order.extend(m.states.iter().enumerate().map(|(i, c)| (c.log_ns, 1, i)));
    order.extend(m.ticks.iter().enumerate().map(|(i, c)| (c.log_ns, 2, i)));
    order.extend(m.events.iter().enumerate().map(|(i, c)| (c.log_ns, 3, i)));
    order.sort_unstable();
    for (log_ns, kind, i) in order {
        let msg = match kind {
            0 => M::SlaveCommand(m.commands[i].msg),
            1 => M::SlaveState(m.states[i].msg),
            2 => M::MasterState(m.ticks[i].msg),
            _ => M::Event(m.events[i].msg),
        };
        acc.push_master(log_ns, &msg);
    }
    if let Some(s) = s {
        let mut order: Vec<(u64, u8, usize)> = Vec::new();
        order.extend(s.commands.iter().enumerate().map(|(i, c)| (c.log_ns, 0, i)));
        order.extend(s.states.iter().enumerate().map(|(i, c)| (c.log_ns, 1, i)));
        order.extend(s.events.iter().enumerate().map(|(i, c)| (c.log_ns, 2, i)));
        order.sort_unstable();
        for (log_ns, kind, i) in order {
            let msg = match kind {
                0 => M::SlaveCommand(s.commands[i].msg),
                1 => M::SlaveState(s.states[i].msg),
                _ => M::Event(s.events[i].msg),
            };
            acc.push_slave(log_ns, &msg);
        }
    }
    if let Some(t) = &m.truncated {
        acc.truncated.insert("master".into(), t.clone());
    }
    if let Some(t) = s.and_then(|s| s.truncated.clone()) {
        acc.truncated.insert("slave".into(), t);
    }
    Ok(report_of(&acc))
}

/// The report of accumulated recordings.
pub fn report_of(acc: &Accumulated) -> Report {
    let m = &acc.master;
    let (deadline_misses, source) = deadline_misses(m);
    let (rms, scale) = m.tracking();
    let engaged_s = m.engaged_ticks as f64 * m.periods.quantile_ns(0.5) * 1e-9;
    let slave = acc.slave.as_ref().map(slave_side);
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
    let watchdog = acc
        .slave
        .as_ref()
        .map_or(m.watchdog_entries, |s| watchdog_events(&s.events));
    let span = m
        .span_ns
        .map_or(0.0, |(a, b)| b.saturating_sub(a) as f64 * 1e-9);
    let counts = fault_counts(&m.events);
    let (loop_period_error_p99_us, floor, against_floor) =
        floor_figures(&m.events, deadline_misses);
    let meta = |k: &str| acc.metadata.get(k).cloned().unwrap_or_default();
    let (n_p, n_f) = m.scales();
    Report {
        rtt_ms: m.rtt.quantiles_ms(),
        transport_rtt_ms: acc
            .slave
            .as_ref()
            .map(|_| acc.join.transport.quantiles_ms()),
        loop_period_us: m.periods.quantiles_us(),
        deadline_misses,
        deadline_misses_source: source,
        deadline_misses_not_running: m
            .events
            .iter()
            .rev()
            .find_map(|e| reason_field(e.msg.reason.as_str(), "deadline_misses_not_running")),
        loop_period_error_p99_us,
        floor,
        against_floor,
        commands_sent: m.commands,
        states_received: m.states,
        rejected_messages: master_rejected + slave_rejected,
        watchdog_trips: watchdog,
        position_tracking_rms_m: rms,
        force_scale_achieved: scale,
        n_p,
        n_f,
        controller: meta("controller"),
        link: meta("link"),
        controller_hash: meta("controller_hash"),
        duration_s: span,
        engaged_s,
        master_faults: counts.faults,
        master_device_faults: counts.device,
        enable_releases: counts.releases,
        divergence_trips: counts.divergence,
        slave,
        truncated: acc.truncated.clone(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::{
        fault_counts, floor_figures, reason_field, rejection_name, FaultCounts, FloorFigures,
    };
    use crate::report::extract::Logged;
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
        assert_eq!(
            fault_counts(&events),
            FaultCounts {
                faults: 3,
                divergence: 1,
                device: 1,
                releases: 1
            }
        );
    }

    #[test]
    fn the_floor_event_gives_the_figures_and_the_ratios() {
        let events =
            vec![
            transition(
                FaultCode::None,
                "floor (an idle loop beside the loop): floor_ticks=2000 floor_deadline_misses=4 \
                 floor_period_error_p99_ns=20000 loop_period_error_p99_ns=30000",
            ),
            transition(FaultCode::None, "stopped (duration): ticks=1000 deadline_misses=3"),
        ];
        let (p99, floor, against) = floor_figures(&events, 3);
        assert_eq!(p99, Some(30.0));
        assert_eq!(
            floor,
            Some(FloorFigures {
                ticks: 2000,
                deadline_misses: 4,
                period_error_p99_us: 20.0
            })
        );
        let a = against.unwrap();
        // 3 of 1000 against 4 of 2000: 1.5×; 30 µs against 20 µs: 1.5×.
        assert!((a.deadline_miss_ratio.unwrap() - 1.5).abs() < 1e-12);
        assert!((a.period_error_p99_ratio.unwrap() - 1.5).abs() < 1e-12);
        // A floor that missed nothing leaves the miss ratio undefined, not infinite.
        let quiet = vec![transition(
            FaultCode::None,
            "floor: floor_ticks=2000 floor_deadline_misses=0 floor_period_error_p99_ns=20000",
        )];
        let (p99, _, a) = floor_figures(&quiet, 3);
        assert_eq!((p99, a.unwrap().deadline_miss_ratio), (None, None));
        assert_eq!(floor_figures(&events[1..], 3), (None, None, None));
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
