//! The figures of an identification, as seed 002 draws them: the thrust map's points with
//! the three-coefficient and the pure quadratic fits (Fig. 3), at every voltage (Fig. 6);
//! kappa over the input (Fig. 4); a step up and a step down with their first-order fits
//! (Fig. 5); the thrust correction factor over a discharge (Fig. 7); seed 003's thrust over
//! the throttle with its polynomial, and Throttle2AV.

use super::discharge::DischargeFit;
use super::fit::poly;
use super::load_cell::LoadCellFit;
use super::throttle::ThrottleFit;
use crate::plot::{self, COLORS, Line};

/// The curve of `f` over `[lo, hi]`.
fn curve(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    (0..=100)
        .map(|i| lo + (hi - lo) * i as f64 / 100.0)
        .map(|u| (u, f(u)))
        .collect()
}

/// The plots of a load-cell fit: (file name, SVG).
pub fn load_cell(f: &LoadCellFit) -> anyhow::Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    let inputs: Vec<f64> = f.voltages[0].points.iter().map(|p| p.input).collect();
    let (lo, hi) = inputs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &u| {
            (l.min(u), h.max(u))
        });
    // Fig. 3 (the reference voltage) and Fig. 6 (every voltage).
    let r = f.reference();
    let k = r.thrust_map_n.map(|e| e.value);
    let pure = r.pure_quadratic_n.value;
    out.push((
        "thrust-map.svg".into(),
        plot::measured(
            &format!("thrust map at {} V, rotor {}", f.reference_v, f.rotor),
            "motor input u",
            "thrust f (N)",
            &[(
                "#1f77b4",
                r.points
                    .iter()
                    .map(|p| (p.input, p.thrust_n.value))
                    .collect(),
            )],
            &[
                Line {
                    label: format!("f = k2 u^2 + k1 u + k0 (RMS {:.1e} N)", r.thrust_rms_n),
                    color: "#1f77b4",
                    dashed: false,
                    points: curve(lo, hi, |u| poly(&k, u)),
                },
                Line {
                    label: format!("f = k2 u^2 (RMS {:.1e} N)", r.pure_quadratic_rms_n),
                    color: "#d62728",
                    dashed: true,
                    points: curve(lo, hi, |u| pure * u * u),
                },
            ],
        )?,
    ));
    if f.voltages.len() > 1 {
        let marks: Vec<(&'static str, Vec<(f64, f64)>)> = f
            .voltages
            .iter()
            .enumerate()
            .map(|(i, a)| {
                (
                    COLORS[i % COLORS.len()],
                    a.points
                        .iter()
                        .map(|p| (p.input, p.thrust_n.value))
                        .collect(),
                )
            })
            .collect();
        let lines: Vec<Line> = f
            .voltages
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let k = a.thrust_map_n.map(|e| e.value);
                Line {
                    label: format!(
                        "{} V{}",
                        a.supply_v,
                        a.factor.map_or(String::new(), |s| format!(
                            ": {:.4} x the {} V map",
                            s.value, f.reference_v
                        ))
                    ),
                    color: COLORS[i % COLORS.len()],
                    dashed: false,
                    points: curve(lo, hi, |u| poly(&k, u)),
                }
            })
            .collect();
        out.push((
            "thrust-maps-by-voltage.svg".into(),
            plot::measured(
                &format!(
                    "thrust maps at {} voltages, rotor {}",
                    f.voltages.len(),
                    f.rotor
                ),
                "motor input u",
                "thrust f (N)",
                &marks,
                &lines,
            )?,
        ));
    }
    // Fig. 4.
    let kt = r.torque_map_nm.map(|e| e.value);
    let kappa: Vec<(f64, f64)> = r
        .points
        .iter()
        .filter_map(|p| p.kappa_m.map(|k| (p.input, k)))
        .collect();
    let from = kappa.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    out.push((
        "kappa.svg".into(),
        plot::measured(
            &format!("rotor drag torque coefficient kappa at {} V", f.reference_v),
            "motor input u",
            "kappa = tau / f (m)",
            &[("#1f77b4", kappa.clone())],
            &[Line {
                label: "ratio of the fitted maps (4) / (3)".into(),
                color: "#1f77b4",
                dashed: false,
                points: curve(from, hi, |u| poly(&kt, u) / poly(&k, u)),
            }],
        )?,
    ));
    // Fig. 5: the largest step up and the largest step down, from their start.
    let levels: Vec<f64> = f
        .voltages
        .iter()
        .flat_map(|a| a.points.iter().map(|p| p.thrust_n.value))
        .collect();
    let (marks, lines) = steps_up_and_down(
        &levels,
        &f.steps,
        f.tick_s,
        ("alpha_mot", f.motor_time_constant_s.value),
    );
    out.push((
        "step-response.svg".into(),
        plot::measured(
            "thrust transients of a step up and a step down",
            "time from the step (s)",
            "thrust f (N)",
            &marks,
            &lines,
        )?,
    ));
    Ok(out)
}

