//! The report of a run, computed from its recordings alone (so `master-site report` and the
//! demo give the same numbers), and its plots.
//!
//! From the master's recording: commands sent (topic `cmd`), slave states received (`state`),
//! round-trip times (first echo of each command's sequence number, receipt time minus send
//! time, both master clock — see [`master_site::rtt`]), loop periods (differences of the master
//! states' tick times), deadline misses (the count the loop wrote into its closing event, or
//! else the gaps in the tick numbers), and the tracking metrics of
//! `teleop_synth::sim::Trace` over the engaged ticks, with the slave state the controller used
//! (so `x_s` and `f_e` are as the master saw them: the return delay is part of the error).
//! From the slave's recording when given (otherwise from the states the master received):
//! watchdog trips (the slave's transitions into safe mode for `CommandTimeout`), rejected
//! commands, and the slave's dwell (command receipt to the state echoing it, slave clock).

//!
//! `report` streams the recordings (`teleop_protocol::reader` reads a chunk at a time; the
//! metrics are accumulators, [`accumulate`]), so its memory does not grow with a session's
//! length; the quantiles are within 0.1 % of the exact ones. [`compute`] gives the same numbers
//! from recordings already in memory.

mod accumulate;
mod energy;
mod envelope;
mod extract;
mod metrics;
mod plots;

pub use energy::{network_energy, NetworkEnergy};
pub use extract::{Logged, MasterData, SlaveData};
pub use metrics::{
    compute, report_of, Accumulated, AgainstFloor, FloorFigures, Report, MIN_CONTACT_N,
};
pub use plots::write_plots;

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use teleop_protocol::reader::{Item, Items, Recording};
use teleop_protocol::McapReader;

/// Reads a recording, tolerating a truncated end (a killed process); says which file failed.
pub fn read_recording(path: &Path) -> Result<Recording> {
    let reader = McapReader::open(path)?; // its error names the file
    let rec = reader.read_recovering();
    if rec.messages.is_empty() {
        anyhow::bail!(
            "recording {} holds no teleop messages{}",
            path.display(),
            rec.truncated
                .as_ref()
                .map(|t| format!(" (reading stopped: {t})"))
                .unwrap_or_default()
        );
    }
    Ok(rec)
}

/// Reads the recordings, computes the report, writes `report.json` and the plots into `out`.
pub fn write_report(
    master: &Path,
    slave: Option<&Path>,
    out: &Path,
) -> Result<(Report, Vec<std::path::PathBuf>)> {
    let acc = accumulate_files(master, slave)?;
    let report = report_of(&acc);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let mut files = vec![path];
    files.extend(write_plots(&acc, &report, out)?);
    Ok((report, files))
}

/// One recording being streamed: its items, what was seen, whether it ended.
struct Stream<'a> {
    path: &'a Path,
    items: Items<'a>,
    messages: u64,
    stopped: Option<String>,
    done: bool,
}

impl<'a> Stream<'a> {
    fn new(path: &'a Path, reader: &'a McapReader) -> Self {
        Self {
            path,
            items: reader.items(),
            messages: 0,
            stopped: None,
            done: false,
        }
    }

    /// The next message (log time and message); `None` at the end. Metadata go to `metadata`
    /// (the first `teleop` record); undecodable messages are passed over, as the in-memory
    /// reader does.
    fn next(
        &mut self,
        metadata: Option<&mut BTreeMap<String, String>>,
    ) -> Option<(u64, teleop_protocol::Message)> {
        let mut metadata = metadata;
        while !self.done {
            match self.items.next() {
                None => self.done = true,
                Some(Item::Message(Ok(m))) => {
                    self.messages += 1;
                    return Some((m.log_time_ns, m.message));
                }
                Some(Item::Message(Err(_))) => {}
                Some(Item::Metadata(name, map)) => {
                    if let Some(meta) = metadata.as_deref_mut() {
                        if name == teleop_protocol::recorder::METADATA_NAME && meta.is_empty() {
                            *meta = map;
                        }
                    }
                }
                Some(Item::Stopped(why)) => {
                    self.stopped = Some(why);
                    self.done = true;
                }
            }
        }
        None
    }

    /// An error unless the recording held a message.
    fn check(&self) -> Result<()> {
        if self.messages == 0 {
            anyhow::bail!(
                "recording {} holds no teleop messages{}",
                self.path.display(),
                self.stopped
                    .as_ref()
                    .map(|t| format!(" (reading stopped: {t})"))
                    .unwrap_or_default()
            );
        }
        Ok(())
    }
}

