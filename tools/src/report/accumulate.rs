//! The report's numbers, fed one message at a time: so `master-site report` streams a recording
//! of any length in bounded memory (issue 16 §2), and the in-memory [`super::compute`] gives the
//! same numbers by feeding the same accumulators.
//!
//! What each keeps, and why it is bounded:
//! - quantiles (round trip, loop period, the slave's dwell, transport) in the log-linear
//!   [`Histogram`] of `teleop_site::histogram` — fixed size, each quantile within 0.1 % of the exact one,
//!   max and count exact;
//! - round trips: the commands not yet echoed, oldest first ([`RoundTrips`]) — echoes come in
//!   rising sequence numbers, so one echoing `seq` retires every command up to it (the recorder
//!   writes a command before anything can echo it: the loop records it before it publishes);
//! - the transport time (round trip less the slave's dwell, two files): the round trips and
//!   dwells not yet matched by sequence number ([`Join`]), pruned as both streams pass them;
//! - tracking: the sums that `teleop_synth::sim::Trace`'s RMS and force scale add, in the same
//!   order (so the values are the same to the bit);
//! - events: all of them (a handful a second at most: the sites rate-limit their events);
//! - the plots: a min/max envelope of each time series ([`super::envelope`]).

use std::collections::{BTreeMap, VecDeque};

use teleop_protocol::{Event, FaultCode, MasterMode, MasterState, Message, SlaveMode};

use super::envelope::Envelope;
use super::extract::Logged;
use teleop_site::histogram::Histogram;

/// Commands sent and not yet echoed, oldest first; see the module documentation.
#[derive(Debug, Default)]
pub struct RoundTrips {
    pending: VecDeque<(u64, u64)>,
    last_echo: u64,
}

/// Most commands [`RoundTrips`] keeps waiting for an echo: 65 s at 1 kHz. A command older
/// than that when its echo comes is not a round trip worth a quantile (the run was an outage).
const MAX_PENDING: usize = 1 << 16;

impl RoundTrips {
    /// A command `seq` sent (logged) at `log_ns`.
    pub fn command(&mut self, seq: u64, log_ns: u64) {
        if self.pending.len() == MAX_PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back((seq, log_ns));
    }

    /// A state echoing `applied_seq` received at `log_ns`: the round trip of its command, the
    /// first time a sequence number above the last is echoed.
    pub fn echo(&mut self, applied_seq: u64, log_ns: u64) -> Option<(u64, u64)> {
        if applied_seq == 0 || applied_seq <= self.last_echo {
            return None;
        }
        self.last_echo = applied_seq;
        while self.pending.front().is_some_and(|(s, _)| *s < applied_seq) {
            self.pending.pop_front();
        }
        match self.pending.front() {
            Some((s, sent)) if *s == applied_seq => {
                Some((applied_seq, log_ns.saturating_sub(*sent)))
            }
            _ => None,
        }
    }
}

/// Round trips and dwells matched by sequence number, each side pruned once the other has
/// passed it (both sides' sequence numbers rise, so a number one side skipped never comes), and
/// at most [`MAX_PENDING`] waiting on each side.
#[derive(Debug, Default)]
pub struct Join {
    rtt: BTreeMap<u64, u64>,
    dwell: BTreeMap<u64, u64>,
    last_rtt: u64,
    last_dwell: u64,
    /// Round trip less dwell, ns.
    pub transport: Histogram,
}

impl Join {
    /// The master's round trip of `seq`.
    pub fn rtt(&mut self, seq: u64, rtt_ns: u64) {
        self.last_rtt = self.last_rtt.max(seq);
        if let Some(d) = meet(&mut self.rtt, &mut self.dwell, seq, rtt_ns, self.last_rtt) {
            self.transport.record_ns(rtt_ns.saturating_sub(d));
        }
    }

    /// Whether the slave's stream has echoed no further than the master's (read it next).
    pub fn slave_behind(&self) -> bool {
        self.last_dwell <= self.last_rtt
    }

    /// The slave's dwell of `seq`.
    pub fn dwell(&mut self, seq: u64, dwell_ns: u64) {
        self.last_dwell = self.last_dwell.max(seq);
        if let Some(r) = meet(
            &mut self.dwell,
            &mut self.rtt,
            seq,
            dwell_ns,
            self.last_dwell,
        ) {
            self.transport.record_ns(r.saturating_sub(dwell_ns));
        }
    }
}

