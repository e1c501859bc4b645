//! A minimal SVG line-plot writer for `launcher report`: stacked panels sharing a time axis,
//! solid and dashed polylines, axis ticks and a legend. Hand-written because plotters lays out
//! text with a TrueType font it must find or be given, and this machine kind has none; an
//! SVG viewer renders `<text>` itself.

use std::fmt::Write;

/// One line of a panel.
pub struct Line {
    /// Legend label (empty: no legend entry).
    pub label: String,
    /// CSS colour.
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

fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= n as f64)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(t);
        t += step;
    }
    out
}

/// Renders panels stacked vertically, `title` on top, into an SVG document.
pub fn render(title: &str, panels: &[Panel]) -> String {
    let (w, ph, left, right, top) = (900.0, 220.0, 80.0, 170.0, 40.0);
    let h = top + ph * panels.len() as f64 + 40.0;
    let tmax = panels
        .iter()
        .flat_map(|p| p.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)))
        .fold(0.0, f64::max)
        .max(1e-3);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(
        s,
        r#"<rect width="100%" height="100%" fill="white"/><text x="{}" y="24" font-size="16" text-anchor="middle">{title}</text>"#,
        w / 2.0
    );
    for (k, p) in panels.iter().enumerate() {
        let y0 = top + ph * k as f64 + 10.0;
        let (pw, phh) = (w - left - right, ph - 40.0);
        let vals = p
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1))
            .filter(|v| v.is_finite());
        let (mut lo, mut hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = ((hi - lo) * 0.05).max(1e-6);
        let (lo, hi) = (lo - pad, hi + pad);
        let x = |t: f64| left + t / tmax * pw;
        let y = |v: f64| y0 + phh - (v - lo) / (hi - lo) * phh;
        let _ = writeln!(
            s,
            r##"<rect x="{left}" y="{y0}" width="{pw}" height="{phh}" fill="none" stroke="#444"/>"##
        );
        for t in nice_ticks(0.0, tmax, 8) {
            let _ = writeln!(
                s,
                r##"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}" stroke="#ddd"/><text x="{0}" y="{3}" text-anchor="middle">{t:.1}</text>"##,
                x(t),
                y0,
                y0 + phh,
                y0 + phh + 14.0
            );
        }
        let ticks = nice_ticks(lo, hi, 5);
        let step = if ticks.len() > 1 {
            ticks[1] - ticks[0]
        } else {
            1.0
        };
        let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
        for v in ticks {
            // + 0.0 turns -0.0 into 0.0.
            let label = format!("{:.*}", decimals, v + 0.0);
            let _ = writeln!(
                s,
                r##"<line x1="{left}" y1="{0}" x2="{1}" y2="{0}" stroke="#ddd"/><text x="{2}" y="{3}" text-anchor="end">{label}</text>"##,
                y(v),
                left + pw,
                left - 4.0,
                y(v) + 4.0
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="16" y="{0}" transform="rotate(-90 16 {0})" text-anchor="middle">{1}</text>"#,
            y0 + phh / 2.0,
            p.ylabel
        );
        let mut legend = 0;
        for l in &p.lines {
            let pts: String = l
                .points
                .iter()
                .filter(|p| p.1.is_finite())
                .map(|&(t, v)| format!("{:.1},{:.1} ", x(t), y(v)))
                .collect();
            let dash = if l.dashed {
                r#" stroke-dasharray="6 4""#
            } else {
                ""
            };
            let _ = writeln!(
                s,
                r#"<polyline points="{pts}" fill="none" stroke="{}" stroke-width="1.5"{dash}/>"#,
                l.color
            );
            if !l.label.is_empty() {
                let ly = y0 + 14.0 + 16.0 * legend as f64;
                let _ = writeln!(
                    s,
                    r#"<line x1="{0}" y1="{ly}" x2="{1}" y2="{ly}" stroke="{2}" stroke-width="2"{dash}/><text x="{3}" y="{4}">{5}</text>"#,
                    left + pw + 10.0,
                    left + pw + 34.0,
                    l.color,
                    left + pw + 40.0,
                    ly + 4.0,
                    l.label
                );
                legend += 1;
            }
        }
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">t (s)</text></svg>"#,
        left + (w - left - right) / 2.0,
        h - 8.0
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            nice_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        let t = nice_ticks(-0.03, 0.07, 5);
        assert!(t.first().is_some_and(|v| *v >= -0.03) && t.last().is_some_and(|v| *v <= 0.07));
    }

    #[test]
    fn renders_a_document_with_every_line() {
        let p = Panel {
            ylabel: "x (m)".into(),
            lines: vec![Line {
                label: "run".into(),
                color: "blue",
                dashed: false,
                points: vec![(0.0, 0.0), (1.0, 1.0)],
            }],
        };
        let svg = render("t", &[p]);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<polyline").count(), 1);
    }
}
