//! The step response of an attitude reference (seed 003's roll-step experiments): the
//! mission's [`AttitudeStep`]; the true angle about its axis, from the step to the next item
//! or the end of the flight, gives the rise time (10 to 90 %), the overshoot, the 2 %
//! settling time and the steady-state error (over the window's last 0.5 s).

use crate::summary::StepResponse;
use scenario::{AttitudeStep, MissionItem};

/// The samples of the response.
pub struct StepWatch {
    step: AttitudeStep,
    samples: Vec<(u64, f64)>,
}

impl StepWatch {
    /// The step of a mission, if its attitude reference changes.
    pub fn of(mission: &[MissionItem]) -> Option<Self> {
        Some(Self {
            step: AttitudeStep::of(mission)?,
            samples: Vec::new(),
        })
    }

    /// One tick of the truth: its Euler angles.
    pub fn truth(&mut self, t_ns: u64, euler: &[f64; 3]) {
        if t_ns >= self.step.at_ns && t_ns < self.step.until_ns {
            self.samples.push((t_ns, euler[self.step.axis]));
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
        }
    }
}
