//! The controller without transport: everything it keeps from tick to tick and every
//! decision it makes (the copper-rs task shape). [`crate::node`] drains the topics into it,
//! asks it for the tick's wrench and publishes it.
//!
//! The fallback ladder (docs/faults.md) lives here: a fresh plan, the last plan shifted by
//! time, hold the last commanded position ([`PlanFollower`], mode NOMINAL, STALE_PLAN,
//! HOLD); without estimates, the last wrench for the state timeout, then dead reckoning on
//! the IMU from the last estimate, level, descending (mode DESCENT); before any estimate,
//! the hover thrust, level (none on a ground start). A mission item `idle` commands no
//! thrust: the vehicle on the ground before its take-off.

use crate::dead_reckoning::DeadReckoner;
use crate::mission::{self, Mission};
use crate::plan::{self, PlanFollower};
use crate::rpg::{self, RpgLaw};
use crate::target::{self as run_target, Targets};
use ipc_types::{EstimatedState, Param, Plan, Setpoint, Target, Wrench, control_mode};
use scenario::params::LawGains;
use scenario::quad_x::TrajectoryConfig;
use scenario::{Scenario, VehicleConfig};
use std::collections::VecDeque;
use vehicle::OutputCommand;
use vehicle::Vector3;
use vehicle::tilt_quad::{Gains, VehicleParams};
use vehicle::trajectory::FlatOutput;

/// Largest |theta| accepted (rad): M(alpha) of eq. (16) is singular at pi/2.
const PITCH_LIMIT: f64 = 1.4;

/// Largest |position| (m), |velocity| (m/s) and |body rate| (rad/s) accepted: far outside
/// any flight, a corrupted estimate.
const STATE_LIMITS: [f64; 3] = [1e4, 1e3, 1e3];

/// Whether an estimate can be flown on.
pub fn valid(s: &EstimatedState) -> bool {
    let x = &s.x;
    x.iter().all(|v| v.is_finite())
        && x[4].abs() < PITCH_LIMIT
        && x[0..3].iter().all(|v| v.abs() < STATE_LIMITS[0])
        && x[6..9].iter().all(|v| v.abs() < STATE_LIMITS[1])
        && x[9..12].iter().all(|v| v.abs() < STATE_LIMITS[2])
        && s.quat_gb.iter().all(|v| v.is_finite())
}

/// The vehicle's flight law, chosen once from the scenario's vehicle: u = h(x, y_bar), or
/// the tracking of a reference trajectory.
#[derive(Debug, Clone)]
pub enum FlightLaw {
    /// Seed 000's PD law (29)-(30) on the thrust-vectoring quadrotor.
    TiltQuadPd {
        /// The vehicle.
        params: VehicleParams,
        /// k1..k4.
        gains: Gains,
    },
    /// Seed 002's cascade on the X quadrotor.
    Rpg(Box<RpgLaw>),
    /// Seed 003's PIDs on the "+" quadcopter.
    Pid(Box<crate::pid_law::PidLaw>),
}

impl FlightLaw {
    /// The law of the scenario's vehicle.
    pub fn of(sc: &Scenario) -> Self {
        match sc.model {
            VehicleConfig::TiltQuad(t) => Self::TiltQuadPd {
                params: t.params,
                gains: sc.gains,
            },
            VehicleConfig::QuadX(q) => Self::Rpg(Box::new(
                RpgLaw::new(q.params, q.control)
                    .expect("validation refuses a Q without a stabilising Riccati solution"),
            )),
            VehicleConfig::QuadPlus(q) => Self::Pid(Box::new(crate::pid_law::PidLaw::new(&q))),
        }
    }

    /// Body force and torque at `t_ns` for state `x` (attitude `quat`) and command `y`: a
    /// position and heading to hold (a trajectory-tracking law holds it as a reference at
    /// rest).
    pub fn wrench(
        &mut self,
        t_ns: u64,
        x: &[f64; 12],
        quat: &[f64; 4],
        y: &OutputCommand,
    ) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Self::TiltQuadPd { params, gains } => {
                vehicle::tilt_quad::control::pd_control(params, gains, x, y)
            }
            Self::Rpg(law) => {
                let r = FlatOutput {
                    pos: y.pos_g,
                    heading: y.euler[2],
                    ..FlatOutput::default()
                };
                law.track(t_ns, &rpg::body_state(x, quat), &|_| r)
            }
            Self::Pid(law) => law.wrench(t_ns, x, y),
        }
    }

    /// The law's gains, as a ground station sets them.
    pub fn gains(&self) -> LawGains {
        match self {
            Self::TiltQuadPd { gains, .. } => LawGains::TiltQuad(*gains),
            Self::Rpg(law) => LawGains::QuadX(*law.gains()),
            Self::Pid(law) => LawGains::QuadPlus(law.gains()),
        }
    }

    /// Gain `j` set to `v`, inside its range; false when refused (out of range, or a gain
    /// of another kind's law).
    pub fn set_gain(&mut self, j: usize, v: f64) -> bool {
        let mut g = self.gains();
        if g.set(j, v).is_err() {
            return false;
        }
        match (self, g) {
            (Self::TiltQuadPd { gains, .. }, LawGains::TiltQuad(k)) => *gains = k,
            (Self::Rpg(law), LawGains::QuadX(k)) => *law.gains_mut() = k,
            (Self::Pid(law), LawGains::QuadPlus(k)) => law.set_gains(k),
            _ => return false,
        }
        true
    }

    /// The body force that holds the vehicle level in hover (N).
    pub fn hover_force(&self) -> [f64; 3] {
        match self {
            Self::TiltQuadPd { params, .. } => [0.0, 0.0, params.weight_n()],
            Self::Rpg(law) => [0.0, 0.0, law.params().weight_n()],
            Self::Pid(law) => [0.0, 0.0, law.params().weight_n()],
        }
    }

    /// g (m/s^2), for the dead reckoning.
    pub fn gravity_mps2(&self) -> f64 {
        match self {
            Self::TiltQuadPd { params, .. } => params.gravity_mps2,
            Self::Rpg(law) => law.gravity_mps2(),
            Self::Pid(law) => law.params().gravity_mps2,
        }
    }
}

