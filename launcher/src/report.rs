//! `launcher report <file.mcap>... [--output DIR]`: the figures of seed 000 from recordings,
//! several runs overlaid (scenarios A and B side by side):
//! - Fig. 2: states over time (x, z, theta, v_x) with the wayset bounds and the commands
//!   (the guidance's y_bar_0 per sample, or the mission's setpoints);
//! - Fig. 3: rotor 2's spin rate and tilt angles with their bounds;
//! - a text table: time to wayset, max spin, max tilt, limit violations;
//! - for trajectory flights (a `quad-x`), instead: the path from above against the reference
//!   (`quadx-path.svg`), the position error over time, each rotor's thrust with its bounds
//!   and the battery voltage (`quadx-tracking.svg`), and a table of the tracking figures.

use crate::plot::{COLORS, Line, Panel, lines as render};
use crate::recorded::{Run, load};
use ipc_types::Truth;
use std::fmt::Write;
use std::path::PathBuf;

/// Arguments of `launcher report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// Recordings to overlay.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Directory of the figures and the table.
    #[arg(long, default_value = "logs/report")]
    pub output: PathBuf,
}

/// The figures of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFigures {
    /// Start of the final stay inside the wayset, if the run ended inside (s).
    pub time_to_wayset_s: Option<f64>,
    /// Largest applied spin (rad/s).
    pub max_spin_radps: f64,
    /// Largest applied |tilt| (rad).
    pub max_tilt_rad: f64,
    /// Rotor-ticks with spin above omega_max.
    pub spin_violations: u64,
    /// Rotor-ticks with a tilt outside its bounds.
    pub tilt_violations: u64,
}

/// Computes a run's figures.
pub fn figures(run: &Run) -> RunFigures {
    let mut f = RunFigures {
        time_to_wayset_s: None,
        max_spin_radps: 0.0,
        max_tilt_rad: 0.0,
        spin_violations: 0,
        tilt_violations: 0,
    };
    let mut entered: Option<f64> = None;
    for t in &run.truth {
        for k in 0..4 {
            f.max_spin_radps = f.max_spin_radps.max(t.spin_radps[k]);
            f.max_tilt_rad = f
                .max_tilt_rad
                .max(t.tilt_eps_rad[k].abs())
                .max(t.tilt_eta_rad[k].abs());
            if let Some(sc) = &run.scenario {
                let limits = sc.vehicle.rotor_limits();
                f.spin_violations += u64::from(t.spin_radps[k] > limits.spin_radps.1 + 1e-9);
                let out = |v: f64, (lo, hi): (f64, f64)| v > hi + 1e-9 || v < lo - 1e-9;
                if let Some([eps, eta]) = limits.tilts_rad {
                    let tilted = out(t.tilt_eps_rad[k], eps) || out(t.tilt_eta_rad[k], eta);
                    f.tilt_violations += u64::from(tilted);
                }
            }
        }
        if let Some(sc) = &run.scenario {
            if sc.wayset.contains(&t.x()) {
                entered.get_or_insert(t.header.sim_time_ns as f64 * 1e-9);
            } else {
                entered = None;
            }
        }
    }
    f.time_to_wayset_s = entered;
    f
}

/// The last simulated time of any run (s).
fn end_s(runs: &[Run]) -> f64 {
    runs.iter()
        .filter_map(|r| r.truth.last())
        .map(|t| t.header.sim_time_ns as f64 * 1e-9)
        .fold(0.0, f64::max)
}

fn states_figure(runs: &[Run]) -> anyhow::Result<String> {
    // (label, x index, command index)
    let specs = [
        ("x (m)", 0usize, Some(0usize)),
        ("z (m)", 2, Some(2)),
        ("theta (rad)", 4, Some(4)),
        ("v_x (m/s)", 6, None),
    ];
    let panels: Vec<Panel> = specs
        .iter()
        .map(|&(label, i, cmd)| {
            let mut lines = Vec::new();
            for (r, run) in runs.iter().enumerate() {
                let color = COLORS[r % COLORS.len()];
                lines.push(Line {
                    label: run.label.clone(),
                    color,
                    dashed: false,
                    points: run
                        .truth
                        .iter()
                        .map(|t| (t.header.sim_time_ns as f64 * 1e-9, t.x()[i]))
                        .collect(),
                });
                if let Some(c) = cmd {
                    let end = run
                        .truth
                        .last()
                        .map_or(0.0, |t| t.header.sim_time_ns as f64 * 1e-9);
                    let mut pts = Vec::new();
                    for (k, (t, y)) in run.commands.iter().enumerate() {
                        let next = run.commands.get(k + 1).map_or(end, |n| n.0);
                        pts.push((*t, y[c]));
                        pts.push((next, y[c]));
                    }
                    lines.push(Line {
                        label: format!("{} command", run.label),
                        color,
                        dashed: true,
                        points: pts,
                    });
                }
            }
            if let Some(sc) = runs.iter().find_map(|r| r.scenario.as_ref()) {
                let end = end_s(runs);
                let (c, h) = (sc.wayset.center[i], sc.wayset.half_width[i]);
                for (k, b) in [c - h, c + h].into_iter().enumerate() {
                    lines.push(Line {
                        label: if k == 0 {
                            "wayset".into()
                        } else {
                            String::new()
                        },
                        color: "black",
                        dashed: true,
                        points: vec![(0.0, b), (end, b)],
                    });
                }
            }
            Panel {
                ylabel: label.into(),
                lines,
            }
        })
        .collect();
    render(
        "Fig. 2: states over time, the wayset bounds (dashed black) and the commands (dashed)",
        &panels,
    )
}