/// Streams the master's recording and the slave's, if given, into the report's accumulators,
/// reading the two files side by side — whichever has echoed the lower command sequence number
/// next — so the round trips wait for their dwells only as long as the files are apart.
pub fn accumulate_files(master: &Path, slave: Option<&Path>) -> Result<Accumulated> {
    let open = |p: &Path| {
        McapReader::open(p).map_err(anyhow::Error::from) // its error names the file
    };
    let m_reader = open(master)?;
    let s_reader = slave.map(open).transpose()?;
    let mut m = Stream::new(master, &m_reader);
    let mut s = slave.zip(s_reader.as_ref()).map(|(p, r)| Stream::new(p, r));
    // The metadata record comes first in teleop's recordings; the scales it holds are needed
    // before the first message.
    let mut metadata = BTreeMap::new();
    let first = m.next(Some(&mut metadata));
    let mut acc = Accumulated::new(metadata, s.is_some());
    if let Some((t, msg)) = first {
        acc.push_master(t, &msg);
    }
    loop {
        let slave_next = s
            .as_ref()
            .is_some_and(|s| !s.done && (m.done || acc.join.slave_behind()));
        if slave_next {
            if let Some((t, msg)) = s.as_mut().and_then(|s| s.next(None)) {
                acc.push_slave(t, &msg);
            }
        } else if !m.done {
            if let Some((t, msg)) = m.next(None) {
                acc.push_master(t, &msg);
            }
        } else {
            break;
        }
    }
    m.check()?;
    if let Some(s) = &s {
        s.check()?;
    }
    if let Some(t) = m.stopped {
        acc.truncated.insert("master".into(), t);
    }
    if let Some(t) = s.and_then(|s| s.stopped) {
        acc.truncated.insert("slave".into(), t);
    }
    Ok(acc)
}

fn opt(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or_else(|| "n/a".to_owned(), |x| format!("{:.3} {unit}", x * scale))
}

/// A short human summary of a report.
pub fn human(r: &Report, out: &Path, files: &[std::path::PathBuf]) -> String {
    let names: Vec<String> = files
        .iter()
        .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    let transport = r
        .transport_rtt_ms
        .map(|t| format!(" (network and stacks: p50 {:.3} ms)", t.p50))
        .unwrap_or_default();
    let alarm = if r.divergence_trips > 0 {
        format!(
            "  DIVERGENCE: the closed loop diverged ({} trip(s)): the master faded out, \
             disengaged the slave and stopped the run\n",
            r.divergence_trips
        )
    } else {
        String::new()
    };
    let floor = match (r.floor, r.against_floor) {
        (Some(f), Some(a)) => format!(
            "\n  machine floor   an idle loop beside it: {} of {} deadlines missed, |period − Ts| p99 \
             {:.1} µs; the loop against it: misses ×{}, p99 error ×{}",
            f.deadline_misses,
            f.ticks,
            f.period_error_p99_us,
            a.deadline_miss_ratio
                .map_or_else(|| "n/a (the floor missed none)".to_owned(), |x| format!("{x:.2}")),
            a.period_error_p99_ratio
                .map_or_else(|| "n/a".to_owned(), |x| format!("{x:.2}")),
        ),
        _ => String::new(),
    };
    format!(
        "{alarm}teleop run: {controller}, {link}\n\
         \x20 duration        {dur:.2} s ({engaged:.2} s engaged, {faults} fault(s))\n\
         \x20 round trip      p50 {r50:.3} ms  p99 {r99:.3} ms  max {rmax:.3} ms{transport}\n\
         \x20 loop period     p50 {p50:.1} µs  p99 {p99:.1} µs  max {pmax:.1} µs  deadline misses {misses}{floor}\n\
         \x20 messages        {sent} commands sent, {recv} states received, {rej} rejected, {wd} watchdog trip(s)\n\
         \x20 tracking        rms(x_m − n_p·x_s) = {rms}; force scale achieved {scale} (n_f = {n_f})\n\
         \x20 files in {dir}: {names}",
        controller = r.controller,
        link = if r.link.is_empty() { "link unknown" } else { r.link.as_str() },
        dur = r.duration_s,
        engaged = r.engaged_s,
        faults = r.master_faults,
        r50 = r.rtt_ms.p50,
        r99 = r.rtt_ms.p99,
        rmax = r.rtt_ms.max,
        p50 = r.loop_period_us.p50,
        p99 = r.loop_period_us.p99,
        pmax = r.loop_period_us.max,
        misses = r.deadline_misses,
        sent = r.commands_sent,
        recv = r.states_received,
        rej = r.rejected_messages,
        wd = r.watchdog_trips,
        rms = opt(r.position_tracking_rms_m, 1e3, "mm"),
        scale = r.force_scale_achieved.map_or_else(|| "n/a (no contact)".to_owned(), |s| format!("{s:.2}")),
        n_f = r.n_f,
        dir = out.display(),
        names = names.join(", "),
    )
}

#[cfg(test)]
mod tests {
    use super::{human, Report};

    #[test]
    fn a_divergence_heads_the_summary_and_a_clean_run_says_nothing_of_it() {
        let out = std::path::Path::new("out");
        let clean = human(&Report::default(), out, &[]);
        assert!(!clean.contains("DIVERGENCE"), "{clean}");
        let diverged = Report {
            divergence_trips: 1,
            ..Report::default()
        };
        let text = human(&diverged, out, &[]);
        assert!(
            text.starts_with("  DIVERGENCE: the closed loop diverged (1 trip(s))"),
            "{text}"
        );
    }
}
