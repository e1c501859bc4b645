//! The mixer's iceoryx2 wiring and loop.

use crate::allocation::{Allocation, Allocator};
use anyhow::Result;
use ipc_types::{Actuators, Esc, Imu, ServiceId, Topic, Wrench, failsafe, service_state};
use runtime::link::InputLink;
use runtime::{Bus, HealthReporter, ServiceArgs, StopFlag, clock};
use scenario::faults::MixerFailsafe;
use vehicle::rotor::RotorState;
use vehicle::rotor::Wrench6;

/// Largest force or torque component accepted from the controller (N, N m): far beyond what
/// any rotor set makes, small enough to keep the allocation well scaled.
const WRENCH_LIMIT: f64 = 1e5;

fn valid(w: &Wrench) -> bool {
    w.force_b_n
        .iter()
        .chain(w.torque_b_nm.iter())
        .all(|v| v.is_finite() && v.abs() < WRENCH_LIMIT)
}

fn write(out: &mut Actuators, a: &Allocation, force: &[f64; 3], torque: &[f64; 3], state: u32) {
    for k in 0..4 {
        out.spin_radps[k] = a.rotors[k].spin_radps;
        out.tilt_eps_rad[k] = a.rotors[k].eps_rad;
        out.tilt_eta_rad[k] = a.rotors[k].eta_rad;
        out.demand_spin_radps[k] = a.demand[k].spin_radps;
        out.demand_eps_rad[k] = a.demand[k].eps_rad;
        out.demand_eta_rad[k] = a.demand[k].eta_rad;
    }
    out.force_b_n.copy_from_slice(&a.achieved.as_slice()[0..3]);
    out.torque_b_nm
        .copy_from_slice(&a.achieved.as_slice()[3..6]);
    out.demand_force_b_n = *force;
    out.demand_torque_b_nm = *torque;
    out.failsafe = state;
    out.saturation = a.saturation;
    out.alloc_method = a.method;
    out.qp_solves = a.qp_solves;
}

