//! The `pid` flight law of a `quad-plus` (seed 003, its Simulink loop of Figs. 5-7): roll,
//! pitch and yaw PIDs whose outputs are the body torques, and an altitude PID whose output,
//! with the weight as feed-forward and divided by cos(phi) cos(theta), is the collective
//! thrust; run at the scenario's control rate (100 Hz as the paper's Task2, or 1 kHz),
//! the output held between runs. The references are the mission item's altitude (its z) and
//! attitude; its x and y are not flown (the paper has no position loop). The angles are the
//! paper's Z-Y-X (its (1)): the estimate's and the setpoint's 1-2-3 (the wire's) are
//! converted here.

use scenario::quad_plus::QuadPlusConfig;
use vehicle::OutputCommand;
use vehicle::Vector3;
use vehicle::quad_plus::QuadPlusParams;
use vehicle::quad_plus::pid::{Pid, PidGains};
use vehicle::rotation::{wrap_angle, zyx_of_123};

/// The law's state.
#[derive(Debug, Clone)]
pub struct PidLaw {
    params: QuadPlusParams,
    /// Roll, pitch, yaw, altitude.
    pids: [Pid; 4],
    period_ns: u64,
    last: Option<(u64, f64, Vector3<f64>)>,
    /// Seed 003's manual mode flew instead of the PIDs since they last ran: they start
    /// afresh when references come again.
    manual: bool,
}

impl PidLaw {
    /// The law of a scenario's quad-plus.
    pub fn new(q: &QuadPlusConfig) -> Self {
        Self {
            params: q.params,
            pids: q.control.axes.map(Pid::new),
            period_ns: q.control.period_ns,
            last: None,
            manual: false,
        }
    }

    /// Each PID's gains (roll, pitch, yaw, altitude).
    pub fn gains(&self) -> [PidGains; 4] {
        self.pids.map(|p| p.gains)
    }

    /// Sets each PID's gains, its state kept (a gain changed in flight).
    pub fn set_gains(&mut self, gains: [PidGains; 4]) {
        for (p, g) in self.pids.iter_mut().zip(gains) {
            p.gains = g;
        }
    }

    /// The vehicle.
    pub fn params(&self) -> &QuadPlusParams {
        &self.params
    }

    /// The manual mode flew instead of the PIDs: when references come again the PIDs start
    /// afresh, as at a take-off (integrals and derivative filters empty, the first step's
    /// measurement their starting point), not from what they held before the manual
    /// flight. Not a bumpless hand-over of the sticks' thrust and torque: that leaves a
    /// climbing throttle's excess in the altitude integral and a held stick's torque in the
    /// roll one, both to unwind (an ALTCTL entered while climbing overshot by 0.6 m).
    pub fn flown_manually(&mut self) {
        self.manual = true;
        self.last = None;
    }

    /// Collective thrust (along body z) and body torque at `t_ns` for state `x` (seed 000's
    /// x: position, Euler 1-2-3, velocity, rates) and references `y`.
    pub fn wrench(
        &mut self,
        t_ns: u64,
        x: &[f64; 12],
        y: &OutputCommand,
    ) -> (Vector3<f64>, Vector3<f64>) {
        if let Some((t0, thrust, tau)) = self.last
            && t_ns >= t0
            && t_ns - t0 < self.period_ns
        {
            return (Vector3::new(0.0, 0.0, thrust), tau);
        }
        let dt = self.period_ns as f64 * 1e-9;
        let p = &self.params;
        let e = zyx_of_123(&Vector3::new(x[3], x[4], x[5]));
        let r = zyx_of_123(&y.euler);
        let (phi, theta, psi) = (e[0], e[1], e[2]);
        let tilt = (phi.cos() * theta.cos()).max(0.5);
        // The heading's reference unwrapped about the heading: its error in (-pi, pi].
        let psi_r = psi + wrap_angle(r[2] - psi);
        if std::mem::take(&mut self.manual) {
            self.pids = self.pids.map(|p| Pid::new(p.gains));
        }
        let tau = Vector3::new(
            self.pids[0].step(r[0], phi, 0.0, dt),
            self.pids[1].step(r[1], theta, 0.0, dt),
            self.pids[2].step(psi_r, psi, 0.0, dt),
        );
        let lift = self.pids[3].step(y.pos_g[2], x[2], p.weight_n(), dt);
        let thrust = (lift / tilt).max(0.0);
        self.last = Some((t_ns, thrust, tau));
        (Vector3::new(0.0, 0.0, thrust), tau)
    }
}
