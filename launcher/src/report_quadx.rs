//! `launcher report` for trajectory flights (a `quad-x`): the path from above against the
//! reference, the position error over time, each rotor's thrust with its bounds, the battery
//! voltage, and the tracking figures over each scenario's scoring window; and for flights on
//! attitude references (a `quad-plus`, seed 003's Figs. 8-9): the roll, pitch and yaw against
//! their references and the motor commands, with the step-response table; runs overlaid.

use crate::plot::{COLORS, Line, Panel, lines as render, xy};
use crate::recorded::Run;
use std::collections::HashMap;
use std::fmt::Write;

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// The 3D position error at each tick that has both a truth and a reference (t, error).
fn errors(run: &Run) -> Vec<(f64, f64)> {
    let by_tick: HashMap<u64, [f64; 3]> = run
        .reference
        .iter()
        .map(|r| (r.header.sim_time_ns, r.pos_g_m))
        .collect();
    run.truth
        .iter()
        .filter_map(|t| {
            let r = by_tick.get(&t.header.sim_time_ns)?;
            let e = (0..3)
                .map(|k| (t.pos_g_m[k] - r[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            Some((secs(t.header.sim_time_ns), e))
        })
        .collect()
}

/// The path seen from above, true (solid) and reference (dashed).
pub fn path_figure(runs: &[Run]) -> anyhow::Result<String> {
    let mut lines = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        lines.push(Line {
            label: run.label.clone(),
            color,
            dashed: false,
            points: run
                .truth
                .iter()
                .map(|t| (t.pos_g_m[0], t.pos_g_m[1]))
                .collect(),
        });
        lines.push(Line {
            label: format!("{} reference", run.label),
            color,
            dashed: true,
            points: run
                .reference
                .iter()
                .map(|r| (r.pos_g_m[0], r.pos_g_m[1]))
                .collect(),
        });
    }
    xy(
        "the path from above: true (solid) and reference (dashed)",
        "x (m)",
        "y (m)",
        &lines,
    )
}

/// Position error, each rotor's thrust with its bounds, the battery voltage, over time.
pub fn tracking_figure(runs: &[Run]) -> anyhow::Result<String> {
    let colored = |k: usize, run: &Run, points: Vec<(f64, f64)>| Line {
        label: run.label.clone(),
        color: COLORS[k % COLORS.len()],
        dashed: false,
        points,
    };
    let end = runs
        .iter()
        .filter_map(|r| r.truth.last())
        .map(|t| secs(t.header.sim_time_ns))
        .fold(0.0, f64::max);
    let mut panels = vec![Panel {
        ylabel: "position error (m)".into(),
        lines: runs
            .iter()
            .enumerate()
            .map(|(k, r)| colored(k, r, errors(r)))
            .collect(),
    }];
    let bounds = runs
        .iter()
        .find_map(|r| r.scenario.as_ref())
        .map(|sc| sc.vehicle.rotor_limits().thrust_n);
    for rotor in 0..4 {
        let mut lines: Vec<Line> = runs
            .iter()
            .enumerate()
            .map(|(k, r)| {
                colored(
                    k,
                    r,
                    r.truth
                        .iter()
                        .map(|t| (secs(t.header.sim_time_ns), t.rotor_thrust_n[rotor]))
                        .collect(),
                )
            })
            .collect();
        if let Some((lo, hi)) = bounds {
            for (i, b) in [hi, lo].into_iter().enumerate() {
                lines.push(Line {
                    label: if i == 0 {
                        "bounds".into()
                    } else {
                        String::new()
                    },
                    color: "black",
                    dashed: true,
                    points: vec![(0.0, b), (end, b)],
                });
            }
        }
        panels.push(Panel {
            ylabel: format!("f_{} (N)", rotor + 1),
            lines,
        });
    }
    if runs.iter().any(|r| !r.battery.is_empty()) {
        panels.push(Panel {
            ylabel: "battery (V)".into(),
            lines: runs
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    colored(
                        k,
                        r,
                        r.battery
                            .iter()
                            .map(|b| (secs(b.header.sim_time_ns), b.voltage_v))
                            .collect(),
                    )
                })
                .collect(),
        });
    }
    render(
        "trajectory tracking: position error, rotor thrusts with their bounds (dashed), battery",
        &panels,
    )
}

