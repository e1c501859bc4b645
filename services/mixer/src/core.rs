//! The mixer without transport: the allocation of the scenario's vehicle, the rotor fault
//! watch, the link-loss failsafe (the copper-rs task shape). [`crate::node`] drains the
//! topics into it and publishes what it returns.
//!
//! The fallback ladder (docs/faults.md): a fresh wrench is allocated; a late one (older
//! than the current tick of `plant/imu`, the vehicle's clock) is held while younger than the
//! link timeout; past it the link is lost and the scenario's failsafe runs (seed 003: motors
//! off; or a level descent).

use crate::allocation::{Allocation, Allocator};
use ipc_types::{Esc, Wrench, failsafe};
use scenario::faults::MixerFailsafe;
use scenario::{Scenario, VehicleConfig};
use vehicle::tilt_quad::rotor::{RotorState, Wrench6};

/// Largest force or torque component accepted from the controller (N, N m): far beyond what
/// any rotor set makes, small enough to keep the allocation well scaled.
const WRENCH_LIMIT: f64 = 1e5;

/// Whether a wrench can be allocated.
pub fn valid(w: &Wrench) -> bool {
    w.force_b_n
        .iter()
        .chain(w.torque_b_nm.iter())
        .all(|v| v.is_finite() && v.abs() < WRENCH_LIMIT)
}

/// The vehicle's control allocation, chosen once from the scenario's vehicle.
#[allow(clippy::large_enum_variant)] // chosen once per process
pub enum Mixing {
    /// Seed 000's thrust-vectoring quadrotor: u = Gamma z under the spin and tilt bounds.
    TiltQuad {
        /// The allocator (on three rotors once one has failed).
        allocator: Allocator,
        /// The vehicle.
        params: vehicle::tilt_quad::VehicleParams,
        /// Whether the bounds are enforced.
        limits: bool,
    },
    /// Seed 002's X quadrotor: iterative mixing, Algorithm 1, battery compensation.
    QuadX(crate::quad_x::QuadXMixer),
    /// Seed 003's "+" quadcopter: its control mixing.
    QuadPlus(crate::quad_plus::QuadPlusMixer),
}

impl Mixing {
    /// The allocation of the scenario's vehicle.
    pub fn of(sc: &Scenario) -> Self {
        match sc.model {
            VehicleConfig::TiltQuad(t) => Self::TiltQuad {
                allocator: Allocator::new(t.params, t.actuator_limits),
                params: t.params,
                limits: t.actuator_limits,
            },
            VehicleConfig::QuadX(q) => {
                Self::QuadX(crate::quad_x::QuadXMixer::new(q.params, q.mixing))
            }
            VehicleConfig::QuadPlus(q) => {
                Self::QuadPlus(crate::quad_plus::QuadPlusMixer::new(q.params))
            }
        }
    }

    /// Allocates a body wrench.
    pub fn allocate(&mut self, u: &Wrench6) -> Allocation {
        match self {
            Self::TiltQuad { allocator, .. } => allocator.allocate(u),
            Self::QuadX(m) => m.allocate(u),
            Self::QuadPlus(m) => m.allocate(u),
        }
    }

    /// Every motor off.
    fn motors_off(&self) -> Allocation {
        match self {
            Self::TiltQuad { .. } => Allocation::default(),
            Self::QuadX(m) => m.motors_off(),
            Self::QuadPlus(m) => m.motors_off(),
        }
    }

    /// The weight (N), for the hover and descent wrenches.
    pub fn weight_n(&self) -> f64 {
        match self {
            Self::TiltQuad { params, .. } => params.weight_n(),
            Self::QuadX(m) => m.weight_n(),
            Self::QuadPlus(m) => m.weight_n(),
        }
    }

    /// Reallocates on the other rotors, rotor `k` stuck at `measured`.
    fn fail_rotor(&mut self, k: usize, measured: RotorState) {
        match self {
            Self::TiltQuad {
                allocator,
                params,
                limits,
            } => *allocator = Allocator::with_failed_rotor(*params, *limits, k, measured),
            Self::QuadX(_) | Self::QuadPlus(_) => {}
        }
    }