/// What a plan did to the follower.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanIn {
    /// Flown from its start.
    Accepted,
    /// Not finite or out of range: counted, and its sample flies on the previous plan.
    Rejected,
    /// Marked `no plan` by the guidance: its sample flies on the previous plan, not counted
    /// as a bad input.
    NoPlan,
}

/// The controller's state.
#[derive(Debug)]
pub struct ControllerCore {
    law: FlightLaw,
    timeout_ns: u64,
    descent_rate_mps: f64,
    follower: PlanFollower,
    mission: Mission,
    /// The commander's run-time targets, which supersede the mission.
    targets: Targets,
    /// Gains set in flight, not yet in force, by their tick (in the order sent).
    gains: Vec<Param>,
    /// The newest change put in force.
    gains_flown: u32,
    /// The position commanded at the last tick (where a new target's ramp starts).
    commanded: Option<Vector3<f64>>,
    /// The scenario's mission items, for what a setpoint does not carry (seed 003's square
    /// signal and manual throttles), by the setpoint's index.
    items: Vec<scenario::MissionItem>,
    /// The reference trajectory, for a trajectory-tracking vehicle.
    trajectory: Option<TrajectoryConfig>,
    /// Before any setpoint holds: the first estimated position, level.
    hold: Option<OutputCommand>,
    /// The newest wrench computed from an estimate.
    last: Option<Wrench>,
    /// The newest valid estimate.
    state: Option<EstimatedState>,
    /// IMU samples since the last estimate, for the dead reckoning.
    imu: VecDeque<(u64, [f64; 3], [f64; 3])>,
    /// The dead reckoning, once estimates have stopped.
    reckoner: Option<DeadReckoner>,
    /// A ground start: no thrust before the first estimate.
    on_ground: bool,
    /// What to do past the state timeout.
    state_loss: scenario::faults::StateLoss,
}

