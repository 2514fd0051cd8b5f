//! The live view's plot channels (`--live`): from the stream of a site's records, downsampled
//! values that Foxglove's Plot and State panels show without configuration — the master's
//! x_m against n_p·x_s and f_ma against n_f·f_e, the round-trip time, the loop period (the
//! longest in each interval, so a stall shows), the modes and faults; the slave's position,
//! forces, mode and the age of the command it applies. A pure fold over records: the live
//! server's thread feeds it ([`crate::live`]); the loop never sees it.
//!
//! Values are those the recording holds: the master's are what its controller used (the
//! slave's position and force as received), so a plot shows the loop as the master saw it.
//!
//! The fold runs twice over the same records — on the live thread from its tap, on the
//! recorder's thread from what it writes — and both must emit the same messages. The two
//! queues see records pushed by different threads in different orders (the loop's against
//! the subscriber's), so no value depends on that order: a round trip and a command's age are
//! closed through the sequence number the state itself carries (`applied_cmd_seq`) against
//! the commands that site's ring holds, which were pushed before anything could apply or echo
//! them, never through "the newest record seen".

use teleop_protocol::recorder::{Derive, Record};
use teleop_protocol::{
    MasterPlot, MasterState, Message, Plot, SlaveCommand, SlavePlot, SlaveState,
};

pub use teleop_protocol::plot::{
    MASTER_JSON_SCHEMA as MASTER_SCHEMA, MASTER_TOPIC, SLAVE_JSON_SCHEMA as SLAVE_SCHEMA,
    SLAVE_TOPIC,
};

/// How many command send times are kept to close round trips.
const SENT_RING: usize = 4096;

/// The fold's state. See the module documentation.
#[derive(Debug)]
pub struct LivePlot {
    /// The master's fold (plots its ticks; the slave states it receives close round trips),
    /// or the slave's (plots the states it sends).
    master: bool,
    interval_ns: u64,
    n_p: f64,
    n_f: f64,
    first_ns: Option<u64>,
    next_emit_ns: u64,
    last_tick_ns: Option<u64>,
    period_max_ns: u64,
    skipped: u64,
    sent: Vec<(u64, u64)>,
}

impl LivePlot {
    /// The master's fold: at most `rate_hz` messages a second of its clock, the slave's values
    /// scaled by `n_p` and `n_f`.
    pub fn master(rate_hz: f64, n_p: f64, n_f: f64) -> Self {
        Self::new(true, rate_hz, n_p, n_f)
    }

    /// The slave's fold: at most `rate_hz` messages a second of its clock.
    pub fn slave(rate_hz: f64) -> Self {
        Self::new(false, rate_hz, 1.0, 1.0)
    }

    fn new(master: bool, rate_hz: f64, n_p: f64, n_f: f64) -> Self {
        Self {
            master,
            interval_ns: (1e9 / rate_hz.max(1e-3)) as u64,
            n_p,
            n_f,
            first_ns: None,
            next_emit_ns: 0,
            last_tick_ns: None,
            period_max_ns: 0,
            skipped: 0,
            sent: vec![(0, 0); SENT_RING],
        }
    }

    /// Takes one record; returns a plot message and its log time when one is due.
    pub fn on_record(&mut self, r: &Record) -> Option<(u64, Plot)> {
        match &r.message {
            Message::SlaveCommand(c) => {
                self.on_command(c, r.log_time_ns);
                None
            }
            Message::SlaveState(s) => self.on_slave_state(s, r.log_time_ns),
            Message::MasterState(m) if self.master => self.on_master_state(m),
            Message::MasterState(_) => None,
            Message::Event(_) => None,
        }
    }

    fn on_command(&mut self, c: &SlaveCommand, log_ns: u64) {
        // On the master: a command sent; on the slave: one received.
        self.sent[(c.seq as usize) % SENT_RING] = (c.seq, log_ns);
    }

    /// The log time of command `seq` if the ring still holds it.
    fn command_ns(&self, seq: u64) -> Option<u64> {
        let (held, log_ns) = self.sent[(seq as usize) % SENT_RING];
        (held == seq && seq != 0).then_some(log_ns)
    }

    /// Whether a message is due at site time `t_ns` (and the next one scheduled).
    fn due(&mut self, t_ns: u64) -> bool {
        let first = *self.first_ns.get_or_insert(t_ns);
        if t_ns < self.next_emit_ns {
            return false;
        }
        let k = (t_ns - first) / self.interval_ns + 1;
        self.next_emit_ns = first + k * self.interval_ns;
        true
    }