    /// The tilt-quad's allocator, for its rotor watch; `None` for a kind without one.
    fn allocator(&mut self) -> Option<&mut Allocator> {
        match self {
            Self::TiltQuad { allocator, .. } => Some(allocator),
            Self::QuadX(_) | Self::QuadPlus(_) => None,
        }
    }
}

/// The mixer's state.
pub struct MixerCore {
    mixing: Mixing,
    rotors: RotorWatch,
    failsafe: MixerFailsafe,
    timeout_ns: u64,
    hover: Wrench6,
    descend: Wrench6,
    /// The newest valid wrench's tick (or the first tick this process saw: a mixer that just
    /// started counts its start as the last contact), and its allocation.
    contact_ns: Option<u64>,
    last: Option<Allocation>,
    /// Seed 003's connection check: the timeout, the newest check's instant (or the first
    /// tick this process saw), the newest instant known to have passed (a check or, in
    /// lockstep, a null one), and the tick the motors were cut at.
    check_timeout_ns: Option<u64>,
    check_ns: Option<u64>,
    check_known_ns: Option<u64>,
    commander_lost_ns: Option<u64>,
    /// A load-cell experiment: the stand's schedule, which the rotor on the cell is
    /// commanded from in place of the controller's wrench.
    stand: Option<scenario::load_cell::LoadCellConfig>,
}

impl MixerCore {
    /// The mixer of a scenario, before any input.
    pub fn new(sc: &Scenario) -> Self {
        let mixing = Mixing::of(sc);
        let fb = &sc.fallbacks;
        let w = mixing.weight_n();
        Self {
            rotors: RotorWatch::new(fb),
            failsafe: fb.mixer_failsafe,
            timeout_ns: fb.link_timeout_ns,
            hover: Wrench6::from_column_slice(&[0.0, 0.0, w, 0.0, 0.0, 0.0]),
            descend: Wrench6::from_column_slice(&[
                0.0,
                0.0,
                fb.descend_thrust_ratio * w,
                0.0,
                0.0,
                0.0,
            ]),
            mixing,
            contact_ns: None,
            last: None,
            check_timeout_ns: fb.commander_check_timeout_ns,
            check_ns: None,
            check_known_ns: None,
            commander_lost_ns: None,
            stand: sc.load_cell.clone(),
        }
    }

    /// On the stand (a load-cell experiment), the command of tick `t_ns`: every motor at its
    /// lowest input but the rotor on the cell, at the schedule's. `None` in a flight.
    fn on_stand(&self, t_ns: u64) -> Option<Allocation> {
        let s = self.stand.as_ref()?;
        let mut a = self.mixing.motors_off();
        let lowest = a.motor_input[s.rotor];
        a.motor_input[s.rotor] = s.at(t_ns, lowest).input;
        Some(a)
    }

    /// Whether this mixer watches the commander's connection checks.
    pub fn checks_commander(&self) -> bool {
        self.check_timeout_ns.is_some()
    }

    /// A connection check of the commander (`commander/check`), of instant `t_ns`; `sent`
    /// false for a null one (lockstep: the commander was silent then).
    pub fn check(&mut self, t_ns: u64, sent: bool) {
        let newer = |c: Option<u64>| Some(c.map_or(t_ns, |c| c.max(t_ns)));
        if sent {
            self.check_ns = newer(self.check_ns);
        }
        self.check_known_ns = newer(self.check_known_ns);
    }

    /// Whether the check instant due by tick `t_ns` (the newest of the check period) is
    /// known: its check, or its null check, is in.
    pub fn has_check_due(&self, t_ns: u64) -> bool {
        let due = t_ns / ipc_types::CHECK_PERIOD_NS * ipc_types::CHECK_PERIOD_NS;
        self.check_known_ns.is_some_and(|c| c >= due)
    }

    /// At tick `t_ns`: every motor at 0 when the commander's newest check is older than the
    /// timeout, from then on for the rest of the run (seed 003: the motors are shut down; a
    /// check that comes back later does not start them again).
    pub fn commander_lost(&mut self, t_ns: u64) -> Option<Allocation> {
        let timeout = self.check_timeout_ns?;
        if self.commander_lost_ns.is_none()
            && t_ns.saturating_sub(*self.check_ns.get_or_insert(t_ns)) > timeout
        {
            self.commander_lost_ns = Some(t_ns);
        }
        self.commander_lost_ns.map(|_| self.mixing.motors_off())
    }

