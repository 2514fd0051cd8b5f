//! The report's plots (PNG and SVG each, via `teleop_synth::plot`): x_m against n_p·x_s and
//! f_ma against n_f·f_e over time (axis 0, the slave's values as the master received them; a
//! min/max envelope of at most a few thousand points, [`super::envelope`]), and histograms of
//! the round-trip time and the loop period (from the report's own histograms).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use teleop_synth::plot::{binned_histogram, line_plot, LinePlot, Series};

use super::metrics::{Accumulated, Report};
use teleop_site::histogram::Histogram;

/// Bars of the histogram plots.
const BARS: usize = 60;

fn series(name: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        name: name.to_owned(),
        points,
    }
}

/// `BARS` equal bins over the histogram's range, in the unit `divisor` makes of ns; the lower
/// edge of the range and the bin width.
fn bars(h: &Histogram, divisor: f64) -> (f64, f64, Vec<u64>) {
    let q = h.quantiles_ns();
    let (lo, hi) = (q.min / divisor, q.max / divisor);
    let width = (hi - lo) / BARS as f64;
    let mut counts = vec![0u64; BARS];
    for (v, c) in h.buckets() {
        let i = (((v / divisor - lo) / width) as usize).min(BARS - 1);
        counts[i] += c;
    }
    (lo, width, counts)
}

/// Writes `positions`, `forces`, `rtt_histogram` and `loop_period_histogram` (`.png` and
/// `.svg`) into `dir`; returns the paths written.
pub fn write_plots(acc: &Accumulated, report: &Report, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let [x_m, x_s, f_ma, f_e] = &acc.master.series.lines;
    let mut written = Vec::new();
    let pos = [
        series("x_m", x_m.points()),
        series(&format!("n_p·x_s (n_p = {})", report.n_p), x_s.points()),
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
        series("f_ma", f_ma.points()),
        series(&format!("n_f·f_e (n_f = {})", report.n_f), f_e.points()),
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
    let (lo, width, counts) = bars(&acc.master.rtt, 1e6);
    written.extend(binned_histogram(
        &dir.join("rtt_histogram"),
        "Round-trip time (command sent to echo received, master clock)",
        "round-trip time (ms)",
        lo,
        width,
        &counts,
    )?);
    let (lo, width, counts) = bars(&acc.master.periods, 1e3);
    written.extend(binned_histogram(
        &dir.join("loop_period_histogram"),
        "Master loop period",
        "period (µs)",
        lo,
        width,
        &counts,
    )?);
    Ok(written)
}