/// One value of rotor 2 from a truth message.
type RotorValue = fn(&Truth) -> f64;
/// Its bounds from the vehicle's rotor limits (`None`: the vehicle has no such value).
type RotorBounds = fn(&scenario::RotorLimits) -> Option<(f64, f64)>;

/// The rotor panels: the spin, and the tilts when the first run's vehicle tilts its rotors.
fn rotor_figure(runs: &[Run]) -> anyhow::Result<String> {
    let specs: [(&str, RotorValue, RotorBounds); 3] = [
        (
            "omega_2 (rad/s)",
            |t| t.spin_radps[1],
            |l| Some(l.spin_radps),
        ),
        (
            "epsilon_2 (rad)",
            |t| t.tilt_eps_rad[1],
            |l| l.tilts_rad.map(|t| t[0]),
        ),
        (
            "eta_2 (rad)",
            |t| t.tilt_eta_rad[1],
            |l| l.tilts_rad.map(|t| t[1]),
        ),
    ];
    let limits = runs
        .iter()
        .find_map(|r| r.scenario.as_ref())
        .map(|sc| sc.vehicle.rotor_limits());
    let panels: Vec<Panel> = specs
        .iter()
        .filter(|(_, _, bounds)| limits.is_none_or(|l| bounds(&l).is_some()))
        .map(|(label, get, bounds)| {
            let mut lines: Vec<Line> = runs
                .iter()
                .enumerate()
                .map(|(r, run)| Line {
                    label: run.label.clone(),
                    color: COLORS[r % COLORS.len()],
                    dashed: false,
                    points: run
                        .truth
                        .iter()
                        .map(|t| (t.header.sim_time_ns as f64 * 1e-9, get(t)))
                        .collect(),
                })
                .collect();
            if let Some((lo, hi)) = limits.as_ref().and_then(bounds) {
                let end = end_s(runs);
                lines.push(Line {
                    label: "bounds".into(),
                    color: "black",
                    dashed: true,
                    points: vec![(0.0, hi), (end, hi)],
                });
                lines.push(Line {
                    label: String::new(),
                    color: "black",
                    dashed: true,
                    points: vec![(0.0, lo), (end, lo)],
                });
            }
            Panel {
                ylabel: (*label).into(),
                lines,
            }
        })
        .collect();
    render(
        "Fig. 3: rotor 2, spin rate and tilt angles with their bounds (dashed)",
        &panels,
    )
}

/// The table of figures.
pub fn table(runs: &[Run]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<20} {:>16} {:>14} {:>13} {:>16} {:>16}",
        "run",
        "time to wayset s",
        "max spin rad/s",
        "max tilt rad",
        "spin violations",
        "tilt violations"
    );
    for r in runs {
        let f = figures(r);
        let t = f
            .time_to_wayset_s
            .map_or("not reached".to_string(), |t| format!("{t:.3}"));
        let _ = writeln!(
            s,
            "{:<20} {:>16} {:>14.1} {:>13.3} {:>16} {:>16}",
            r.label, t, f.max_spin_radps, f.max_tilt_rad, f.spin_violations, f.tilt_violations
        );
    }
    s
}

/// Writes the figures and the table; exit 2 on unreadable input.
pub fn report(args: &ReportArgs) -> crate::Outcome {
    use crate::Failure;
    let runs = args
        .files
        .iter()
        .map(|f| load(f))
        .collect::<Result<Vec<_>, _>>()
        .map_err(Failure::bad)?;
    std::fs::create_dir_all(&args.output)
        .map_err(|e| Failure::failed(format!("cannot create {}: {e}", args.output.display())))?;
    let tracked = !runs.is_empty() && runs.iter().all(|r| !r.reference.is_empty());
    let stepped = !runs.is_empty()
        && runs.iter().all(|r| {
            r.scenario
                .as_ref()
                .is_some_and(|sc| matches!(sc.vehicle, scenario::VehicleConfig::QuadPlus(_)))
        });
    let (t, outputs) = if stepped {
        let t = crate::report_quadx::step_table(&runs);
        let fig = crate::report_quadx::step_figure(&runs).map_err(Failure::RunFailed)?;
        (
            t.clone(),
            vec![("step-response.svg", fig), ("figures.txt", t)],
        )
    } else if tracked {
        let t = crate::report_quadx::table(&runs);
        let path = crate::report_quadx::path_figure(&runs).map_err(Failure::RunFailed)?;
        let tracking = crate::report_quadx::tracking_figure(&runs).map_err(Failure::RunFailed)?;
        (
            t.clone(),
            vec![
                ("quadx-path.svg", path),
                ("quadx-tracking.svg", tracking),
                ("figures.txt", t),
            ],
        )
    } else {
        let t = table(&runs);
        let fig2 = states_figure(&runs).map_err(Failure::RunFailed)?;
        let fig3 = rotor_figure(&runs).map_err(Failure::RunFailed)?;
        (
            t.clone(),
            vec![
                ("fig2-states.svg", fig2),
                ("fig3-rotor2.svg", fig3),
                ("figures.txt", t),
            ],
        )
    };
    for (name, content) in outputs {
        let p = args.output.join(name);
        std::fs::write(&p, content)
            .map_err(|e| Failure::failed(format!("cannot write {}: {e}", p.display())))?;
        println!("wrote {}", p.display());
    }
    print!("{t}");
    Ok(crate::exit::OK)
}
