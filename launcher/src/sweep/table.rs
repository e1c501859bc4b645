//! A campaign's result, made from its runs' summaries alone: `runs.csv` (one row a run: its
//! varied values, outcome and simulated figures), `wall.csv` (what depends on the machine:
//! wall time, the real-time factor), `report.md` (the success rate, each figure's spread,
//! the runs that did worst, each with the command that flies it again exactly).

use super::campaign::{Campaign, Run};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// Figures that depend on the machine, not on the flight: kept out of `runs.csv`.
const WALL: [&str; 2] = ["wall_time_s", "realtime_factor"];

/// One row.
struct Row {
    run: u64,
    values: Vec<String>,
    sets: Vec<String>,
    outcome: String,
    why: Vec<String>,
    /// The figures as the summary wrote them (an integer stays one), empty where none.
    figures: Vec<String>,
    wall: Vec<String>,
}

/// The campaign's rows, in run order; runs without a summary yet are left out.
pub struct Table {
    rows: Vec<Row>,
    total: usize,
    figures: Vec<String>,
}

impl Table {
    /// The rows of every run of `runs` whose summary `out` holds.
    pub fn read(c: &Campaign, out: &Path, runs: &[Run]) -> Result<Self, String> {
        let figures: Vec<String> = c
            .figures
            .iter()
            .filter(|f| !WALL.contains(&f.as_str()))
            .cloned()
            .collect();
        let mut rows = Vec::new();
        for r in runs {
            let path = super::files::summary_path(out, r.index);
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            let kept: Value =
                serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
            // A summary of another run than the campaign's (the file edited, a stray copy).
            if kept["sets"] != serde_json::json!(r.sets) {
                return Err(format!(
                    "{}: its sets are not run {}'s (--set {}): another campaign's summary",
                    path.display(),
                    r.index,
                    r.sets.join(" --set ")
                ));
            }
            let s = &kept["summary"];
            let fig = |f: &str| figure_text(s, f);
            rows.push(Row {
                run: r.index,
                values: r.values.clone(),
                sets: r.sets.clone(),
                outcome: kept["outcome"].as_str().unwrap_or("failed").to_string(),
                why: strings(&kept["why"]),
                figures: figures.iter().map(|f| fig(f)).collect(),
                wall: WALL.iter().map(|f| fig(f)).collect(),
            });
        }
        Ok(Self {
            rows,
            total: runs.len(),
            figures,
        })
    }

    /// Whether every run flew and succeeded.
    pub fn all_succeeded(&self) -> bool {
        self.rows.len() == self.total && self.rows.iter().all(|r| r.outcome == "success")
    }

    /// One line: runs, successes, the rate.
    pub fn headline(&self) -> String {
        let ok = self.rows.iter().filter(|r| r.outcome == "success").count();
        format!(
            "sweep: {} of {} runs flown, {ok} successful ({:.1} %)",
            self.rows.len(),
            self.total,
            100.0 * ok as f64 / self.rows.len().max(1) as f64
        )
    }

    /// Writes `runs.csv`, `wall.csv` and `report.md` into `out`.
    pub fn write(&self, c: &Campaign, out: &Path) -> Result<(), String> {
        let mut csv = String::from("run");
        for (k, _) in &c.vary {
            write!(csv, ",{}", field(k)).ok();
        }
        csv.push_str(",outcome");
        for f in &self.figures {
            write!(csv, ",{}", field(f)).ok();
        }
        csv.push('\n');
        let mut wall = String::from("run");
        for f in WALL {
            write!(wall, ",{f}").ok();
        }
        wall.push('\n');
        for r in &self.rows {
            write!(csv, "{}", r.run).ok();
            for v in &r.values {
                write!(csv, ",{}", field(v)).ok();
            }
            write!(csv, ",{}", r.outcome).ok();
            for f in &r.figures {
                write!(csv, ",{f}").ok();
            }
            csv.push('\n');
            write!(wall, "{}", r.run).ok();
            for f in &r.wall {
                write!(wall, ",{f}").ok();
            }
            wall.push('\n');
        }
        let put = |name: &str, text: &str| {
            super::files::write_whole(&out.join(name), text).map_err(|e| e.to_string())
        };
        put("runs.csv", &csv)?;
        put("wall.csv", &wall)?;
        let plots = self.plots(c, out)?;
        put("report.md", &self.report(c, &plots))
    }