    fn t_s(&self, t_ns: u64) -> f64 {
        t_ns.saturating_sub(self.first_ns.unwrap_or(t_ns)) as f64 * 1e-9
    }

    fn on_slave_state(&mut self, s: &SlaveState, log_ns: u64) -> Option<(u64, Plot)> {
        // The master plots the state its controller used, from its own record.
        if self.master || !self.due(s.slave_time_ns) {
            return None;
        }
        let msg = SlavePlot {
            t_s: self.t_s(s.slave_time_ns),
            seq: s.seq,
            x_s: s.x_s.as_slice().to_vec(),
            f_e: s.f_e.as_slice().to_vec(),
            f_sa_applied: s.f_sa_applied.as_slice().to_vec(),
            command_age_ms: self
                .command_ns(s.applied_cmd_seq)
                .map(|c| log_ns.saturating_sub(c) as f64 * 1e-6),
            mode: format!("{:?}", s.mode),
            fault: format!("{:?}", s.fault),
            energy_in_j: s.energy.in_j,
            energy_out_j: s.energy.out_j,
            energy_dissipated_j: s.energy.dissipated_j,
        };
        Some((log_ns, Plot::Slave(msg)))
    }

    fn on_master_state(&mut self, m: &MasterState) -> Option<(u64, Plot)> {
        let t = m.master_time_ns;
        if let Some(last) = self.last_tick_ns {
            self.period_max_ns = self.period_max_ns.max(t.saturating_sub(last));
        }
        self.last_tick_ns = Some(t);
        self.skipped += u64::from(m.deadlines_skipped);
        if !self.due(t) {
            return None;
        }
        let scaled = |k: f64, f: fn(&SlaveState) -> &teleop_protocol::Axes| -> Vec<f64> {
            m.slave_state
                .as_ref()
                .map(|s| f(s).as_slice().iter().map(|v| k * v).collect())
                .unwrap_or_default()
        };
        let msg = MasterPlot {
            t_s: self.t_s(t),
            seq: m.seq,
            x_m: m.x_m.as_slice().to_vec(),
            np_x_s: scaled(self.n_p, |s| &s.x_s),
            f_ma: m.f_ma.as_slice().to_vec(),
            nf_f_e: scaled(self.n_f, |s| &s.f_e),
            f_h: m.f_h.as_slice().to_vec(),
            rtt_ms: m.slave_state.and_then(|s| {
                // Received `slave_state_age_ns` before this tick (the clock of the log times).
                let received_ns = t.saturating_sub(m.slave_state_age_ns);
                let sent_ns = self.command_ns(s.applied_cmd_seq)?;
                Some(received_ns.saturating_sub(sent_ns) as f64 * 1e-6)
            }),
            period_max_us: self.period_max_ns as f64 * 1e-3,
            state_age_ms: m.slave_state.map(|_| m.slave_state_age_ns as f64 * 1e-6),
            mode: format!("{:?}", m.mode),
            slave_mode: m.slave_state.map(|s| format!("{:?}", s.mode)),
            slave_fault: m.slave_state.map(|s| format!("{:?}", s.fault)),
            device: format!("{:?}", m.device),
            deadlines_skipped: self.skipped,
            energy_in_j: m.energy.in_j,
            energy_out_j: m.energy.out_j,
            energy_dissipated_j: m.energy.dissipated_j,
            network_energy_j: m
                .slave_state
                .map(|s| m.energy.in_j - m.energy.out_j + s.energy.in_j - s.energy.out_j),
        };
        self.period_max_ns = 0;
        self.skipped = 0;
        Some((t, Plot::Master(msg)))
    }
}

