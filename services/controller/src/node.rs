//! The controller's iceoryx2 wiring and loop.

use crate::core::{ControllerCore, PlanIn};
use anyhow::Result;
use ipc_types::{
    Esc, EstimatedState, Imu, Param, Plan, Reference, ServiceId, Setpoint, Target, Topic, Wrench,
    control_mode, service_state,
};
use runtime::link::InputLink;
use runtime::{Bus, HealthReporter, ServiceArgs, StopFlag, Sub, clock};
use scenario::TimeMode;
use std::time::{Duration, Instant};

/// Runs the controller until SIGINT or SIGTERM.
///
/// Fallback ladder (docs/faults.md): plans late or gone -> the last plan shifted by time
/// -> hold the last commanded position ([`PlanFollower`]); estimates late (older than the
/// state timeout at the vehicle's clock, `plant/imu`) -> the last wrench held for the
/// timeout, then dead reckoning on the IMU from the last estimate, level, descending
/// (mode DESCENT). In lockstep the controller waits for each tick's estimate and each
/// sample's plan up to the run's grace, then serves on the clock; in realtime a watchdog
/// thread wakes it every 5 ms.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Controller.name(),
        args.waits(sc.mode),
    )?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Controller)?;
    let state = bus.subscriber::<EstimatedState>(Topic::EstimatorState)?;
    let imu = bus.subscriber::<Imu>(Topic::PlantImu)?;
    let commands = Commands {
        setpoints: bus.subscriber::<Setpoint>(Topic::CommanderSetpoint)?,
        targets: bus.subscriber_unwoken::<Target>(Topic::CommanderTarget)?,
        gains: bus.subscriber_unwoken::<Param>(Topic::CommanderParam)?,
    };
    let mut wrench =
        bus.publisher::<Wrench>(Topic::ControllerWrench, runtime::delivery_for(sc.mode))?;
    let mut reference = match sc.model.has_topic(Topic::CommanderReference) {
        true => Some(
            bus.publisher::<Reference>(Topic::CommanderReference, runtime::delivery_for(sc.mode))?,
        ),
        false => None,
    };
    let esc = match sc.model {
        scenario::VehicleConfig::QuadX(q)
            if q.control.torque_estimate == scenario::quad_x::TorqueEstimate::Esc =>
        {
            Some(bus.subscriber_unwoken::<Esc>(Topic::PlantEsc)?)
        }
        _ => None,
    };
    let plans = match sc.guidance {
        Some(_) => Some(bus.subscriber::<Plan>(Topic::GuidancePlan)?),
        None => None,
    };
    let _watchdog = runtime::link::watchdog(
        &args.run_id,
        ServiceId::Controller.name(),
        Topic::EstimatorState,
        sc.mode,
    )?;
    let (sample_ns, delay_ns) = sc
        .guidance
        .as_ref()
        .map_or((1, 0), |g| (g.sample_time_ns, g.delay_ns));
    let grace = sc.fallbacks.grace(1);
    let mut core = ControllerCore::new(&sc);
    let timeout_ns = core.timeout_ns();
    // Lockstep: plans arrive sample by sample; once one is missing past the grace, the
    // controller waits at most RESYNC_WAIT per sample until a plan of a due sample arrives
    // again.
    let mut plans_synced = true;
    let mut resync_tried: Option<u64> = None;
    let mut newest_plan: Option<u64> = None;
    let mut newest_state: Option<u64> = None;
    let mut input = InputLink::new(sc.mode, grace);
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        input.wait(&state, &imu)?;
        let mut rejected = 0;
        loop {
            // The other inputs with each estimate, not once per wakeup, and after taking it:
            // once this loop has published a wrench, the rest of the chain may fly the next
            // tick before the next estimate is taken here (this process preempted on a
            // loaded machine), and that estimate must meet the IMU and ESC samples of its own
            // tick, in lockstep as in every run of it. They are all queued once the estimate
            // is: the plant sent them before the message that started the tick's chain.
            let next = state.try_recv_in_order(&mut newest_state, &mut rejected)?;
            side_inputs(
                &commands,
                &imu,
                esc.as_ref(),
                &mut core,
                &mut input,
                &mut health,
            )?;
            let Some(s) = next else {
                break;
            };
            let h = s.header;
            if !core.estimate(&s, input.clock_ns) {
                health.counters().rejected_inputs += 1;
                input.rejected(h.sim_time_ns);
                continue;
            }
            if !input.input(h.sim_time_ns) {
                // Its tick was served from the fallback already.
                continue;
            }
            if let Some(sub) = &plans {
                // Lockstep: the plan of the latest sample due must be in before this tick.
                let due = (sc.mode == TimeMode::Lockstep && h.sim_time_ns >= delay_ns)
                    .then(|| (h.sim_time_ns - delay_ns) / sample_ns * sample_ns);
                let since = Instant::now();
                loop {
                    let mut bad = 0;
                    while let Some(p) = sub.try_recv_in_order(&mut newest_plan, &mut bad)? {
                        let t_k = p.header.sim_time_ns;
                        match core.plan(p, due) {
                            PlanIn::Accepted => {
                                if due.is_some_and(|t| t_k >= t) {
                                    plans_synced = true;
                                }
                            }
                            PlanIn::Rejected => health.counters().rejected_inputs += 1,
                            PlanIn::NoPlan => {}
                        }
                    }
                    health.counters().rejected_inputs += bad;
                    if due.is_none_or(|t| core.has_sample(t)) || stop.is_set() {
                        break;
                    }
                    if plans_synced {
                        if since.elapsed() > grace {
                            plans_synced = false;
                            health.counters().deadline_misses += 1;
                            break;
                        }
                    } else if resync_tried == due
                        || sub.publishers() == 0
                        || since.elapsed() > runtime::link::RESYNC_WAIT
                    {
                        // Out of step, each due sample still waits RESYNC_WAIT once for its
                        // plan while the guidance publishes: one back from a dropped link or
                        // a stall catches the run up at the first sample it solves in time,
                        // instead of chasing a run that no longer waits for it.
                        resync_tried = due;
                        break;
                    }
                    sub.wait(Duration::from_millis(10))?;
                }
            }
            let t_in = clock::monotonic_ns();
            let (w, commanded) = core.step(&s);
            if commanded && w.mode != control_mode::NOMINAL {
                health.counters().limit_events += 1;
            }
            wrench.publish(h.sim_time_ns, h.source_sim_time_ns, |m| *m = w)?;
            if let (Some(p), Some(r)) = (&mut reference, core.reference()) {
                p.publish(h.sim_time_ns, h.source_sim_time_ns, |m| *m = r)?;
            }
            input.served(h.sim_time_ns);
            health.set_state_at(
                if w.mode == control_mode::NOMINAL {
                    service_state::RUNNING
                } else {
                    service_state::DEGRADED
                },
                h.sim_time_ns,
            )?;
            health.step(h.sim_time_ns, clock::monotonic_ns() - t_in)?;
        }
        health.counters().rejected_inputs += rejected;

        // A tick of the clock without its estimate?
        let Some((clock_ns, age)) = input.due(core.contact_ns(), timeout_ns, state.publishers())
        else {
            continue;
        };
        let t_in = clock::monotonic_ns();
        let w = core.fallback(clock_ns, age);
        health.counters().deadline_misses += 1;
        wrench.publish(clock_ns, clock_ns, |m| *m = w)?;
        input.served(clock_ns);
        health.set_state_at(service_state::DEGRADED, clock_ns)?;
        health.step(clock_ns, clock::monotonic_ns() - t_in)?;
    }
    health.finish()?;
    Ok(())
}