/// Fig. 7: the factor of commanded to produced thrust over the battery's voltage, every
/// tenth sample, with the fitted line.
pub fn discharge(f: &DischargeFit) -> anyhow::Result<String> {
    let [lo, hi] = f.voltage_v;
    let (k1, k0) = (f.k1v.value, f.k0v.value);
    plot::measured(
        "thrust correction factor over a hover's discharge",
        "battery voltage v (V)",
        "commanded / produced thrust",
        &[("#1f77b4", f.points.iter().step_by(10).copied().collect())],
        &[Line {
            label: format!(
                "k1v v + k0v: k1v {k1:.5} 1/V, k0v {k0:.4} (RMS {:.1e})",
                f.rms
            ),
            color: "#d62728",
            dashed: false,
            points: curve(lo, hi, |v| k1 * v + k0),
        }],
    )
}

/// Seed 003's figures: the settled thrusts over the throttle with the fitted polynomial and
/// k omega(u)^2 of the fitted (2) and Throttle2AV; the settled speeds with Throttle2AV.
pub fn throttle(f: &ThrottleFit) -> anyhow::Result<Vec<(String, String)>> {
    let p4 = f.thrust_polynomial_n.map(|e| e.value);
    let quartic = move |u: f64| p4.iter().fold(0.0, |acc, c| acc * u + c);
    let m = f.throttle_map_radps.map(|e| e.value);
    let k = f.thrust_constant.value;
    let thrust = plot::measured(
        &format!("thrust over the throttle, rotor {}", f.rotor),
        "throttle u (0-100)",
        "thrust T (N)",
        &[(
            "#1f77b4",
            f.points.iter().map(|p| (p.throttle, p.thrust_n)).collect(),
        )],
        &[
            Line {
                label: format!(
                    "least-squares polynomial of degree 4 (RMS {:.1e} N)",
                    f.polynomial_rms_n
                ),
                color: "#1f77b4",
                dashed: false,
                points: curve(0.0, 100.0, quartic),
            },
            Line {
                label: format!(
                    "k omega(u)^2: k {:.4e} N s^2 of (2), omega(u) of Throttle2AV",
                    k
                ),
                color: "#d62728",
                dashed: true,
                points: curve(0.0, 100.0, |u| k * poly(&m, u).powi(2)),
            },
        ],
    )?;
    let speed = plot::measured(
        &format!("Throttle2AV, rotor {}", f.rotor),
        "throttle u (0-100)",
        "settled speed omega (rad/s)",
        &[(
            "#1f77b4",
            f.points
                .iter()
                .map(|p| (p.throttle, p.speed_radps.value))
                .collect(),
        )],
        &[Line {
            label: format!(
                "omega = {:.5} u^2 + {:.4} u + {:.3} (RMS {:.1e} rad/s)",
                m[0], m[1], m[2], f.throttle_rms_radps
            ),
            color: "#1f77b4",
            dashed: false,
            points: curve(0.0, 100.0, |u| poly(&m, u)),
        }],
    )?;
    // The lag: the largest step up and down of the speed, from their start.
    let levels: Vec<f64> = f.points.iter().map(|p| p.speed_radps.value).collect();
    let alpha = f.motor_time_constant_s.value;
    let (marks, lines) = steps_up_and_down(&levels, &f.speeds, f.tick_s, ("lag", alpha));
    let lag = plot::measured(
        "the motor's speed after a step up and a step down",
        "time from the step (s)",
        "speed omega (rad/s)",
        &marks,
        &lines,
    )?;
    Ok(vec![
        ("thrust-of-throttle.svg".into(), thrust),
        ("throttle2av.svg".into(), speed),
        ("speed-step-response.svg".into(), lag),
    ])
}

/// The largest step up and the largest step down of a sweep (each step's samples `steps`,
/// its settled level `levels`), the first 8 lags of each with its first-order curve; `lag`
/// the lag's name and value (s).
#[allow(clippy::type_complexity)]
fn steps_up_and_down(
    levels: &[f64],
    steps: &[Vec<f64>],
    tick_s: f64,
    (name, alpha): (&str, f64),
) -> (Vec<(&'static str, Vec<(f64, f64)>)>, Vec<Line>) {
    let jump = |j: usize| levels[j] - if j == 0 { 0.0 } else { levels[j - 1] };
    let up = (0..levels.len()).max_by(|&a, &b| jump(a).total_cmp(&jump(b)));
    let down = (0..levels.len()).min_by(|&a, &b| jump(a).total_cmp(&jump(b)));
    let g = (-tick_s / alpha).exp();
    let window = ((8.0 * alpha / tick_s) as usize).max(10);
    let mut marks = Vec::new();
    let mut lines = Vec::new();
    for (j, color, what) in [(up, "#1f77b4", "up"), (down, "#d62728", "down")]
        .into_iter()
        .filter_map(|(j, c, w)| Some((j?, c, w)))
    {
        let y = &steps[j];
        let (l, p) = (levels[j], y[0]);
        let n = window.min(y.len());
        marks.push((
            color,
            (0..n)
                .map(|k| (k as f64 * tick_s, y[k]))
                .collect::<Vec<_>>(),
        ));
        lines.push(Line {
            label: format!("step {what}: first order, {name} {alpha:.4} s"),
            color,
            dashed: false,
            points: (0..n)
                .map(|k| (k as f64 * tick_s, l + (p - l) * g.powi(k as i32)))
                .collect(),
        });
    }
    (marks, lines)
}