    /// The link timeout (ns).
    pub fn timeout_ns(&self) -> u64 {
        self.timeout_ns
    }

    /// The tick of the last contact.
    pub fn contact_ns(&self) -> Option<u64> {
        self.contact_ns
    }

    /// A tick of the vehicle's clock (`plant/imu`).
    pub fn clock(&mut self, t_ns: u64) {
        self.contact_ns.get_or_insert(t_ns);
    }

    /// Rotor telemetry: the rotor taken for failed now, when one is, after which the
    /// allocation runs on the other three.
    pub fn esc(&mut self, m: &Esc) -> Option<usize> {
        let k = self.rotors.telemetry(m, self.mixing.allocator()?)?;
        if self.mixing.allocator()?.failed_rotor().is_some() {
            return None;
        }
        self.mixing.fail_rotor(k, rotor_state(m, k));
        Some(k)
    }

    /// A wrench, with the vehicle's clock: its allocation, or `None` when it is rejected
    /// (not finite, out of range, or older than the link timeout at the clock).
    pub fn wrench(&mut self, w: &Wrench, clock_ns: Option<u64>) -> Option<Allocation> {
        let t = w.header.sim_time_ns;
        if !valid(w) || clock_ns.is_some_and(|c| c > t + self.timeout_ns) {
            return None;
        }
        let u = Wrench6::from_column_slice(&[
            w.force_b_n[0],
            w.force_b_n[1],
            w.force_b_n[2],
            w.torque_b_nm[0],
            w.torque_b_nm[1],
            w.torque_b_nm[2],
        ]);
        let a = self.on_stand(t).unwrap_or_else(|| self.mixing.allocate(&u));
        self.contact_ns = Some(t);
        self.last = Some(a);
        Some(a)
    }

    /// The command of tick `t_ns` without its wrench, `age` after the last contact, and the
    /// failsafe state it is in: the last allocation (or hover) while within the timeout,
    /// then the scenario's failsafe; on the stand, the stand's command.
    pub fn fallback(&mut self, t_ns: u64, age: u64) -> (Allocation, u32) {
        if let Some(a) = self.on_stand(t_ns) {
            return (a, failsafe::HOLD_LAST);
        }
        if age <= self.timeout_ns {
            match self.last {
                Some(a) => (a, failsafe::HOLD_LAST),
                None => (self.mixing.allocate(&self.hover), failsafe::HOLD_LAST),
            }
        } else {
            match self.failsafe {
                MixerFailsafe::MotorsOff => (self.mixing.motors_off(), failsafe::MOTORS_OFF),
                MixerFailsafe::Descend => (self.mixing.allocate(&self.descend), failsafe::DESCEND),
            }
        }
    }

    /// The command of tick `t_ns` went out: the rotor watch compares it with the telemetry
    /// of the step after it.
    pub fn sent(&mut self, t_ns: u64, a: &Allocation) {
        self.rotors.sent(t_ns, &a.rotors);
    }

    /// A battery measurement (`plant/battery`); false when it is refused.
    pub fn battery(&mut self, v: f64) -> bool {
        match &mut self.mixing {
            Mixing::QuadX(m) => m.battery(v),
            Mixing::TiltQuad { .. } | Mixing::QuadPlus(_) => false,
        }
    }
}

/// Rotor fault detection: each rotor's ESC and servo telemetry (`plant/esc`, the state
/// applied over the step after a command) against the command sent for that step. A rotor
/// whose spin or tilt disagrees by more than the scenario's bounds (`[mixer]
/// rotor-fault-*`; by default 30 rad/s and 0.05 rad, above what the plant's optional spin
/// lag and tilt-rate limit give for the shipped scenarios' commands) for long enough (20
/// ticks) is taken for failed.
#[derive(Debug)]
struct RotorWatch {
    sent: std::collections::VecDeque<(u64, [RotorState; 4])>,
    disagree: [u32; 4],
    spin_radps: f64,
    tilt_rad: f64,
    ticks: u32,
}

