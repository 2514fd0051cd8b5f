//! Line plots and histograms written as both PNG and SVG, in pure Rust (plotters, with the
//! DejaVu Sans font compiled in so a fresh machine needs no system fonts).

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Result, SynthError};

/// One curve: a legend name and its points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points `(x, y)`; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
}

/// What a line plot shows.
#[derive(Clone, Debug)]
pub struct LinePlot<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// Label of the x axis (with unit).
    pub x_label: &'a str,
    /// Label of the y axis (with unit).
    pub y_label: &'a str,
    /// Logarithmic x axis (Bode plots).
    pub log_x: bool,
    /// The curves.
    pub series: &'a [Series],
}

const SIZE: (u32, u32) = (900, 540);
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(100, 100, 100),
];

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // Registration only fails for a malformed font; the bundled one is not, and text then
        // falls back to nothing rather than failing the plot.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn plot_err(e: impl std::fmt::Display) -> SynthError {
    SynthError::InvalidArgument(format!("plot: {e}"))
}

fn range(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (1.0, 10.0) } else { (0.0, 1.0) };
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        let pad = if log {
            lo * 0.5
        } else {
            lo.abs().max(1.0) * 0.05
        };
        return (lo - pad, hi + pad);
    }
    if log {
        (lo, hi)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &LinePlot,
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let xs = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0));
    let ys = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1));
    let (x0, x1) = range(xs, p.log_x);
    let (y0, y1) = range(ys, false);
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(p.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart.map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(p.x_label)
                .y_desc(p.y_label)
                .draw()
                .map_err(|e| e.to_string())?;
            for (i, s) in p.series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                let pts = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite() && (!p.log_x || *x > 0.0));
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(|e| e.to_string())?
                    .label(s.name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }};
    }
    if p.log_x {
        finish!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1));
    } else {
        finish!(builder.build_cartesian_2d(x0..x1, y0..y1));
    }
    root.present().map_err(|e| e.to_string())
}

/// Write `stem.png` and `stem.svg`; returns both paths.
pub fn line_plot(stem: &Path, plot: &LinePlot) -> Result<Vec<PathBuf>> {
    register_font();
    let (png, svg) = (stem.with_extension("png"), stem.with_extension("svg"));
    draw_lines(&BitMapBackend::new(&png, SIZE).into_drawing_area(), plot).map_err(plot_err)?;
    draw_lines(&SVGBackend::new(&svg, SIZE).into_drawing_area(), plot).map_err(plot_err)?;
    Ok(vec![png, svg])
}

/// A histogram of `values` in `bins` bins, as a step curve; writes `stem.png` and `stem.svg`.
pub fn histogram(
    stem: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> Result<Vec<PathBuf>> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = range(finite.iter().copied(), false);
    let bins = bins.max(1);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins];
    for v in &finite {
        let i = (((v - lo) / width) as usize).min(bins - 1);
        counts[i] += 1;
    }
    binned_histogram(stem, title, x_label, lo, width, &counts)
}

/// A histogram already binned: `counts[i]` samples in `[lo + i·width, lo + (i+1)·width)`
/// (for a caller that streams its samples into bins instead of keeping them).
pub fn binned_histogram(
    stem: &Path,
    title: &str,
    x_label: &str,
    lo: f64,
    width: f64,
    counts: &[u64],
) -> Result<Vec<PathBuf>> {
    let mut points = Vec::with_capacity(2 * counts.len() + 2);
    points.push((lo, 0.0));
    for (i, c) in counts.iter().enumerate() {
        let x = lo + i as f64 * width;
        points.push((x, *c as f64));
        points.push((x + width, *c as f64));
    }
    points.push((lo + counts.len() as f64 * width, 0.0));
    let series = [Series {
        name: format!("{} samples", counts.iter().sum::<u64>()),
        points,
    }];
    line_plot(
        stem,
        &LinePlot {
            title,
            x_label,
            y_label: "count",
            log_x: false,
            series: &series,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_png_and_svg() {
        let dir = std::env::temp_dir().join(format!("teleop-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = [Series {
            name: "x²".into(),
            points: (1..100).map(|i| (i as f64, (i * i) as f64)).collect(),
        }];
        let files = line_plot(
            &dir.join("sq"),
            &LinePlot {
                title: "t",
                x_label: "ω (rad/s)",
                y_label: "y",
                log_x: true,
                series: &s,
            },
        )
        .unwrap();
        for f in &files {
            assert!(
                std::fs::metadata(f).unwrap().len() > 1000,
                "{}",
                f.display()
            );
        }
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        assert!(svg.contains("<svg") && svg.contains("polyline"));
        let h = histogram(&dir.join("h"), "h", "v", &[1.0, 2.0, 2.0, 3.0, f64::NAN], 3).unwrap();
        assert_eq!(h.len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
