//! The plots of `launcher report` (stacked panels of quantities over time) and `launcher
//! timing` (latency histograms), drawn with `plotters` into SVG. Its SVG backend writes
//! `<text>` elements that the viewer lays out, so no font file is needed.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// The colours of overlaid runs, in order.
pub const COLORS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];

/// One line of a panel.
pub struct Line {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// CSS colour, `#rrggbb` or `black`.
    pub color: &'static str,
    /// Dashed (commands, bounds) or solid (states).
    pub dashed: bool,
    /// (t, value) points.
    pub points: Vec<(f64, f64)>,
}

/// One panel: a quantity over time.
pub struct Panel {
    /// Y-axis label.
    pub ylabel: String,
    /// The lines.
    pub lines: Vec<Line>,
}

/// Width of a plot, and the height of one of its panels (px).
const WIDTH: u32 = 900;
const PANEL: u32 = 220;

fn rgb(css: &str) -> RGBColor {
    let hex = css.strip_prefix('#').unwrap_or("");
    let byte = |i: usize| u8::from_str_radix(hex.get(i..i + 2).unwrap_or("00"), 16).unwrap_or(0);
    RGBColor(byte(0), byte(2), byte(4))
}

fn plotting<E: std::error::Error + Send + Sync + 'static>(
    e: DrawingAreaErrorKind<E>,
) -> anyhow::Error {
    anyhow!("drawing the plot: {e}")
}

/// The panels stacked vertically on one time axis, `title` on top: an SVG document.
pub fn lines(title: &str, panels: &[Panel]) -> Result<String> {
    let tmax = panels
        .iter()
        .flat_map(|p| p.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)))
        .fold(0.0, f64::max)
        .max(1e-3);
    let mut svg = String::new();
    {
        let height = 40 + PANEL * panels.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plotting)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(plotting)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (p, area) in panels.iter().zip(&areas) {
            panel(area, p, tmax)?;
        }
        root.present().map_err(plotting)?;
    }
    Ok(svg)
}

fn panel(area: &DrawingArea<SVGBackend, Shift>, p: &Panel, tmax: f64) -> Result<()> {
    let (lo, hi) = p
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.05).max(1e-6);
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..tmax, (lo - pad)..(hi + pad))
        .map_err(plotting)?;
    mesh(&mut chart, "t (s)", p.ylabel.as_str())?;
    draw_lines(&mut chart, &p.lines, SeriesLabelPosition::MiddleRight)
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The grid, the tick labels and the axis captions of `chart`, as every plot draws them.
fn mesh(chart: &mut Chart<'_, '_>, xlabel: &str, ylabel: &str) -> Result<()> {
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plotting)
}

/// Draws `lines` on `chart` (dashed ones dashed, in the legend too), and the legend of
/// those with a label at `legend`.
fn draw_lines<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    lines: &[Line],
    legend: SeriesLabelPosition,
) -> Result<()> {
    for l in lines {
        let color = rgb(l.color);
        let style = color.stroke_width(if l.dashed { 1 } else { 2 });
        let points = l
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let drawn = if l.dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 6, 4, style))
                .map_err(plotting)?
        } else {
            chart
                .draw_series(LineSeries::new(points, style))
                .map_err(plotting)?
        };
        if !l.label.is_empty() {
            let dashed = l.dashed;
            drawn.label(l.label.as_str()).legend(move |(x, y)| {
                let part = |a: i32, b: i32| PathElement::new(vec![(x + a, y), (x + b, y)], style);
                let gap = if dashed { 4 } else { 0 };
                EmptyElement::at((0, 0)) + part(0, 8 - gap) + part(8, 16 - gap) + part(16, 24)
            });
        }
    }
    if lines.iter().any(|l| !l.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(legend)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plotting)?;
    }
    Ok(())
}