impl RotorWatch {
    fn new(f: &scenario::faults::FallbackConfig) -> Self {
        Self {
            sent: Default::default(),
            disagree: [0; 4],
            spin_radps: f.rotor_fault_spin_radps,
            tilt_rad: f.rotor_fault_tilt_rad,
            ticks: (f.rotor_fault_ns / ipc_types::TICK_NS).max(1) as u32,
        }
    }

    fn sent(&mut self, t_ns: u64, r: &[RotorState; 4]) {
        if self.sent.len() >= 256 {
            self.sent.pop_front();
        }
        self.sent.push_back((t_ns, *r));
    }

    /// Takes one telemetry message; returns a rotor that has disagreed long enough. Keeps
    /// a failed rotor's measured state current in the allocator.
    fn telemetry(&mut self, m: &Esc, allocator: &mut Allocator) -> Option<usize> {
        if let Some(k) = allocator.failed_rotor() {
            allocator.set_failed_state(rotor_state(m, k));
        }
        let t = m.header.sim_time_ns.checked_sub(ipc_types::TICK_NS)?;
        while self.sent.front().is_some_and(|(ts, _)| *ts < t) {
            self.sent.pop_front();
        }
        let &(ts, cmd) = self.sent.front()?;
        if ts != t {
            return None;
        }
        let mut out = None;
        for (k, c) in cmd.iter().enumerate() {
            let meas = rotor_state(m, k);
            let off = (meas.spin_radps - c.spin_radps).abs() > self.spin_radps
                || (meas.eps_rad - c.eps_rad).abs() > self.tilt_rad
                || (meas.eta_rad - c.eta_rad).abs() > self.tilt_rad;
            self.disagree[k] = if off { self.disagree[k] + 1 } else { 0 };
            if self.disagree[k] >= self.ticks && out.is_none() {
                out = Some(k);
            }
        }
        out
    }
}