    /// `plots/`: each figure's histogram, and each figure against each varied key whose
    /// values are numbers; the files, relative to `out`.
    fn plots(&self, c: &Campaign, out: &Path) -> Result<Vec<String>, String> {
        let dir = out.join("plots");
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let slug = |s: &str| -> String {
            s.chars()
                .map(|ch| {
                    if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                        ch
                    } else {
                        '.'
                    }
                })
                .collect()
        };
        let mut files = Vec::new();
        let mut put = |name: String, svg: anyhow::Result<String>| -> Result<(), String> {
            let svg = svg.map_err(|e| format!("{name}: {e}"))?;
            super::files::write_whole(&dir.join(&name), &svg).map_err(|e| e.to_string())?;
            files.push(format!("plots/{name}"));
            Ok(())
        };
        for (i, f) in self.figures.iter().enumerate() {
            let ys: Vec<Option<f64>> = self
                .rows
                .iter()
                .map(|r| r.figures[i].parse::<f64>().ok())
                .collect();
            let values: Vec<f64> = ys.iter().flatten().copied().collect();
            if values.is_empty() {
                continue;
            }
            put(format!("{}.svg", slug(f)), crate::plot::spread(f, &values))?;
            for (k, (key, _)) in c.vary.iter().enumerate() {
                let xs: Vec<Option<f64>> = self
                    .rows
                    .iter()
                    .map(|r| r.values[k].parse::<f64>().ok())
                    .collect();
                if xs.iter().any(Option::is_none) {
                    continue;
                }
                let points: Vec<(f64, f64)> = xs
                    .iter()
                    .zip(&ys)
                    .filter_map(|(x, y)| Some(((*x)?, (*y)?)))
                    .collect();
                put(
                    format!("{}-vs-{}.svg", slug(f), slug(key)),
                    crate::plot::scatter(key, f, &points),
                )?;
            }
        }
        Ok(files)
    }

    /// The report: the success rate, each figure's spread, the worst runs.
    fn report(&self, c: &Campaign, plots: &[String]) -> String {
        let mut md = format!(
            "# Campaign {}\n\n{}\n\n",
            c.name,
            self.headline().trim_start_matches("sweep: ")
        );
        let mut by_outcome = std::collections::BTreeMap::<&str, usize>::new();
        for r in &self.rows {
            *by_outcome.entry(r.outcome.as_str()).or_default() += 1;
        }
        for (o, n) in &by_outcome {
            writeln!(md, "- {o}: {n}").ok();
        }
        if !self.figures.is_empty() {
            md.push_str("\n| figure | runs | min | p50 | p95 | max | mean |\n|---|---|---|---|---|---|---|\n");
            for (i, f) in self.figures.iter().enumerate() {
                let mut v: Vec<f64> = self
                    .rows
                    .iter()
                    .filter_map(|r| r.figures[i].parse::<f64>().ok())
                    .filter(|x| x.is_finite())
                    .collect();
                v.sort_by(f64::total_cmp);
                if v.is_empty() {
                    writeln!(md, "| `{f}` | 0 | | | | | |").ok();
                    continue;
                }
                let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                writeln!(
                    md,
                    "| `{f}` | {} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} |",
                    v.len(),
                    v[0],
                    at(0.5),
                    at(0.95),
                    v[v.len() - 1],
                    mean
                )
                .ok();
            }
        }
        // The worst: the runs that did not succeed, then the largest of the first figure.
        let mut worst: Vec<&Row> = self.rows.iter().collect();
        worst.sort_by(|a, b| {
            let bad = |r: &Row| u8::from(r.outcome != "success");
            let first = |r: &Row| {
                r.figures
                    .first()
                    .and_then(|f| f.parse::<f64>().ok())
                    .unwrap_or(f64::NEG_INFINITY)
            };
            bad(b).cmp(&bad(a)).then(first(b).total_cmp(&first(a)))
        });
        if !plots.is_empty() {
            md.push_str("\n## Plots\n\n");
            for p in plots {
                writeln!(md, "- [{p}]({p})").ok();
            }
        }
        md.push_str("\n## The worst runs\n\n");
        for r in worst.iter().take(5) {
            let mut cmd = format!("launcher start {}", c.scenario.display());
            for s in &r.sets {
                write!(cmd, " --set '{s}'").ok();
            }
            writeln!(
                md,
                "- run {} ({}{}):\n  `{cmd}`",
                r.run,
                r.outcome,
                match r.why.is_empty() {
                    true => String::new(),
                    false => format!(": {}", r.why.join("; ")),
                }
            )
            .ok();
        }
        md
    }
}

/// The strings of a JSON array (a summary's `failures`, a kept run's `why`); none when it
/// is no array.
pub fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// A CSV field: quoted when it holds a comma or a quote.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The figure at `path` of summary `s` as the summary wrote it: a number's JSON text (a
/// float's shortest round-trip digits, bit-exact; an integer as one), a boolean as 1 or 0,
/// empty where the run has none.
fn figure_text(s: &Value, path: &str) -> String {
    let mut v = s;
    for name in path.split('.') {
        match v.get(name) {
            Some(x) => v = x,
            None => return String::new(),
        }
    }
    match v {
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => u8::from(*b).to_string(),
        _ => String::new(),
    }
}
