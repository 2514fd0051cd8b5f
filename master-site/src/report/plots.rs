//! The report's plots (PNG and SVG each, via `teleop_synth::plot`): x_m against n_p·x_s and
//! f_ma against n_f·f_e over time (axis 0, the slave's values as the master received them),
//! and histograms of the round-trip time and the loop period.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_synth::plot::{histogram, line_plot, LinePlot, Series};

use super::extract::MasterData;
use super::metrics::Report;

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.to_owned(),
        points,
    }
}

fn time_series(m: &MasterData, report: &Report) -> [Vec<(f64, f64)>; 4] {
    let t0 = m.ticks.first().map_or(0, |t| t.msg.master_time_ns);
    let mut out: [Vec<(f64, f64)>; 4] = Default::default();
    for t in &m.ticks {
        let ts = t.msg.master_time_ns.saturating_sub(t0) as f64 * 1e-9;
        let first = |a: &teleop_protocol::Axes| a.as_slice().first().copied().unwrap_or(f64::NAN);
        out[0].push((ts, first(&t.msg.x_m)));
        out[2].push((ts, first(&t.msg.f_ma)));
        if let Some(s) = t.msg.slave_state {
            out[1].push((ts, report.n_p * first(&s.x_s)));
            out[3].push((ts, report.n_f * first(&s.f_e)));
        }
    }
    out
}

fn rtt_ms(m: &MasterData) -> Vec<f64> {
    let sent: HashMap<u64, u64> = m.commands.iter().map(|c| (c.msg.seq, c.log_ns)).collect();
    let mut last = 0;
    let mut v = Vec::new();
    for s in &m.states {
        let seq = s.msg.applied_cmd_seq;
        if seq > last {
            last = seq;
            if let Some(t) = sent.get(&seq) {
                v.push(s.log_ns.saturating_sub(*t) as f64 * 1e-6);
            }
        }
    }
    v
}

/// Writes `positions`, `forces`, `rtt_histogram` and `loop_period_histogram` (`.png` and
/// `.svg`) into `dir`; returns the paths written.
pub fn write_plots(m: &MasterData, report: &Report, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let [x_m, x_s, f_ma, f_e] = time_series(m, report);
    let mut written = Vec::new();
    let pos = [
        series("x_m", x_m),
        series(&format!("n_p·x_s (n_p = {})", report.n_p), x_s),
    ];
    written.extend(line_plot(
        &dir.join("positions"),
        &LinePlot {
            title: "Master position against scaled slave position",
            x_label: "time (s)",
            y_label: "position (m)",
            log_x: false,
            series: &pos,
        },
    )?);
    let forces = [
        series("f_ma", f_ma),
        series(&format!("n_f·f_e (n_f = {})", report.n_f), f_e),
    ];
    written.extend(line_plot(
        &dir.join("forces"),
        &LinePlot {
            title: "Master actuator force against scaled environment force",
            x_label: "time (s)",
            y_label: "force (N)",
            log_x: false,
            series: &forces,
        },
    )?);
    let rtt = rtt_ms(m);
    written.extend(histogram(
        &dir.join("rtt_histogram"),
        "Round-trip time (command sent to echo received, master clock)",
        "round-trip time (ms)",
        &rtt,
        60,
    )?);
    let periods: Vec<f64> = m
        .ticks
        .windows(2)
        .map(|w| {
            w[1].msg
                .master_time_ns
                .saturating_sub(w[0].msg.master_time_ns) as f64
                * 1e-3
        })
        .collect();
    written.extend(histogram(
        &dir.join("loop_period_histogram"),
        "Master loop period",
        "period (µs)",
        &periods,
        60,
    )?);
    Ok(written)
}