/// One side's `value` of `seq`: the other side's value of it if that was waiting, else this
/// one waits (at most [`MAX_PENDING`]); then the other side's entries below `passed` (this
/// side's highest sequence number, which it will not come back under) go.
fn meet(
    waiting: &mut BTreeMap<u64, u64>,
    other: &mut BTreeMap<u64, u64>,
    seq: u64,
    value: u64,
    passed: u64,
) -> Option<u64> {
    let matched = other.remove(&seq);
    if matched.is_none() {
        waiting.insert(seq, value);
        if waiting.len() > MAX_PENDING {
            waiting.pop_first();
        }
    }
    *other = other.split_off(&passed);
    matched
}

/// The sums of the tracking metrics (`Trace::position_tracking_rms_m`, `force_scale_achieved`).
#[derive(Debug, Default)]
struct Tracking {
    squares: f64,
    samples: usize,
    in_contact: bool,
    f_e_sum: f64,
    f_ma_sum: f64,
}

impl Tracking {
    fn push(&mut self, x_m: f64, x_s: f64, f_ma: f64, f_e: f64, n_p: f64, min_contact_n: f64) {
        let e = x_m - n_p * x_s;
        self.squares += e * e;
        self.samples += 1;
        self.in_contact |= f_e.abs() > min_contact_n;
        if self.in_contact {
            self.f_e_sum += f_e;
            self.f_ma_sum += f_ma;
        }
    }

    /// RMS position error (`None` with no sample or not finite) and force scale.
    fn finish(&self) -> (Option<f64>, Option<f64>) {
        if self.samples == 0 {
            return (None, None);
        }
        let rms = (self.squares / self.samples as f64).sqrt();
        let (f_e, f_ma) = (self.f_e_sum, self.f_ma_sum);
        let scale = (self.in_contact && f_e != 0.0 && f_e.is_finite() && f_ma.is_finite())
            .then_some(f_ma / f_e);
        (rms.is_finite().then_some(rms), scale)
    }
}

/// The master's time series for the plots (axis 0), as envelopes.
#[derive(Debug, Default)]
pub struct Series {
    /// x_m, n_p·x_s, f_ma, n_f·f_e against seconds from the first tick.
    pub lines: [Envelope; 4],
}

/// What a master recording gives, accumulated.
#[derive(Debug)]
pub struct MasterAcc {
    n_p: f64,
    n_f: f64,
    min_contact_n: f64,
    /// Commands in the recording.
    pub commands: u64,
    /// Slave states in the recording.
    pub states: u64,
    /// The round trips' pending commands.
    pub round_trips: RoundTrips,
    /// Round trips, ns.
    pub rtt: Histogram,
    /// Loop periods (tick to tick), ns.
    pub periods: Histogram,
    /// Deadlines missed by the gaps in the tick numbers.
    pub tick_gaps: u64,
    last_tick: Option<(u64, u64)>,
    /// The first and last tick's master time, ns.
    pub span_ns: Option<(u64, u64)>,
    /// Ticks engaged with a slave state.
    pub engaged_ticks: u64,
    tracking: Tracking,
    prev_slave: Option<(SlaveMode, FaultCode)>,
    /// Entries into (Safe, CommandTimeout) in the states received.
    pub watchdog_entries: u64,
    /// The master site's events.
    pub events: Vec<Logged<Event>>,
    /// The plots' series.
    pub series: Series,
}

impl MasterAcc {
    /// For a design of motion scale `n_p` and force scale `n_f`; contact above `min_contact_n`.
    pub fn new(n_p: f64, n_f: f64, min_contact_n: f64) -> Self {
        Self {
            n_p,
            n_f,
            min_contact_n,
            commands: 0,
            states: 0,
            round_trips: RoundTrips::default(),
            rtt: Histogram::new(),
            periods: Histogram::new(),
            tick_gaps: 0,
            last_tick: None,
            span_ns: None,
            engaged_ticks: 0,
            tracking: Tracking::default(),
            prev_slave: None,
            watchdog_entries: 0,
            events: Vec::new(),
            series: Series::default(),
        }
    }

    /// One message of the recording, logged at `log_ns`; a round trip it closes, if any.
    pub fn push(&mut self, log_ns: u64, message: &Message) -> Option<(u64, u64)> {
        match message {
            Message::SlaveCommand(c) => {
                self.commands += 1;
                self.round_trips.command(c.seq, log_ns);
            }
            Message::SlaveState(s) => {
                self.states += 1;
                let now = (s.mode, s.fault);
                let tripped = now == (SlaveMode::Safe, FaultCode::CommandTimeout);
                self.watchdog_entries += u64::from(tripped && self.prev_slave != Some(now));
                self.prev_slave = Some(now);
                let rtt = self.round_trips.echo(s.applied_cmd_seq, log_ns);
                if let Some((_, r)) = rtt {
                    self.rtt.record_ns(r);
                }
                return rtt;
            }
            Message::MasterState(m) => self.tick(m),
            Message::Event(e) if e.site.as_str() != "slave" => {
                self.events.push(Logged { log_ns, msg: *e });
            }
            Message::Event(_) => {}
        }
        None
    }

