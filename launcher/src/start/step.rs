//! The step response of an attitude reference (seed 003's roll-step experiments): the
//! mission's [`AttitudeStep`]; the true angle about its axis, from the step to the next item
//! or the end of the flight, gives the rise time (10 to 90 %), the overshoot, the 2 %
//! settling time and the steady-state error (over the window's last 0.5 s). The angles are
//! the paper's Z-Y-X, as the mission's references of a quad-plus are.

use crate::summary::{LoopMargins, StepResponse};
use scenario::quad_plus::{PidControl, PidDesign};
use scenario::{AttitudeStep, MissionItem};

/// The samples of the response.
pub struct StepWatch {
    step: AttitudeStep,
    design: LoopMargins,
    samples: Vec<(u64, f64)>,
}

impl StepWatch {
    /// The step of a mission, if its attitude reference changes, flown by `control`.
    pub fn of(mission: &[MissionItem], control: &PidControl) -> Option<Self> {
        let step = AttitudeStep::of(mission)?;
        let m = control.margins[step.axis];
        let finite = |v: f64| v.is_finite().then_some(v);
        Some(Self {
            step,
            design: LoopMargins {
                method: match control.design {
                    PidDesign::Tune => "tune",
                    PidDesign::Poles => "poles",
                },
                crossover_radps: m.crossover_radps,
                phase_margin_deg: m.phase_margin_deg,
                gain_margin_db: finite(m.gain_margin_db),
                lower_gain_margin_db: finite(m.lower_gain_margin_db),
            },
            samples: Vec::new(),
        })
    }

    /// One tick of the truth: its attitude, on the paper's Z-Y-X angles.
    pub fn truth(&mut self, t_ns: u64, quat_gb: &[f64; 4]) {
        if t_ns >= self.step.at_ns && t_ns < self.step.until_ns {
            let e = vehicle::quad_plus::paper_angles(quat_gb);
            self.samples.push((t_ns, e[self.step.axis]));
        }
    }

    /// The figures.
    pub fn figures(&self) -> StepResponse {
        let secs = |ns: u64| ns as f64 * 1e-9;
        let s = &self.step;
        let samples: Vec<(f64, f64)> = self.samples.iter().map(|(t, y)| (secs(*t), *y)).collect();
        let (rise, overshoot, settling, sse) =
            vehicle::quad_plus::pid::step_figures(&samples, s.from_rad, s.to_rad, secs(s.at_ns));
        StepResponse {
            axis: ["roll", "pitch", "yaw"][s.axis].into(),
            from_rad: s.from_rad,
            to_rad: s.to_rad,
            at_s: secs(s.at_ns),
            rise_time_s: rise,
            overshoot_pct: overshoot,
            settling_time_s: settling,
            steady_state_error_rad: sse,
            design: self.design,
        }
    }
}