fn rotor_state(m: &Esc, k: usize) -> RotorState {
    RotorState {
        spin_radps: m.spin_radps[k],
        eps_rad: m.tilt_eps_rad[k],
        eta_rad: m.tilt_eta_rad[k],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Telemetry of the step after the command of `t_ms`, rotor 2 spinning `off` rad/s
    /// away from it.
    fn esc(t_ms: u64, cmd: &[RotorState; 4], off: f64) -> Esc {
        let mut m = Esc::default();
        m.header.sim_time_ns = (t_ms + 1) * 1_000_000;
        for (k, c) in cmd.iter().enumerate() {
            m.spin_radps[k] = c.spin_radps + if k == 2 { off } else { 0.0 };
            m.tilt_eps_rad[k] = c.eps_rad;
            m.tilt_eta_rad[k] = c.eta_rad;
        }
        m
    }

    /// A rotor is taken for failed after exactly the scenario's number of disagreeing ticks
    /// in a row, not for a disagreement within its bound, and not when one tick in between
    /// agrees; the bounds come from the scenario.
    #[test]
    fn rotor_watch_counts_disagreeing_ticks_in_a_row() {
        let cmd = [RotorState {
            spin_radps: 500.0,
            eps_rad: 0.1,
            eta_rad: -0.1,
        }; 4];
        let mut alloc = Allocator::new(vehicle::tilt_quad::VehicleParams::paper(), true);
        let cfg = scenario::faults::FallbackConfig {
            rotor_fault_spin_radps: 50.0,
            rotor_fault_ns: 5_000_000,
            ..Default::default()
        };
        let mut w = RotorWatch::new(&cfg);
        let mut found = Vec::new();
        for t in 0..20u64 {
            w.sent(t * 1_000_000, &cmd);
            // Ticks 0-4: 40 rad/s off (within 50). 5-8: 60 off. 9: agrees. 10-19: 60 off.
            let off = match t {
                0..=4 => 40.0,
                9 => 0.0,
                _ => 60.0,
            };
            if let Some(k) = w.telemetry(&esc(t, &cmd, off), &mut alloc) {
                found.push((t, k));
            }
        }
        // Five in a row first at tick 14 (10..=14), and on every tick after it.
        assert_eq!(found.first(), Some(&(14, 2)));
        assert_eq!(found.len(), 6);
    }

    fn scenario(file: &str, edit: impl FnOnce(String) -> String) -> Scenario {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).expect("a shipped scenario");
        Scenario::parse(&path, &edit(text)).expect("valid")
    }

    fn hover_wrench(core: &MixerCore, t_ns: u64) -> Wrench {
        let mut w = Wrench {
            force_b_n: [0.0, 0.0, core.mixing_weight()],
            ..Wrench::default()
        };
        w.header.sim_time_ns = t_ns;
        w
    }

    impl MixerCore {
        fn mixing_weight(&self) -> f64 {
            self.mixing.weight_n()
        }
    }

    /// The link-loss ladder without a process: a fresh wrench is allocated, a late one
    /// beyond the timeout is refused, a silent link holds the last command for the timeout
    /// and then runs the scenario's failsafe (motors off by default, a level descent at
    /// 0.9 of the weight when asked).
    #[test]
    fn the_failsafe_ladder() {
        let sc = scenario("paper-a.toml", |t| t);
        let mut m = MixerCore::new(&sc);
        let timeout = m.timeout_ns();
        let a = m.wrench(&hover_wrench(&m, 0), Some(0)).expect("allocated");
        assert!(a.rotors.iter().all(|r| r.spin_radps > 400.0), "{a:?}");
        assert!(m.wrench(&hover_wrench(&m, 0), Some(timeout + 1)).is_none());
        let mut nan = hover_wrench(&m, 1_000_000);
        nan.force_b_n[2] = f64::NAN;
        assert!(m.wrench(&nan, None).is_none());
        let (held, state) = m.fallback(0, timeout);
        assert_eq!((held.rotors, state), (a.rotors, failsafe::HOLD_LAST));
        let (off, state) = m.fallback(0, timeout + 1);
        assert_eq!(state, failsafe::MOTORS_OFF);
        assert!(off.rotors.iter().all(|r| r.spin_radps == 0.0));

        let sc = scenario("paper-a.toml", |t| {
            format!("{t}\n[mixer]\nfailsafe = \"descend\"\n")
        });
        let mut m = MixerCore::new(&sc);
        // Before any wrench the hold is the hover.
        let (hover, state) = m.fallback(0, 0);
        assert_eq!(state, failsafe::HOLD_LAST);
        let (down, state) = m.fallback(0, m.timeout_ns() + 1);
        assert_eq!(state, failsafe::DESCEND);
        let thrust = |a: &Allocation| a.achieved[2];
        assert!((thrust(&down) - 0.9 * thrust(&hover)).abs() < 1e-6 * thrust(&hover));
    }

    /// A rotor that stops following its commands is taken for failed after the scenario's
    /// ticks, once, and the allocation then runs on the other three: the failed rotor's
    /// command stays at its measured state while the wrench is still made.
    #[test]
    fn a_failed_rotor_is_reallocated_around() {
        let sc = scenario("paper-a.toml", |t| t);
        let mut m = MixerCore::new(&sc);
        let mut failed = Vec::new();
        for k in 0..40u64 {
            let t = k * 1_000_000;
            let a = m.wrench(&hover_wrench(&m, t), Some(t)).expect("allocated");
            m.sent(t, &a);
            // The step after tick t: rotor 3 (index 2) stopped.
            let mut e = esc(k, &a.rotors, 0.0);
            e.spin_radps[2] = 0.0;
            if let Some(r) = m.esc(&e) {
                failed.push((k, r));
            }
        }
        assert_eq!(failed, [(19, 2)], "20 ticks of 0.02 s, once");
        let a = m
            .wrench(&hover_wrench(&m, 40_000_000), None)
            .expect("allocated");
        assert_eq!(a.rotors[2].spin_radps, 0.0);
        assert!(
            (a.achieved[2] - m.mixing_weight()).abs() < 1e-6 * m.mixing_weight(),
            "{a:?}"
        );
    }
}