/// The tracking figures of each run over its scenario's scoring window (the whole flight
/// without a recorded scenario).
pub fn table(runs: &[Run]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>16} {:>10} {:>10} {:>12} {:>10}",
        "run", "window s", "RMS mm", "max mm", "max f N", "lowest V"
    );
    for r in runs {
        let (from, to) = r
            .scenario
            .as_ref()
            .and_then(|sc| sc.trajectory.as_ref())
            .map_or((0.0, f64::INFINITY), |t| {
                (secs(t.scoring_ns.0), secs(t.scoring_ns.1))
            });
        let e: Vec<f64> = errors(r)
            .into_iter()
            .filter(|(t, _)| *t >= from && *t <= to)
            .map(|(_, e)| e)
            .collect();
        let n = e.len().max(1) as f64;
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let max = e.iter().copied().fold(0.0, f64::max);
        let fmax = r
            .truth
            .iter()
            .flat_map(|t| t.rotor_thrust_n)
            .fold(0.0, f64::max);
        let vmin = r
            .battery
            .iter()
            .map(|b| b.voltage_v)
            .fold(f64::INFINITY, f64::min);
        let window = if to.is_finite() {
            format!("{from:.2}-{to:.2}")
        } else {
            "all".into()
        };
        let _ = writeln!(
            s,
            "{:<28} {:>16} {:>10.2} {:>10.2} {:>12.3} {:>10}",
            r.label,
            window,
            1e3 * rms,
            1e3 * max,
            fmax,
            if vmin.is_finite() {
                format!("{vmin:.3}")
            } else {
                "-".into()
            }
        );
    }
    s
}

/// The mission's attitude references as steps (t s, [roll, pitch, yaw]), held to `end`.
fn attitude_references(run: &Run, end: f64) -> Vec<(f64, [f64; 3])> {
    let Some(sc) = &run.scenario else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (k, m) in sc.mission.iter().enumerate() {
        let next = sc.mission.get(k + 1).map_or(end, |n| secs(n.t_ns));
        out.push((secs(m.t_ns), m.euler_rad));
        out.push((next, m.euler_rad));
    }
    out
}

/// Roll, pitch and yaw (degrees, the paper's Z-Y-X) against their references (dashed), and
/// each motor's command.
pub fn step_figure(runs: &[Run]) -> anyhow::Result<String> {
    let end = runs
        .iter()
        .filter_map(|r| r.truth.last())
        .map(|t| secs(t.header.sim_time_ns))
        .fold(0.0, f64::max);
    let mut panels = Vec::new();
    for (axis, name) in ["roll (deg)", "pitch (deg)", "yaw (deg)"]
        .iter()
        .enumerate()
    {
        let mut lines = Vec::new();
        for (k, r) in runs.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            lines.push(Line {
                label: r.label.clone(),
                color,
                dashed: false,
                points: r
                    .truth
                    .iter()
                    .map(|t| {
                        let e = vehicle::quad_plus::paper_angles(&t.quat_gb);
                        (secs(t.header.sim_time_ns), e[axis].to_degrees())
                    })
                    .collect(),
            });
            lines.push(Line {
                label: format!("{} reference", r.label),
                color,
                dashed: true,
                points: attitude_references(r, end)
                    .iter()
                    .map(|(t, e)| (*t, e[axis].to_degrees()))
                    .collect(),
            });
        }
        panels.push(Panel {
            ylabel: (*name).into(),
            lines,
        });
    }
    for motor in 0..4 {
        panels.push(Panel {
            ylabel: format!("motor {} command", motor + 1),
            lines: runs
                .iter()
                .enumerate()
                .map(|(k, r)| Line {
                    label: r.label.clone(),
                    color: COLORS[k % COLORS.len()],
                    dashed: false,
                    points: r.motor_inputs.iter().map(|(t, u)| (*t, u[motor])).collect(),
                })
                .collect(),
        });
    }
    render(
        "attitude against its references (dashed) and the motor commands (0-100 throttle)",
        &panels,
    )
}

/// The step-response figures of each run, from the recording.
pub fn step_table(runs: &[Run]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>6} {:>10} {:>12} {:>12} {:>14}",
        "run", "axis", "rise s", "overshoot %", "settling s", "error rad"
    );
    for r in runs {
        let Some(step) = r
            .scenario
            .as_ref()
            .and_then(|sc| scenario::AttitudeStep::of(&sc.mission))
        else {
            continue;
        };
        let axis = step.axis;
        let samples: Vec<(f64, f64)> = r
            .truth
            .iter()
            .filter(|t| t.header.sim_time_ns >= step.at_ns && t.header.sim_time_ns < step.until_ns)
            .map(|t| {
                let e = vehicle::quad_plus::paper_angles(&t.quat_gb);
                (secs(t.header.sim_time_ns), e[axis])
            })
            .collect();
        let (rise, overshoot, settling, sse) = vehicle::quad_plus::pid::step_figures(
            &samples,
            step.from_rad,
            step.to_rad,
            secs(step.at_ns),
        );
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
        let _ = writeln!(
            s,
            "{:<28} {:>6} {:>10} {:>12.1} {:>12} {:>14.2e}",
            r.label,
            ["roll", "pitch", "yaw"][axis],
            opt(rise),
            overshoot,
            opt(settling),
            sse
        );
    }
    s
}
