//! The mixer's iceoryx2 wiring and loop.

use crate::allocation::{Allocation, Allocator};
use anyhow::Result;
use ipc_types::{Actuators, ServiceId, Topic, Wrench, service_state};
use runtime::{Bus, ServiceArgs, StopFlag, clock};
use std::time::Duration;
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

fn write(out: &mut Actuators, a: &Allocation, w: &Wrench) {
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
    out.demand_force_b_n = w.force_b_n;
    out.demand_torque_b_nm = w.torque_b_nm;
    out.saturation = a.saturation;
    out.alloc_method = a.method;
    out.qp_solves = a.qp_solves;
}

/// Runs the mixer until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let scenario = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let bus = Bus::new(&args.run_id, ServiceId::Mixer.name())?;
    let mut health = bus.health(ServiceId::Mixer)?;
    let wrench = bus.subscriber::<Wrench>(Topic::ControllerWrench)?;
    let mut actuators =
        bus.publisher::<Actuators>(Topic::MixerActuators, runtime::delivery_for(scenario.mode))?;
    let mut allocator = Allocator::new(scenario.vehicle, scenario.actuator_limits);
    let mut last: Option<Allocation> = None;
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        if !wrench.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(w) = wrench.try_recv()? {
            let t_in = clock::monotonic_ns();
            let h = w.header;
            let alloc = if valid(&w) {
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
                last = Some(a);
                a
            } else {
                health.counters().rejected_inputs += 1;
                match last {
                    Some(a) => a,
                    // Nothing valid yet: hold the allocator's initial state (hover).
                    None => allocator.allocate(&Wrench6::zeros()),
                }
            };
            actuators.publish(h.sim_time_ns, h.source_sim_time_ns, |out| {
                write(out, &alloc, &w)
            })?;
            health.set_state(service_state::RUNNING)?;
            health.step(h.sim_time_ns, clock::monotonic_ns() - t_in)?;
        }
    }
    health.finish()?;
    Ok(())
}