/// Runs the mixer until SIGINT or SIGTERM.
///
/// The fallback ladder of ARCHITECTURE.md: a fresh wrench is allocated; a late one (older
/// than the current tick of `plant/imu`, the vehicle's clock) is held while younger than
/// the link timeout; past it the link is lost and the scenario's failsafe runs (seed 003:
/// motors off; or a level descent). In lockstep the mixer waits for each tick's wrench up
/// to the run's grace (times 3), then serves the ticks on the clock; in realtime a watchdog
/// thread wakes it every 5 ms so silence is noticed.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let scenario = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(&args.run_id, ServiceId::Mixer.name())?;
    bus.arm_faults(&scenario.faults);
    let mut health = bus.health(ServiceId::Mixer)?;
    let wrench = bus.subscriber::<Wrench>(Topic::ControllerWrench)?;
    let imu = bus.subscriber::<Imu>(Topic::PlantImu)?;
    let esc = bus.subscriber_unwoken::<Esc>(Topic::PlantEsc)?;
    let mut rotors = RotorWatch::new(&scenario.fallbacks);
    let mut actuators =
        bus.publisher::<Actuators>(Topic::MixerActuators, runtime::delivery_for(scenario.mode))?;
    let _watchdog = runtime::link::watchdog(
        &args.run_id,
        ServiceId::Mixer.name(),
        Topic::ControllerWrench,
        scenario.mode,
    )?;
    let p = scenario.vehicle;
    let fb = scenario.fallbacks;
    let timeout_ns = fb.link_timeout_ns();
    let grace = fb.grace(3.0);
    let mut allocator = Allocator::new(p, scenario.actuator_limits);
    let hover = Wrench6::from_column_slice(&[0.0, 0.0, p.weight_n(), 0.0, 0.0, 0.0]);
    let descend = Wrench6::from_column_slice(&[
        0.0,
        0.0,
        fb.descend_thrust_ratio * p.weight_n(),
        0.0,
        0.0,
        0.0,
    ]);
    let mut link = InputLink::new(scenario.mode, grace);
    // The newest valid wrench's tick (or the first tick this process saw: a mixer that just
    // started counts its start as the last contact), and its allocation.
    let mut contact_ns: Option<u64> = None;
    let mut last: Option<Allocation> = None;
    let mut newest_wrench: Option<u64> = None;
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        link.wait(&wrench, &imu)?;
        while let Some(m) = imu.try_recv()? {
            let t = m.header.sim_time_ns;
            link.clock(t);
            contact_ns.get_or_insert(t);
        }
        while let Some(m) = esc.try_recv()? {
            if let Some(k) = rotors.telemetry(&m, &mut allocator)
                && allocator.failed_rotor().is_none()
            {
                let measured = rotor_state(&m, k);
                eprintln!(
                    "mixer: rotor {} does not follow its commands (telemetry at t = {:.3} s): reallocating on the other three",
                    k + 1,
                    m.header.sim_time_ns as f64 * 1e-9
                );
                allocator = Allocator::with_failed_rotor(p, scenario.actuator_limits, k, measured);
            }
        }
        let mut rejected = 0;
        while let Some(w) = wrench.try_recv_in_order(&mut newest_wrench, &mut rejected)? {
            let t_in = clock::monotonic_ns();
            let h = w.header;
            // Stale: older than the link timeout at the vehicle's clock.
            if !valid(&w)
                || link
                    .clock_ns
                    .is_some_and(|c| c > h.sim_time_ns + timeout_ns)
            {
                health.counters().rejected_inputs += 1;
                link.rejected(h.sim_time_ns);
                continue;
            }
            let u = Wrench6::from_column_slice(&[
                w.force_b_n[0],
                w.force_b_n[1],
                w.force_b_n[2],
                w.torque_b_nm[0],
                w.torque_b_nm[1],
                w.torque_b_nm[2],
            ]);
            let a = allocator.allocate(&u);
            if a.saturation & !ipc_types::saturation::LIMITS_OFF != 0 {
                health.counters().limit_events += 1;
            }
            health.counters().extra += u64::from(a.qp_solves);
            contact_ns = Some(h.sim_time_ns);
            last = Some(a);
            if !link.input(h.sim_time_ns) {
                // Its tick was already served from the fallback; it is held for the next.
                continue;
            }
            actuators.publish(h.sim_time_ns, h.source_sim_time_ns, |out| {
                write(out, &a, &w.force_b_n, &w.torque_b_nm, failsafe::NONE)
            })?;
            rotors.sent(h.sim_time_ns, &a.rotors);
            link.served(h.sim_time_ns);
            set_link_state(&mut health, failsafe::NONE, h.sim_time_ns)?;
            health.step(h.sim_time_ns, clock::monotonic_ns() - t_in)?;
        }
        health.counters().rejected_inputs += rejected;

        // A tick of the clock without its wrench?
        let Some((clock_ns, age)) = link.due(contact_ns, timeout_ns, wrench.publishers()) else {
            continue;
        };
        let t_in = clock::monotonic_ns();
        let (alloc, state) = if age <= timeout_ns {
            match last {
                Some(a) => (a, failsafe::HOLD_LAST),
                None => (allocator.allocate(&hover), failsafe::HOLD_LAST),
            }
        } else {
            match fb.mixer_failsafe {
                MixerFailsafe::MotorsOff => (motors_off(), failsafe::MOTORS_OFF),
                MixerFailsafe::Descend => (allocator.allocate(&descend), failsafe::DESCEND),
            }
        };
        health.counters().deadline_misses += 1;
        actuators.publish(clock_ns, clock_ns, |out| {
            write(out, &alloc, &[0.0; 3], &[0.0; 3], state)
        })?;
        rotors.sent(clock_ns, &alloc.rotors);
        link.served(clock_ns);
        set_link_state(&mut health, state, clock_ns)?;
        health.step(clock_ns, clock::monotonic_ns() - t_in)?;
    }
    health.finish()?;
    Ok(())
}

/// Rotor fault detection: each rotor's ESC and servo telemetry (`plant/esc`, the state
/// applied over the step after a command) against the command sent for that step. A rotor
/// whose spin or tilt disagrees by more than the scenario's bounds (`[mixer]
/// rotor-fault-*`; by default 30 rad/s and 0.05 rad, above what the plant's optional spin
/// lag and tilt-rate limit give for the shipped scenarios' commands) for long enough (20
/// ticks) is taken for failed.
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
            ticks: ((f.rotor_fault_s * 1e9).round() as u64 / ipc_types::TICK_NS).max(1) as u32,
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

/// Every rotor stopped, untilted.
fn motors_off() -> Allocation {
    let off = RotorState {
        spin_radps: 0.0,
        eps_rad: 0.0,
        eta_rad: 0.0,
    };
    Allocation {
        rotors: [off; 4],
        demand: [off; 4],
        achieved: Wrench6::zeros(),
        saturation: 0,
        method: 0,
        qp_solves: 0,
    }
}

/// Publishes the health at once when the link state changes (DEGRADED on any fallback; the
/// launcher reads which one on `mixer/actuators`).
fn set_link_state(health: &mut HealthReporter, state: u32, sim_ns: u64) -> Result<()> {
    health.set_state_at(
        if state == failsafe::NONE {
            service_state::RUNNING
        } else {
            service_state::DEGRADED
        },
        sim_ns,
    )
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
        let mut alloc = Allocator::new(vehicle::VehicleParams::paper(), true);
        let cfg = scenario::faults::FallbackConfig {
            rotor_fault_spin_radps: 50.0,
            rotor_fault_s: 0.005,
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
}