/// What the commander sends: the mission's setpoints, the run-time targets, the gains set
/// in flight.
struct Commands {
    setpoints: Sub<Setpoint>,
    targets: Sub<Target>,
    gains: Sub<Param>,
}

/// Takes the commander's inputs, the IMU samples (the vehicle's clock) and the ESC telemetry
/// queued.
fn side_inputs(
    commands: &Commands,
    imu: &Sub<Imu>,
    esc: Option<&Sub<Esc>>,
    core: &mut ControllerCore,
    input: &mut InputLink,
    health: &mut HealthReporter,
) -> Result<()> {
    while let Some(s) = commands.setpoints.try_recv()? {
        if !core.setpoint(s) {
            health.counters().rejected_inputs += 1;
        }
    }
    while let Some(t) = commands.targets.try_recv()? {
        if !core.target(t) {
            health.counters().rejected_inputs += 1;
        }
    }
    while let Some(g) = commands.gains.try_recv()? {
        if !core.gain(g) {
            health.counters().rejected_inputs += 1;
        }
    }
    while let Some(m) = imu.try_recv()? {
        let t = m.header.sim_time_ns;
        input.clock(t);
        core.imu(t, m.gyro_radps, m.accel_mps2);
    }
    if let Some(sub) = esc {
        while let Some(m) = sub.try_recv()? {
            if !core.esc(&m) {
                health.counters().rejected_inputs += 1;
            }
        }
    }
    Ok(())
}