impl ControllerCore {
    /// The controller of a scenario, before any input.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            law: FlightLaw::of(sc),
            timeout_ns: sc.fallbacks.state_timeout_ns,
            descent_rate_mps: sc.fallbacks.descent_rate_mps,
            follower: PlanFollower::default(),
            mission: Mission::default(),
            targets: match sc.model {
                VehicleConfig::QuadX(_) => Targets::with_legs(),
                _ => Targets::default(),
            },
            gains: Vec::new(),
            gains_flown: 0,
            commanded: None,
            items: sc.mission.clone(),
            trajectory: sc.trajectory.clone(),
            hold: None,
            last: None,
            state: None,
            imu: VecDeque::new(),
            reckoner: None,
            on_ground: sc.on_ground,
            state_loss: sc.fallbacks.state_loss,
        }
    }

    /// The state timeout (ns).
    pub fn timeout_ns(&self) -> u64 {
        self.timeout_ns
    }

    /// The reference the last command of a trajectory-tracking law tracked
    /// (`commander/reference`).
    pub fn reference(&self) -> Option<ipc_types::Reference> {
        match &self.law {
            FlightLaw::Rpg(law) => law.reference(),
            FlightLaw::TiltQuadPd { .. } | FlightLaw::Pid(_) => None,
        }
    }

    /// Rotor telemetry (`plant/esc`), for a law whose torque estimate uses it; false when it
    /// is refused (not finite).
    pub fn esc(&mut self, e: &ipc_types::Esc) -> bool {
        if !e.thrust_n.iter().all(|f| f.is_finite() && f.abs() < 1e5) {
            return false;
        }
        if let FlightLaw::Rpg(law) = &mut self.law {
            law.esc(e.thrust_n);
        }
        true
    }

    /// A setpoint of the mission; false when it is rejected.
    pub fn setpoint(&mut self, s: Setpoint) -> bool {
        let ok = mission::valid(&s);
        if ok {
            self.mission.insert(s);
        }
        ok
    }

    /// A run-time target of the commander; false when it is rejected.
    pub fn target(&mut self, t: Target) -> bool {
        self.targets.insert(t)
    }

    /// A gain set in flight, flown from its tick on; false when it is rejected (not
    /// finite, out of its range, not a gain of this law).
    pub fn gain(&mut self, g: Param) -> bool {
        let ok = self.gains.len() < 4096
            && self.law.gains().set(g.gain as usize, g.value).is_ok()
            && g.seq > 0;
        if ok {
            // A change already had (sent again) is not made twice.
            if g.seq > self.gains_flown && !self.gains.iter().any(|p| p.seq == g.seq) {
                let at = self
                    .gains
                    .partition_point(|p| (p.valid_from_ns, p.seq) <= (g.valid_from_ns, g.seq));
                self.gains.insert(at, g);
            }
        }
        ok
    }

    /// The gains due at `t_ns` put in force, in their order.
    fn gains_due(&mut self, t_ns: u64) {
        let n = self.gains.partition_point(|p| p.valid_from_ns <= t_ns);
        for p in self.gains.drain(..n) {
            self.law.set_gain(p.gain as usize, p.value);
            self.gains_flown = self.gains_flown.max(p.seq);
        }
    }

    /// An IMU sample (the vehicle's clock, and the dead reckoning's input).
    pub fn imu(&mut self, t_ns: u64, gyro: [f64; 3], accel: [f64; 3]) {
        if self.imu.len() >= 4096 {
            self.imu.pop_front();
        }
        self.imu.push_back((t_ns, gyro, accel));
    }

    /// An estimate, with the vehicle's clock (the newest IMU tick): accepted unless invalid
    /// or older than the state timeout at that clock.
    pub fn estimate(&mut self, s: &EstimatedState, clock_ns: Option<u64>) -> bool {
        let t = s.header.sim_time_ns;
        if !valid(s) || clock_ns.is_some_and(|c| c > t + self.timeout_ns) {
            return false;
        }
        self.state = Some(*s);
        self.reckoner = None;
        while self.imu.front().is_some_and(|(ti, _, _)| *ti <= t) {
            self.imu.pop_front();
        }
        true
    }

    /// A plan of the guidance; `due` is the sample the tick waits for (lockstep), whose
    /// rejected plan means flying on the previous one.
    pub fn plan(&mut self, p: Plan, due: Option<u64>) -> PlanIn {
        if plan::valid(&p) {
            self.follower.insert(p);
            PlanIn::Accepted
        } else {
            if due == Some(p.header.sim_time_ns) {
                self.follower.skip_sample(p.header.sim_time_ns);
            }
            if p.status == ipc_types::plan_status::NO_PLAN {
                PlanIn::NoPlan
            } else {
                PlanIn::Rejected
            }
        }
    }

    /// Whether the plan of sample `t_k_ns` (or a later one) has arrived.
    pub fn has_sample(&self, t_k_ns: u64) -> bool {
        self.follower.has_sample(t_k_ns)
    }

    /// The simulated time of the newest valid estimate.
    pub fn contact_ns(&self) -> Option<u64> {
        self.state.map(|s| s.header.sim_time_ns)
    }

    /// The wrench of an accepted estimate: the plan in force, else the mission's setpoint,
    /// else hold; and whether a plan or a setpoint was in force (a wrench off NOMINAL then
    /// flies a fallback of the ladder, counted as a limit event).
    pub fn step(&mut self, s: &EstimatedState) -> (Wrench, bool) {
        let t = s.header.sim_time_ns;
        self.gains_due(t);
        let here = Vector3::new(s.x[0], s.x[1], s.x[2]);
        let commanded = self.commanded.unwrap_or(here);
        // A run-time target supersedes the trajectory too, from its tick on. The guidance
        // flies a position target itself (it plans toward it): its plan, when there is one,
        // is flown instead of the target's ramp. Idle and manual targets are never planned.
        let target = self.targets.command(t, commanded);
        let targeted = target.is_some();
        let target = match target {
            Some((_, run_target::Command::Position(_))) if self.follower.command(t).is_some() => {
                None
            }
            other => other,
        };
        if let (Some(tr), FlightLaw::Rpg(law), None) = (&self.trajectory, &mut self.law, target) {
            // A ground start idles until the trajectory starts (its take-off).
            let (f, tq) = if self.on_ground && t < tr.start_ns {
                (Vector3::zeros(), Vector3::zeros())
            } else {
                law.track(t, &rpg::body_state(&s.x, &s.quat_gb), &|t| tr.sample(t))
            };
            let w = Wrench {
                force_b_n: f.into(),
                torque_b_nm: tq.into(),
                setpoint_index: u32::MAX,
                mode: control_mode::NOMINAL,
                ..Wrench::default()
            };
            self.last = Some(w);
            return (w, true);
        }
        // Without guidance the follower holds no plan and yields nothing. A run-time target
        // supersedes the mission from its tick on.
        if let Some((seq, run_target::Command::Idle)) = target {
            // Every motor stopped: the vehicle disarmed, or armed before its take-off. A ramp
            // after it starts where the vehicle is.
            self.commanded = None;
            let w = Wrench {
                setpoint_index: run_target::TARGET_INDEX + seq,
                mode: control_mode::NOMINAL,
                ..Wrench::default()
            };
            self.last = Some(w);
            return (w, true);
        }
        if let (Some((seq, run_target::Command::Manual(u))), FlightLaw::Pid(law)) =
            (target, &mut self.law)
        {
            // Seed 003's manual mode from a ground station's sticks. An attitude target
            // after it ramps from where the vehicle is, its PIDs started afresh.
            self.commanded = Some(here);
            let (f, tq) = manual_wrench(law, &u);
            law.flown_manually();
            let w = Wrench {
                force_b_n: f.into(),
                torque_b_nm: tq.into(),
                setpoint_index: run_target::TARGET_INDEX + seq,
                mode: control_mode::NOMINAL,
                ..Wrench::default()
            };
            self.last = Some(w);
            return (w, true);
        }
        // The mission's idle item (on the ground, before any target) stops the motors
        // whatever the guidance plans.
        let idle_item = !targeted
            && self
                .mission
                .active(t)
                .and_then(|(i, _)| self.items.get(i as usize))
                .is_some_and(|i| i.idle);
        let active = (!idle_item)
            .then(|| self.follower.command(t))
            .flatten()
            .map(|(mode, y)| (u32::MAX, mode, y))
            .or_else(|| match target {
                Some((seq, run_target::Command::Position(y))) => {
                    Some((run_target::TARGET_INDEX + seq, control_mode::NOMINAL, y))
                }
                _ => None,
            })
            .or_else(|| {
                self.mission
                    .active(t)
                    .map(|(i, y)| (i, control_mode::NOMINAL, y))
            });
        let commanded = active.is_some();
        let (index, mode, y) = match active {
            Some(a) => a,
            None => {
                let y = *self.hold.get_or_insert(OutputCommand {
                    pos_g: Vector3::new(s.x[0], s.x[1], s.x[2]),
                    euler: Vector3::new(0.0, 0.0, s.x[5]),
                });
                (u32::MAX, control_mode::HOLD, y)
            }
        };
        self.commanded = Some(y.pos_g);
        let item = self
            .items
            .get(index as usize)
            .filter(|_| mode == control_mode::NOMINAL);
        let (f, tq) = match (item.and_then(|i| i.manual_throttle), &mut self.law) {
            // Idle on the ground before the take-off: no thrust, the flight law at rest
            // (its PIDs start at the take-off item).
            _ if item.is_some_and(|i| i.idle) => (Vector3::zeros(), Vector3::zeros()),
            // Seed 003's manual mode: the wrench the item's throttles make, which the "+"
            // mixing turns back into those throttles.
            (Some(u), FlightLaw::Pid(law)) => {
                let (f, tq) = manual_wrench(law, &u);
                law.flown_manually();
                (f, tq)
            }
            // A position target's minimum-snap leg, for the trajectory-tracking law.
            (_, FlightLaw::Rpg(law))
                if index >= run_target::TARGET_INDEX && self.targets.leg().is_some() =>
            {
                let (t0, leg) = self.targets.leg().expect("a leg");
                law.track(t, &rpg::body_state(&s.x, &s.quat_gb), &|t| {
                    leg.sample(t.saturating_sub(t0) as f64 * 1e-9)
                })
            }
            _ => {
                let (f, mut tq) = self.law.wrench(t, &s.x, &s.quat_gb, &y);
                // Seed 003's identification mode: the item's square signal on the PIDs'.
                if let Some(i) = item {
                    tq.x += i.identify_torque_nm(t);
                }
                (f, tq)
            }
        };
        let w = Wrench {
            force_b_n: f.into(),
            torque_b_nm: tq.into(),
            setpoint_index: index,
            mode,
            ..Wrench::default()
        };
        self.last = Some(w);
        (w, commanded)
    }

    /// The wrench of a tick at `clock_ns` whose estimate did not come, `age` after the last
    /// contact: the last wrench while within the timeout, then the descent on dead
    /// reckoning, or the hover thrust before any estimate.
    pub fn fallback(&mut self, clock_ns: u64, age: u64) -> Wrench {
        match (age <= self.timeout_ns, self.last, self.state) {
            // Late but within the timeout: the last wrench again.
            (true, Some(w), _) => w,
            // Lost, and seed 003's safety check asked for: every motor off.
            (false, _, Some(_)) if self.state_loss == scenario::faults::StateLoss::MotorsOff => {
                Wrench {
                    setpoint_index: u32::MAX,
                    mode: control_mode::MOTORS_OFF,
                    ..Wrench::default()
                }
            }
            // Lost: dead reckoning from the last estimate, descending.
            (_, _, Some(s)) => {
                let g = self.law.gravity_mps2();
                let r = self
                    .reckoner
                    .get_or_insert_with(|| DeadReckoner::new(&s, g));
                for &(t, g, a) in &self.imu {
                    if t <= clock_ns {
                        r.imu(t, g, a);
                    }
                }
                self.imu.retain(|(t, _, _)| *t > clock_ns);
                let y = r.descent(clock_ns, self.descent_rate_mps);
                let x = r.x();
                let q = vehicle::rotation::quat_to_array(&vehicle::rotation::quat_from_euler(
                    &Vector3::new(x[3], x[4], x[5]),
                ));
                let (f, t) = self.law.wrench(clock_ns, &x, &q, &y);
                Wrench {
                    force_b_n: f.into(),
                    torque_b_nm: t.into(),
                    setpoint_index: u32::MAX,
                    mode: control_mode::DESCENT,
                    ..Wrench::default()
                }
            }
            // Never had an estimate: hover thrust, level, until one comes (none on the
            // ground: a ground start's motors stay stopped).
            (_, _, None) => Wrench {
                force_b_n: if self.on_ground {
                    [0.0; 3]
                } else {
                    self.law.hover_force()
                },
                setpoint_index: u32::MAX,
                mode: control_mode::HOLD,
                ..Wrench::default()
            },
        }
    }
}