/// One panel of y against x (a path seen from above), with the same scale on both axes.
pub fn xy(title: &str, xlabel: &str, ylabel: &str, lines: &[Line]) -> Result<String> {
    let pts = || {
        lines
            .iter()
            .flat_map(|l| l.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let (x0, x1, y0, y1) = pts().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), p| (a.min(p.0), b.max(p.0), c.min(p.1), d.max(p.1)),
    );
    let (x0, x1, y0, y1) = if x0.is_finite() {
        (x0, x1, y0, y1)
    } else {
        (0.0, 1.0, 0.0, 1.0)
    };
    // Equal scales: the larger span on both, centred.
    let span = (x1 - x0).max(y1 - y0).max(1e-6) * 1.1;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    // Below the path, room for the legend (a row a labelled line), on the same scale.
    let (width, margin, x_labels, y_labels, title_px) = (700u32, 10u32, 42u32, 60u32, 40u32);
    let plot_px = width - 2 * margin - y_labels;
    let rows = lines.iter().filter(|l| !l.label.is_empty()).count() as u32;
    let room_px = if rows > 0 { 24 + 19 * rows } else { 0 };
    let room = span * f64::from(room_px) / f64::from(plot_px);
    let height = title_px + 2 * margin + x_labels + plot_px + room_px;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plotting)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(plotting)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(margin)
            .x_label_area_size(x_labels)
            .y_label_area_size(y_labels)
            .build_cartesian_2d(
                (cx - span / 2.0)..(cx + span / 2.0),
                (cy - span / 2.0 - room)..(cy + span / 2.0),
            )
            .map_err(plotting)?;
        mesh(&mut chart, xlabel, ylabel)?;
        draw_lines(&mut chart, lines, SeriesLabelPosition::LowerMiddle)?;
        root.present().map_err(plotting)?;
    }
    Ok(svg)
}

/// One histogram of [`histograms`].
pub struct Histogram {
    /// Its caption.
    pub name: &'static str,
    /// Its percentiles (us).
    pub percentiles: crate::summary::Percentiles5,
    /// Samples.
    pub samples: u64,
    /// Each value (us) with its count.
    pub weighted_us: Vec<(f64, u64)>,
}

/// Histograms of latency samples (us), one panel each, counts on a log scale and the range
/// cut at 1.05 p99.9 (the rest in the last bin) so one outlier does not flatten the plot.
pub fn histograms(title: &str, hists: &[Histogram]) -> Result<String> {
    let mut svg = String::new();
    {
        let height = 40 + 200 * hists.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plotting)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(plotting)?;
        let areas = root.split_evenly((hists.len().max(1), 1));
        for (h, area) in hists.iter().zip(&areas) {
            histogram(area, h)?;
        }
        root.present().map_err(plotting)?;
    }
    Ok(svg)
}

fn histogram(area: &DrawingArea<SVGBackend, Shift>, h: &Histogram) -> Result<()> {
    let (name, p) = (h.name, &h.percentiles);
    let hi = p.p99_9.max(1.0) * 1.05;
    const BINS: usize = 60;
    let mut count = [0u64; BINS];
    for &(x, n) in &h.weighted_us {
        let b = ((x.max(0.0) / hi) * BINS as f64) as usize;
        count[b.min(BINS - 1)] += n;
    }
    let cmax = count.iter().copied().max().unwrap_or(1).max(1) as f64;
    let caption = format!(
        "{name} ({} samples): p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1} us",
        h.samples, p.p50, p.p99, p.p99_9, p.max
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..hi, (0.5..cmax * 2.0).log_scale())
        .map_err(plotting)?;
    chart
        .configure_mesh()
        .x_desc("us")
        .y_desc("count (log)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plotting)?;
    let w = hi / BINS as f64;
    chart
        .draw_series(
            count
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(b, &c)| {
                    let x = b as f64 * w;
                    Rectangle::new([(x, 0.5), (x + 0.9 * w, c as f64)], rgb("#4477aa").filled())
                }),
        )
        .map_err(plotting)?;
    Ok(())
}

/// The range of `v`'s finite values, widened where it is a point.
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(lo.abs() * 1e-3).max(1e-12);
    (lo - pad, hi + pad)
}

/// A campaign figure's distribution: a histogram of `values` (linear counts, 30 bins over
/// their range), its caption `name`.
pub fn spread(name: &str, values: &[f64]) -> Result<String> {
    let (lo, hi) = span(values.iter().copied());
    const BINS: usize = 30;
    let w = (hi - lo) / BINS as f64;
    let mut count = [0u64; BINS];
    for x in values.iter().filter(|x| x.is_finite()) {
        count[(((x - lo) / w) as usize).min(BINS - 1)] += 1;
    }
    let cmax = count.iter().copied().max().unwrap_or(1).max(1) as f64;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 320)).into_drawing_area();
        root.fill(&WHITE).map_err(plotting)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{name} ({} runs)", values.len()),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(42)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0.0..cmax * 1.1)
            .map_err(plotting)?;
        mesh(&mut chart, name, "runs")?;
        chart
            .draw_series(
                count
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(b, &c)| {
                        let x = lo + b as f64 * w;
                        Rectangle::new([(x, 0.0), (x + 0.9 * w, c as f64)], rgb("#4477aa").filled())
                    }),
            )
            .map_err(plotting)?;
        root.present().map_err(plotting)?;
    }
    Ok(svg)
}