/// The recorder's writer folds the records it writes through the same fold, so a recording
/// holds the plot channel the live view serves (as CDR).
impl Derive for LivePlot {
    fn fold(&mut self, record: &Record) -> Option<(u64, Plot)> {
        self.on_record(record)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use serde_json::Value;
    use teleop_protocol::{
        Axes, CommandMode, DeviceStatus, FaultCode, MasterMode, SessionName, SlaveMode,
    };

    const MS: u64 = 1_000_000;

    fn a(v: f64) -> Axes {
        Axes::from_slice(&[v]).unwrap()
    }

    fn state(seq: u64, applied: u64) -> SlaveState {
        SlaveState {
            energy: teleop_protocol::PortEnergy {
                in_j: 0.5,
                out_j: 0.125,
                dissipated_j: 0.0625,
            },
            session: SessionName::new("p").unwrap(),
            seq,
            slave_time_ns: seq * MS,
            applied_cmd_seq: applied,
            x_s: a(0.001),
            v_s: a(0.0),
            f_e: a(2.0),
            f_sa_applied: a(0.0),
            mode: SlaveMode::Engaged,
            fault: FaultCode::None,
        }
    }

    fn master(seq: u64, t_ns: u64) -> MasterState {
        MasterState {
            energy: teleop_protocol::PortEnergy {
                in_j: 0.25,
                out_j: 1.0,
                dissipated_j: 0.03125,
            },
            session: SessionName::new("p").unwrap(),
            seq,
            master_time_ns: t_ns,
            x_m: a(0.01),
            f_h: a(1.0),
            f_ma: a(-3.0),
            mode: MasterMode::Engaged,
            slave_state: Some(state(seq, seq.saturating_sub(3))),
            slave_state_age_ns: 2 * MS,
            device: DeviceStatus::Ready,
            device_axis: 0,
            peer_alive: true,
            deadlines_skipped: 0,
            stopping: false,
        }
    }

    fn command(seq: u64) -> SlaveCommand {
        SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new("p").unwrap(),
            seq,
            send_time_ns: seq * MS,
            mode: CommandMode::Engage,
            f_sa: a(0.0),
        }
    }

    /// A plot message as the live view serves it: (topic, log time, JSON).
    fn json((t, plot): (u64, Plot)) -> (&'static str, u64, Value) {
        (plot.topic(), t, serde_json::to_value(&plot).unwrap())
    }

    fn rec(log_time_ns: u64, message: impl Into<Message>) -> Record {
        Record {
            log_time_ns,
            message: message.into(),
        }
    }

    /// A master's records over 1000 ticks, in the loop's order: each tick's command, the
    /// echo the subscriber received half a tick before it, then the tick's state (which used the
    /// echo of command k − 3, received 2 ms before the tick). The tick after 500 comes 5 ms late.
    fn master_records() -> Vec<Record> {
        let mut out = Vec::new();
        for k in 1..=1000u64 {
            let t = k * MS;
            out.push(rec(t, command(k)));
            if k > 3 {
                out.push(rec(t - MS / 2, state(k, k - 3)));
            }
            let t_tick = if k > 500 { t + 5 * MS } else { t };
            out.push(rec(t_tick, master(k, t_tick)));
        }
        out
    }

    fn fold(p: &mut LivePlot, records: &[Record]) -> Vec<(&'static str, u64, Value)> {
        records
            .iter()
            .filter_map(|r| p.on_record(r))
            .map(json)
            .collect()
    }

    #[test]
    fn a_thousand_ticks_a_second_plot_at_the_chosen_rate_with_scaled_values() {
        let mut p = LivePlot::master(100.0, 10.0, 40.0);
        let out = fold(&mut p, &master_records());
        // 1.004 s of master time (1 ms to 1005 ms: the stall shifted the rest) at 100 Hz.
        assert_eq!(out.len(), 101);
        assert!(out.iter().all(|(topic, _, _)| *topic == MASTER_TOPIC));
        let v = &out[50].2;
        assert_eq!(v["np_x_s"][0], 0.01);
        assert_eq!(v["nf_f_e"][0], 80.0);
        assert_eq!(v["mode"], "Engaged");
        // The network as the master sees it: its port's in − out and the slave's as received.
        assert_eq!(v["network_energy_j"], 0.25 - 1.0 + 0.5 - 0.125);
        assert_eq!(v["energy_dissipated_j"], 0.03125);
        // The round trip of the state used: command k − 3 sent at k − 3 ms, its echo received
        // 2 ms before tick k — 1 ms on time, 6 ms after the stall.
        for (_, _, v) in &out[1..] {
            let late = if v["seq"].as_u64().unwrap() > 500 {
                5.0
            } else {
                0.0
            };
            assert!(
                (v["rtt_ms"].as_f64().unwrap() - 1.0 - late).abs() < 1e-9,
                "{v}"
            );
        }
        let periods: Vec<f64> = out
            .iter()
            .map(|(_, _, v)| v["period_max_us"].as_f64().unwrap())
            .collect();
        assert_eq!(
            periods.iter().copied().fold(0.0, f64::max),
            6000.0,
            "the stall shows"
        );
        assert_eq!(periods[10], 1000.0);
    }