/// The wrench that seed 003's manual throttles `u` (0-100 % each) make, which the "+"
/// mixing turns back into those throttles.
fn manual_wrench(law: &crate::pid_law::PidLaw, u: &[f64; 4]) -> (Vector3<f64>, Vector3<f64>) {
    let p = law.params();
    let w = u.map(|x| p.speed_of_throttle(x));
    let (thrust, tq) = vehicle::quad_plus::model::wrench_of_speeds(p, &w);
    (Vector3::new(0.0, 0.0, thrust), tq)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const TICK: u64 = ipc_types::TICK_NS;

    fn scenario(file: &str) -> Scenario {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        Scenario::load(&dir.join(file)).expect("a shipped scenario")
    }

    fn estimate(t_ns: u64, x: [f64; 12]) -> EstimatedState {
        let mut s = EstimatedState {
            x,
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..EstimatedState::default()
        };
        s.header.sim_time_ns = t_ns;
        s
    }

    fn plan(t_k: u64, x: f64) -> Plan {
        let mut p = Plan {
            start_ns: t_k,
            sample_ns: 100_000_000,
            horizon: 3,
            ..Plan::default()
        };
        p.header.sim_time_ns = t_k;
        for j in 0..3 {
            p.y_bar[j] = [x, 0.0, 1.0, 0.0, 0.0, 0.0];
        }
        p
    }

    const HOVER_AT_1M: [f64; 12] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

    /// The limits of a flyable estimate are open: a pitch of exactly the limit, or a
    /// position, speed or rate of exactly its bound, is refused; just inside, taken. (Found
    /// by `cargo mutants`: `<` and `<=` flew alike.)
    #[test]
    fn an_estimate_on_a_limit_is_refused_and_one_just_inside_is_taken() {
        let on = |k: usize, v: f64| {
            let mut x = HOVER_AT_1M;
            x[k] = v;
            valid(&estimate(0, x))
        };
        for (k, limit) in [
            (4, PITCH_LIMIT),
            (0, STATE_LIMITS[0]),
            (6, STATE_LIMITS[1]),
            (9, STATE_LIMITS[2]),
        ] {
            assert!(!on(k, limit) && !on(k, -limit), "x[{k}] = {limit}");
            assert!(on(k, limit * (1.0 - 1e-9)), "x[{k}] just inside {limit}");
        }
    }

    /// Rotor telemetry is taken when finite and below 1e5 N, refused otherwise. (Found by
    /// `cargo mutants`: nothing read `esc`'s answer.)
    #[test]
    fn esc_telemetry_is_refused_when_not_finite_or_absurd() {
        let mut c = ControllerCore::new(&scenario("quadx-circle.toml"));
        let esc = |f: f64| ipc_types::Esc {
            thrust_n: [1.8, 1.8, 1.8, f],
            ..ipc_types::Esc::default()
        };
        assert!(c.esc(&esc(1.8)));
        assert!(c.esc(&esc(-1.8)));
        assert!(!c.esc(&esc(f64::NAN)));
        assert!(!c.esc(&esc(2e5)));
    }

    /// The whole ladder on the thrust-vectoring quadrotor of paper-a, driven tick by tick:
    /// a fresh plan flies NOMINAL, the same plan shifted two samples on flies STALE_PLAN,
    /// past its horizon the controller holds, and once estimates stop it holds the last
    /// wrench for the timeout and then descends on dead reckoning.
    #[test]
    fn the_ladder_fresh_shifted_hold_dead_reckoning() {
        let sc = scenario("paper-a.toml");
        let mut c = ControllerCore::new(&sc);
        assert_eq!(c.plan(plan(0, 1.0), Some(0)), PlanIn::Accepted);
        let mode_at = |c: &mut ControllerCore, t: u64| {
            let s = estimate(t, HOVER_AT_1M);
            assert!(c.estimate(&s, Some(t)));
            c.step(&s).0.mode
        };
        assert_eq!(mode_at(&mut c, 50 * TICK), control_mode::NOMINAL);
        assert_eq!(mode_at(&mut c, 250 * TICK), control_mode::STALE_PLAN);
        assert_eq!(mode_at(&mut c, 350 * TICK), control_mode::HOLD);
        // The plan of x = 1 pulls forward: positive body x force with a level attitude.
        let (w, _) = c.step(&estimate(351 * TICK, HOVER_AT_1M));
        assert!(w.force_b_n[0] > 0.0, "{w:?}");
        // Estimates stop after 351 ms: within the timeout the last wrench again.
        let timeout = c.timeout_ns();
        let held = c.fallback(351 * TICK + timeout, timeout);
        assert_eq!(held, w);
        // Past it: dead reckoning, descending, from the last estimate.
        for k in 352..=400 {
            c.imu(k * TICK, [0.0; 3], [0.0, 0.0, sc.model.gravity_mps2()]);
        }
        let d = c.fallback(400 * TICK, 49 * TICK);
        assert_eq!(d.mode, control_mode::DESCENT);
        // Level: the force points up the body z axis, less than the hover weight once the
        // altitude setpoint is below the reckoned altitude.
        assert!(
            d.force_b_n[2] > 0.0 && d.force_b_n[2] < c.law.hover_force()[2],
            "{d:?}"
        );
    }

    /// Under guidance on a ground start (mavlink-guided): the mission's idle item, then an
    /// idle target (armed on the ground), stop the motors whatever the guidance plans; a
    /// position target yields to the plan (the guidance plans toward it), and is flown as
    /// its ramp only while no plan is in force.
    #[test]
    fn idle_beats_the_plan_and_the_plan_beats_a_position_target() {
        let sc = scenario("mavlink-guided.toml");
        let mut c = ControllerCore::new(&sc);
        let m = &sc.mission[0];
        assert!(m.idle);
        let _ = c.setpoint(Setpoint {
            pos_g_m: m.position_m,
            euler_rad: m.euler_rad,
            index: 0,
            count: 1,
            valid_from_ns: 0,
            ..Setpoint::default()
        });
        let ground = [0.0; 12];
        let step = |c: &mut ControllerCore, k: u64| {
            let s = estimate(k * TICK, ground);
            assert!(c.estimate(&s, Some(k * TICK)));
            c.step(&s).0
        };
        assert_eq!(c.plan(plan(0, 1.0), Some(0)), PlanIn::Accepted);
        let w = step(&mut c, 10);
        assert_eq!(
            (w.force_b_n, w.setpoint_index),
            ([0.0; 3], 0),
            "the mission's idle"
        );
        let target = |seq: u32, kind: u32, from: u64| Target {
            seq,
            kind,
            valid_from_ns: from * TICK,
            pos_g_m: [0.0, 0.0, 1.0],
            speed_mps: 0.5,
            ..Target::default()
        };
        assert!(c.target(target(1, ipc_types::target_kind::IDLE, 20)));
        let w = step(&mut c, 20);
        assert_eq!(w.force_b_n, [0.0; 3]);
        assert_eq!(
            w.setpoint_index,
            run_target::TARGET_INDEX + 1,
            "the idle target"
        );
        assert!(c.target(target(2, ipc_types::target_kind::POSITION, 30)));
        let w = step(&mut c, 30);
        assert_eq!(
            w.setpoint_index,
            u32::MAX,
            "the plan, not the target: {w:?}"
        );
        assert!(w.force_b_n[0] > 0.0, "the plan's pull toward x = 1: {w:?}");
        assert!(c.target(target(3, ipc_types::target_kind::IDLE, 200)));
        assert_eq!(c.plan(plan(200, 1.0), Some(200)), PlanIn::Accepted);
        let w = step(&mut c, 210);
        assert_eq!(w.force_b_n, [0.0; 3], "disarmed again: {w:?}");
        // Without any plan, the position target's ramp: up from the ground at 0.5 m/s.
        let mut c = ControllerCore::new(&sc);
        assert!(c.target(target(1, ipc_types::target_kind::POSITION, 0)));
        let w = step(&mut c, 100);
        assert_eq!(w.setpoint_index, run_target::TARGET_INDEX + 1, "{w:?}");
        assert!(w.force_b_n[2] > 0.0, "{w:?}");
    }

    /// Seed 003's manual mode handed back to the PIDs (the "+" quad, a ground station's
    /// MANUAL then ALTCTL): they start afresh, so the first wrench of the attitude target
    /// is the same whatever they flew before the manual flight (here a roll of 0.1 rad held
    /// for 0.5 s, against nothing), and differs from the sticks' own.
    #[test]
    fn the_pids_start_afresh_after_the_manual_sticks() {
        let sc = scenario("mavlink-quad-plus.toml");
        let mut x = HOVER_AT_1M;
        x[3] = 0.02;
        let step = |c: &mut ControllerCore, k: u64| {
            let s = estimate(k * TICK, x);
            assert!(c.estimate(&s, Some(k * TICK)));
            c.step(&s).0
        };
        let target = |seq: u32, kind: u32, from: u64| Target {
            seq,
            kind,
            valid_from_ns: from * TICK,
            pos_g_m: [0.0, 0.0, 1.0],
            ..Target::default()
        };
        let manual = Target {
            throttle_pct: [48.0, 46.0, 47.0, 46.5],
            ..target(2, ipc_types::target_kind::MANUAL, 500)
        };
        let flown = |before: bool| {
            let mut c = ControllerCore::new(&sc);
            if before {
                // The PIDs fly a roll first (their integrals build).
                assert!(c.target(Target {
                    roll_rad: 0.1,
                    ..target(1, ipc_types::target_kind::ATTITUDE, 0)
                }));
                for k in 0..500 {
                    step(&mut c, k);
                }
            }
            assert!(c.target(manual));
            let mut m = step(&mut c, 500);
            for k in 501..600 {
                m = step(&mut c, k);
            }
            assert_eq!(m.setpoint_index, run_target::TARGET_INDEX + 2);
            assert!(c.target(target(3, ipc_types::target_kind::ATTITUDE, 600)));
            let w = step(&mut c, 600);
            assert_eq!(w.setpoint_index, run_target::TARGET_INDEX + 3);
            (m, w)
        };
        let ((m, after), (_, fresh)) = (flown(true), flown(false));
        assert_eq!(after.force_b_n, fresh.force_b_n);
        assert_eq!(after.torque_b_nm, fresh.torque_b_nm);
        assert_ne!(
            after.torque_b_nm, m.torque_b_nm,
            "the PIDs', not the sticks'"
        );
    }

    #[test]
    fn before_any_estimate_it_hovers_and_bad_inputs_are_refused() {
        let sc = scenario("paper-b.toml");
        let mut c = ControllerCore::new(&sc);
        let w = c.fallback(5 * TICK, 5 * TICK);
        assert_eq!(w.mode, control_mode::HOLD);
        assert_eq!(w.force_b_n[2], c.law.hover_force()[2]);
        let mut bad = estimate(0, HOVER_AT_1M);
        bad.x[0] = f64::NAN;
        assert!(!c.estimate(&bad, None));
        bad.x[0] = 0.0;
        bad.x[4] = 1.45; // near the Euler 1-2-3 singularity
        assert!(!c.estimate(&bad, None));
        // Older than the timeout at the vehicle's clock.
        let old = estimate(0, HOVER_AT_1M);
        assert!(!c.estimate(&old, Some(c.timeout_ns() + 1)));
        assert!(c.estimate(&old, Some(c.timeout_ns())));
        let mut nan_plan = plan(0, 1.0);
        nan_plan.y_bar[0][0] = f64::NAN;
        assert_eq!(c.plan(nan_plan, Some(0)), PlanIn::Rejected);
        // The rejected plan of the sample due still counts as arrived.
        assert!(c.has_sample(0));
        // Without a plan or a setpoint: hold the first estimated position.
        let s = estimate(TICK, HOVER_AT_1M);
        assert!(!c.step(&s).1, "nothing commanded yet");
        assert_eq!(c.step(&s).0.mode, control_mode::HOLD);
        let mut sp = Setpoint {
            pos_g_m: [1.0, 0.0, 1.0],
            count: 1,
            ..Setpoint::default()
        };
        assert!(c.setpoint(sp));
        assert_eq!(c.step(&s).0.mode, control_mode::NOMINAL);
        sp.pos_g_m[0] = f64::INFINITY;
        assert!(!c.setpoint(sp));
    }

    /// The wrench names the mission item it flies; a trajectory's names none. (Found by
    /// `cargo mutants`: the index could be left out.)
    #[test]
    fn the_wrench_names_the_setpoint_it_flies() {
        let mut c = ControllerCore::new(&scenario("paper-b.toml"));
        let s = estimate(TICK, HOVER_AT_1M);
        assert!(c.estimate(&s, None));
        let sp = |index: u32, from: u64| Setpoint {
            pos_g_m: [0.5 * f64::from(index), 0.0, 1.0],
            index,
            count: 3,
            valid_from_ns: from,
            ..Setpoint::default()
        };
        assert!(c.setpoint(sp(0, 0)) && c.setpoint(sp(2, 5 * TICK)));
        assert_eq!(c.step(&s).0.setpoint_index, 0);
        assert_eq!(c.step(&estimate(6 * TICK, HOVER_AT_1M)).0.setpoint_index, 2);
        let mut x = ControllerCore::new(&scenario("quadx-circle.toml"));
        let s = estimate(TICK, HOVER_AT_1M);
        assert!(x.estimate(&s, None));
        assert_eq!(x.step(&s).0.setpoint_index, u32::MAX);
    }

    /// A gain set in flight is flown from its tick, not before: seed 000's PD law on a
    /// position error, its force checked against (30) computed by hand with the old k3 and
    /// then the new one. Out of range, of no gain of the law, or unnumbered, refused.
    #[test]
    fn a_gain_set_in_flight_is_flown_from_its_tick() {
        let sc = scenario("paper-b.toml");
        let mut c = ControllerCore::new(&sc);
        let sp = Setpoint {
            pos_g_m: [0.2, 0.0, 1.0],
            count: 1,
            ..Setpoint::default()
        };
        assert!(c.setpoint(sp));
        let gain = |j: u32, value: f64, seq: u32| {
            let mut g = Param {
                valid_from_ns: 5 * TICK,
                value,
                gain: j,
                seq,
                ..Param::default()
            };
            g.header.sim_time_ns = TICK;
            g
        };
        assert!(!c.gain(gain(2, -1.0, 1)), "a negative k3");
        assert!(!c.gain(gain(4, 1.0, 1)), "the PD law has 4 gains");
        assert!(!c.gain(gain(2, 4.0, 0)), "unnumbered");
        assert!(c.gain(gain(2, 4.0, 1)));
        // At rest 0.2 m short of the setpoint, level: (30)'s force along x is m k3 0.2.
        let p = match &c.law {
            FlightLaw::TiltQuadPd { params, .. } => *params,
            _ => panic!("a tilt-quad"),
        };
        for (t, k3) in [(4 * TICK, sc.gains.k3), (5 * TICK, 4.0), (6 * TICK, 4.0)] {
            let s = estimate(t, HOVER_AT_1M);
            assert!(c.estimate(&s, None));
            let f = c.step(&s).0.force_b_n[0];
            let want = p.mass_kg * k3 * 0.2;
            assert!((f - want).abs() < 1e-9, "t = {t}: {f} against {want}");
        }
        // The same change sent again (to a restarted controller) changes nothing.
        assert!(c.gain(gain(2, 4.0, 1)));
        assert!(c.gains.is_empty());
    }

    /// Seed 003's identification signal is added to the roll torque of the PIDs: the same
    /// estimates with and without it differ, tick by tick, by exactly the square signal
    /// (+A for half a second, then -A). (Found by `cargo mutants`: `+=` and `-=` flew alike.)
    #[test]
    fn the_identification_signal_adds_to_the_roll_torque() {
        let with = scenario("quad-plus-identify.toml");
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/quad-plus-identify.toml"),
        )
        .expect("the scenario");
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let without = Scenario::parse(
            &dir.join("quad-plus-identify.toml"),
            &text.replace("identify-roll-torque-nm = 0.05", ""),
        )
        .expect("without the signal");
        let (mut a, mut b) = (ControllerCore::new(&with), ControllerCore::new(&without));
        let mut seen = [false; 2];
        for k in 0..2000u64 {
            let t = k * TICK;
            let mut x = HOVER_AT_1M;
            x[3] = 0.01 * (k as f64 * 0.01).sin();
            let s = estimate(t, x);
            for (c, sc) in [(&mut a, &with), (&mut b, &without)] {
                assert!(c.estimate(&s, None));
                for (j, m) in sc.mission.iter().enumerate() {
                    let _ = c.setpoint(Setpoint {
                        pos_g_m: m.position_m,
                        euler_rad: m.euler_rad,
                        index: j as u32,
                        count: sc.mission.len() as u32,
                        valid_from_ns: m.t_ns,
                        ..Setpoint::default()
                    });
                }
            }
            let d = a.step(&s).0.torque_b_nm[0] - b.step(&s).0.torque_b_nm[0];
            let want = match t {
                t if t < 1_000_000_000 => 0.0,
                t if (t - 1_000_000_000) % 1_000_000_000 < 500_000_000 => 0.05,
                _ => -0.05,
            };
            assert!((d - want).abs() < 1e-12, "t = {t}: {d} against {want}");
            seen[usize::from(want < 0.0)] |= want != 0.0;
        }
        assert_eq!(seen, [true, true], "both halves of the square");
    }

    /// Seed 002's law flies the heading it is given. A quad-x always tracks its trajectory,
    /// so its law meets a setpoint only in the descent on dead reckoning, which keeps the
    /// last estimate's heading: a vehicle turned by 0.3 rad descends without a yaw torque.
    /// (Found by `cargo mutants`: the heading could be left at its default, 0, which would
    /// turn it back.)
    #[test]
    fn the_rate_law_descends_on_the_last_heading() {
        let sc = scenario("quadx-hover.toml");
        let descent_yaw_torque = |psi: f64| {
            let mut c = ControllerCore::new(&sc);
            let mut x = HOVER_AT_1M;
            x[5] = psi;
            let mut s = estimate(TICK, x);
            s.quat_gb = vehicle::rotation::quat_to_array(&vehicle::rotation::quat_from_euler(
                &vehicle::Vector3::new(0.0, 0.0, psi),
            ));
            assert!(c.estimate(&s, Some(TICK)));
            let d = c.fallback(TICK + 2 * c.timeout_ns(), 2 * c.timeout_ns());
            assert_eq!(d.mode, control_mode::DESCENT);
            d.torque_b_nm[2]
        };
        // The law is the same about any heading: turned by 0.3 rad, the descent's yaw torque
        // is the unturned one's.
        let (level, turned) = (descent_yaw_torque(0.0), descent_yaw_torque(0.3));
        assert!((turned - level).abs() < 1e-9, "{turned} against {level}");
    }

    /// The descent reckons on the IMU: a vehicle whose accelerometer says it climbs is
    /// reckoned higher, so it is commanded less thrust than one whose IMU says it holds.
    /// (Found by `cargo mutants`: `imu` could drop its samples.)
    #[test]
    fn the_descent_reckons_on_the_imu() {
        let sc = scenario("paper-a.toml");
        let g = sc.model.gravity_mps2();
        let descend = |climb: f64| {
            let mut c = ControllerCore::new(&sc);
            let s = estimate(TICK, HOVER_AT_1M);
            assert!(c.estimate(&s, Some(TICK)));
            let _ = c.step(&s);
            for k in 2..=400u64 {
                c.imu(k * TICK, [0.0; 3], [0.0, 0.0, g + climb]);
            }
            c.fallback(400 * TICK, 399 * TICK)
        };
        let (held, climbing) = (descend(0.0), descend(2.0));
        assert_eq!(held.mode, control_mode::DESCENT);
        assert!(
            climbing.force_b_n[2] < held.force_b_n[2] - 1e-6,
            "{climbing:?} against {held:?}"
        );
    }
}