/// A campaign figure against a varied key: a point a run.
pub fn scatter(xlabel: &str, ylabel: &str, points: &[(f64, f64)]) -> Result<String> {
    let (x0, x1) = span(points.iter().map(|p| p.0));
    let (y0, y1) = span(points.iter().map(|p| p.1));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(plotting)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{ylabel} against {xlabel}"), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plotting)?;
        mesh(&mut chart, xlabel, ylabel)?;
        chart
            .draw_series(
                points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|&p| Circle::new(p, 3, rgb("#d62728").filled())),
            )
            .map_err(plotting)?;
        root.present().map_err(plotting)?;
    }
    Ok(svg)
}

/// Measured points (circles, `color`) and curves fitted to them (`lines`) on one chart: the
/// figures of `launcher identify`.
pub fn measured(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    marks: &[(&'static str, Vec<(f64, f64)>)],
    lines: &[Line],
) -> Result<String> {
    let all = || {
        marks
            .iter()
            .flat_map(|m| m.1.iter())
            .chain(lines.iter().flat_map(|l| l.points.iter()))
    };
    let (x0, x1) = span(all().map(|p| p.0));
    let (y0, y1) = span(all().map(|p| p.1));
    let pad = 0.05 * (y1 - y0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(plotting)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(plotting)?;
        mesh(&mut chart, xlabel, ylabel)?;
        for (color, pts) in marks {
            chart
                .draw_series(
                    pts.iter()
                        .filter(|p| p.0.is_finite() && p.1.is_finite())
                        .map(|&p| Circle::new(p, 3, rgb(color).filled())),
                )
                .map_err(plotting)?;
        }
        draw_lines(&mut chart, lines, SeriesLabelPosition::UpperLeft)?;
        root.present().map_err(plotting)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_campaign_s_plots_draw_every_run() {
        let v = [1.0, 1.5, 1.5, 2.0, 7.0];
        let svg = spread("tracking.position_rms_m", &v).expect("a histogram");
        assert!(svg.contains("tracking.position_rms_m (5 runs)"));
        // One bar a filled bin: 1.0, 1.5 (twice), 2.0 and 7.0 fall in four bins.
        assert_eq!(svg.matches("<rect").count() - 1, 4, "{svg}");
        let pts = [(0.0, 1.0), (1.0, 2.0), (2.0, f64::NAN)];
        let svg = scatter("run.seed", "rms", &pts).expect("a scatter");
        assert_eq!(svg.matches("<circle").count(), 2, "the finite points");
        // One value alone still has a range to draw in.
        assert!(spread("one", &[3.0]).is_ok());
    }

    #[test]
    fn a_plot_has_every_line_its_labels_and_its_legend() {
        let p = Panel {
            ylabel: "x (m)".into(),
            lines: vec![
                Line {
                    label: "run".into(),
                    color: "#1f77b4",
                    dashed: false,
                    points: vec![(0.0, 0.0), (1.0, 1.0), (2.0, f64::NAN), (3.0, 0.5)],
                },
                Line {
                    label: String::new(),
                    color: "black",
                    dashed: true,
                    points: vec![(0.0, 1.0), (3.0, 1.0)],
                },
            ],
        };
        let svg = lines("Fig. t", &[p]).expect("drawn");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("Fig. t") && svg.contains("x (m)") && svg.contains("\nrun\n"));
        assert!(
            svg.contains("#1F77B4") || svg.contains("#1f77b4"),
            "the line's colour"
        );
        assert_eq!(rgb("#1f77b4"), RGBColor(0x1f, 0x77, 0xb4));
        assert_eq!(rgb("black"), RGBColor(0, 0, 0));
    }

    #[test]
    fn a_histogram_counts_every_sample() {
        let v: Vec<f64> = (0..1000).map(|i| f64::from(i % 100)).collect();
        let of = |name, v: &[f64]| Histogram {
            name,
            percentiles: crate::summary::Percentiles5::of(v),
            samples: v.len() as u64,
            weighted_us: v.iter().map(|&x| (x, 1)).collect(),
        };
        let svg = histograms("latency", &[of("hop", &v), of("empty", &[])]).expect("drawn");
        assert!(svg.contains("hop (1000 samples)") && svg.contains("empty (0 samples)"));
        // 60 bins over 0..1.05 p99.9 (104 us): every bin up to 99 us has samples.
        assert!(
            svg.matches("<rect").count() >= 55,
            "{}",
            svg.matches("<rect").count()
        );
    }
}