    /// Every `/live/...` path of the Foxglove layout names a field its channel's schemas have
    /// (the live JSON one and the recorded ros2msg one).
    #[test]
    fn the_layout_plots_only_fields_the_plot_channels_have() {
        let layout: Value =
            serde_json::from_str(include_str!("../../deploy/foxglove/teleop-layout.json")).unwrap();
        let mut paths = Vec::new();
        for panel in layout["configById"].as_object().unwrap().values() {
            for p in panel["paths"].as_array().unwrap() {
                paths.push(p["value"].as_str().unwrap().to_owned());
            }
        }
        assert!(paths.len() >= 10, "{paths:?}");
        for path in &paths {
            let (topic, field) = path.split_once('.').unwrap();
            let field = field.split('[').next().unwrap();
            let schema = match topic {
                MASTER_TOPIC => MASTER_SCHEMA,
                SLAVE_TOPIC => SLAVE_SCHEMA,
                other => panic!("{path}: {other} is not a plot channel"),
            };
            let schema: Value = serde_json::from_str(schema).unwrap();
            assert!(
                schema["properties"].get(field).is_some(),
                "{path}: no field {field}"
            );
            // The recordings' copy of the channel (CDR) has the field too, so the layout
            // plots a recording as it plots a running session.
            let ros2msg = match topic {
                MASTER_TOPIC => teleop_protocol::plot::MASTER_ROS2MSG,
                _ => teleop_protocol::plot::SLAVE_ROS2MSG,
            };
            assert!(
                ros2msg.lines().any(|l| {
                    let mut words = l.split_whitespace();
                    words.next().is_some_and(|t| !t.starts_with('#')) && words.next() == Some(field)
                }),
                "{path}: the recorded schema has no field {field}"
            );
        }
        // Every panel of the tree is configured, every configured panel placed.
        let text = layout["layout"].to_string();
        for id in layout["configById"].as_object().unwrap().keys() {
            assert!(text.contains(id.as_str()), "{id} is not in the layout tree");
        }
    }

    /// The recorder's queue and the live view's tap may hold the subscriber's records and the
    /// loop's in different orders (two threads push to both): the fold emits the same messages
    /// either way.
    #[test]
    fn the_plots_do_not_depend_on_how_two_threads_records_interleave() {
        let records = master_records();
        let mut swapped = records.clone();
        // Each received state after the tick's state instead of before it.
        for i in 0..swapped.len() - 1 {
            if matches!(swapped[i].message, Message::SlaveState(_))
                && matches!(swapped[i + 1].message, Message::MasterState(_))
            {
                swapped.swap(i, i + 1);
            }
        }
        assert_ne!(records, swapped);
        let a = fold(&mut LivePlot::master(100.0, 10.0, 40.0), &records);
        let b = fold(&mut LivePlot::master(100.0, 10.0, 40.0), &swapped);
        assert_eq!(a, b);
        // The slave's: each command received before or after the previous state.
        let mut slave = Vec::new();
        for k in 1..=300u64 {
            slave.push(rec(k * MS, command(k)));
            slave.push(rec(k * MS + MS / 4, state(k, k - 1)));
        }
        let mut late = slave.clone();
        for pair in late.chunks_mut(2).skip(1) {
            pair.swap(0, 1);
        }
        let a = fold(&mut LivePlot::slave(100.0), &slave);
        let b = fold(&mut LivePlot::slave(100.0), &late);
        assert_eq!(a, b);
        assert!(a.len() >= 29, "{}", a.len());
    }

    #[test]
    fn the_slave_plots_the_states_it_sends_with_the_age_of_the_command_each_applied() {
        let mut p = LivePlot::slave(100.0);
        let mut out = Vec::new();
        for k in 1..=200u64 {
            let t = k * MS;
            p.on_record(&rec(t, command(k)));
            out.extend(p.on_record(&rec(t + MS / 4, state(k, k))).map(json));
        }
        assert_eq!(out.len(), 20);
        assert!(out.iter().all(|(topic, _, _)| *topic == SLAVE_TOPIC));
        assert_eq!(out[3].2["f_e"][0], 2.0);
        assert!((out[3].2["command_age_ms"].as_f64().unwrap() - 0.25).abs() < 1e-9);
    }
}
