//! The step response of an attitude reference (seed 003's roll-step experiments): the
//! mission item whose attitude reference changes most from the one before is the step; the
//! true angle about that axis, from the step to the next item or the end of the flight, gives
//! the rise time (10 to 90 %), the overshoot, the 2 % settling time and the steady-state error
//! (over the window's last 0.5 s).

use crate::summary::StepResponse;
use scenario::MissionItem;

/// The samples of the response.
pub struct StepWatch {
    axis: usize,
    at_ns: u64,
    until_ns: u64,
    from: f64,
    to: f64,
    samples: Vec<(u64, f64)>,
}

impl StepWatch {
    /// The step of a mission, if its attitude reference changes.
    pub fn of(mission: &[MissionItem]) -> Option<Self> {
        let mut best: Option<(f64, usize, usize)> = None;
        for k in 1..mission.len() {
            for axis in 0..3 {
                let d = (mission[k].euler_rad[axis] - mission[k - 1].euler_rad[axis]).abs();
                if d > 1e-9 && best.is_none_or(|b| d > b.0) {
                    best = Some((d, k, axis));
                }
            }
        }
        let (_, k, axis) = best?;
        Some(Self {
            axis,
            at_ns: mission[k].t_ns,
            until_ns: mission.get(k + 1).map_or(u64::MAX, |m| m.t_ns),
            from: mission[k - 1].euler_rad[axis],
            to: mission[k].euler_rad[axis],
            samples: Vec::new(),
        })
    }

    /// One tick of the truth: its Euler angles.
    pub fn truth(&mut self, t_ns: u64, euler: &[f64; 3]) {
        if t_ns >= self.at_ns && t_ns < self.until_ns {
            self.samples.push((t_ns, euler[self.axis]));
        }
    }

    /// The figures.
    pub fn figures(&self) -> StepResponse {
        let secs = |ns: u64| ns as f64 * 1e-9;
        let samples: Vec<(f64, f64)> = self.samples.iter().map(|(t, y)| (secs(*t), *y)).collect();
        let (rise, overshoot, settling, sse) =
            vehicle::quad_plus::pid::step_figures(&samples, self.from, self.to, secs(self.at_ns));
        StepResponse {
            axis: ["roll", "pitch", "yaw"][self.axis].into(),
            from_rad: self.from,
            to_rad: self.to,
            at_s: secs(self.at_ns),
            rise_time_s: rise,
            overshoot_pct: overshoot,
            settling_time_s: settling,
            steady_state_error_rad: sse,
        }
    }
}
