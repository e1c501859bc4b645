//! The figures of an identification, as seed 002 draws them: the thrust map's points with
//! the three-coefficient and the pure quadratic fits (Fig. 3), at every voltage (Fig. 6);
//! kappa over the input (Fig. 4); a step up and a step down with their first-order fits
//! (Fig. 5); the thrust correction factor over a discharge (Fig. 7).

use super::discharge::DischargeFit;
use super::fit::poly;
use super::load_cell::LoadCellFit;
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
    let jump = |j: usize| levels[j] - if j == 0 { 0.0 } else { levels[j - 1] };
    let up = (0..levels.len()).max_by(|&a, &b| jump(a).total_cmp(&jump(b)));
    let down = (0..levels.len()).min_by(|&a, &b| jump(a).total_cmp(&jump(b)));
    let g = (-f.tick_s / f.motor_time_constant_s.value).exp();
    let window = ((8.0 * f.motor_time_constant_s.value / f.tick_s) as usize).max(10);
    let mut marks = Vec::new();
    let mut lines = Vec::new();
    for (j, color, what) in [(up, "#1f77b4", "up"), (down, "#d62728", "down")]
        .into_iter()
        .filter_map(|(j, c, w)| Some((j?, c, w)))
    {
        let y = &f.steps[j];
        let (l, p) = (levels[j], y[0]);
        let n = window.min(y.len());
        marks.push((
            color,
            (0..n)
                .map(|k| (k as f64 * f.tick_s, y[k]))
                .collect::<Vec<_>>(),
        ));
        lines.push(Line {
            label: format!(
                "step {what}: first order, alpha_mot {:.4} s",
                f.motor_time_constant_s.value
            ),
            color,
            dashed: false,
            points: (0..n)
                .map(|k| (k as f64 * f.tick_s, l + (p - l) * g.powi(k as i32)))
                .collect(),
        });
    }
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