    fn tick(&mut self, m: &MasterState) {
        if let Some((seq, t)) = self.last_tick {
            self.periods.record_ns(m.master_time_ns.saturating_sub(t));
            self.tick_gaps += m.seq.saturating_sub(seq).saturating_sub(1);
        }
        self.last_tick = Some((m.seq, m.master_time_ns));
        let t0 = self.span_ns.map_or(m.master_time_ns, |(a, _)| a);
        self.span_ns = Some((t0, m.master_time_ns));
        let t_s = m.master_time_ns.saturating_sub(t0) as f64 * 1e-9;
        let first = |a: &teleop_protocol::Axes| a.as_slice().first().copied().unwrap_or(f64::NAN);
        let [x_m, x_s, f_ma, f_e] = &mut self.series.lines;
        x_m.push(t_s, first(&m.x_m));
        f_ma.push(t_s, first(&m.f_ma));
        if let Some(s) = m.slave_state {
            x_s.push(t_s, self.n_p * first(&s.x_s));
            f_e.push(t_s, self.n_f * first(&s.f_e));
        }
        let (MasterMode::Engaged, Some(s)) = (m.mode, m.slave_state) else {
            return;
        };
        self.engaged_ticks += 1;
        for (i, (x_m, f_ma)) in m.x_m.as_slice().iter().zip(m.f_ma.as_slice()).enumerate() {
            let x_s = s.x_s.as_slice().get(i).copied().unwrap_or(f64::NAN);
            let f_e = s.f_e.as_slice().get(i).copied().unwrap_or(f64::NAN);
            self.tracking
                .push(*x_m, x_s, *f_ma, f_e, self.n_p, self.min_contact_n);
        }
    }

    /// The motion and force scales it was built for.
    pub fn scales(&self) -> (f64, f64) {
        (self.n_p, self.n_f)
    }

    /// RMS tracking error and force scale achieved.
    pub fn tracking(&self) -> (Option<f64>, Option<f64>) {
        self.tracking.finish()
    }
}

/// What a slave recording gives, accumulated.
#[derive(Debug, Default)]
pub struct SlaveAcc {
    /// Commands the slave received.
    pub commands: u64,
    /// States it sent.
    pub states: u64,
    received: RoundTrips,
    /// Receipt of a command to the first state echoing it, ns (slave clock).
    pub dwell: Histogram,
    /// The slave site's events.
    pub events: Vec<Logged<Event>>,
}

impl SlaveAcc {
    /// One message of the slave's recording; a dwell it closes, if any.
    pub fn push(&mut self, log_ns: u64, message: &Message) -> Option<(u64, u64)> {
        match message {
            Message::SlaveCommand(c) => {
                self.commands += 1;
                self.received.command(c.seq, log_ns);
            }
            Message::SlaveState(s) => {
                self.states += 1;
                let dwell = self.received.echo(s.applied_cmd_seq, log_ns);
                if let Some((_, d)) = dwell {
                    self.dwell.record_ns(d);
                }
                return dwell;
            }
            Message::Event(e) if e.site.as_str() != "master" => {
                self.events.push(Logged { log_ns, msg: *e });
            }
            Message::Event(_) | Message::MasterState(_) => {}
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_echo_retires_every_command_up_to_it() {
        let mut r = RoundTrips::default();
        for seq in 1..=5 {
            r.command(seq, seq * 1000);
        }
        assert_eq!(r.echo(2, 2500), Some((2, 500)));
        assert_eq!(r.echo(2, 2600), None, "a repeated echo is not a round trip");
        assert_eq!(r.echo(1, 2700), None, "nor an older one");
        assert_eq!(r.echo(5, 9000), Some((5, 4000)));
        assert!(
            r.pending.len() == 1,
            "only the echoed command's entry is left"
        );
        assert_eq!(r.echo(9, 9500), None, "a command never recorded");
        assert!(r.pending.is_empty());
    }

    #[test]
    fn the_join_matches_either_order_and_forgets_what_was_skipped() {
        let mut j = Join::default();
        j.rtt(1, 900);
        j.dwell(1, 100);
        j.dwell(2, 150);
        j.rtt(2, 1150);
        // The master never saw 3's echo; the slave never echoed 4.
        j.dwell(3, 120);
        j.rtt(4, 2000);
        j.dwell(5, 100);
        j.rtt(5, 1100);
        assert_eq!(j.transport.count(), 3);
        assert_eq!(j.transport.quantiles_ns().max, 1000.0);
        assert!(j.rtt.is_empty() && j.dwell.is_empty(), "{j:?}");
    }
}
