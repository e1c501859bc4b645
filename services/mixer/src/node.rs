//! The mixer's iceoryx2 wiring and loop.

use crate::allocation::Allocation;
use crate::core::MixerCore;
use anyhow::Result;
use ipc_types::{
    Actuators, Battery, Check, Esc, Imu, ServiceId, Topic, Wrench, failsafe, service_state,
};
use runtime::link::InputLink;
use runtime::{Bus, HealthReporter, ServiceArgs, StopFlag, Sub, clock};
use scenario::TimeMode;
use std::time::{Duration, Instant};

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
    out.motor_input = a.motor_input;
    out.thrust_n = a.thrust_n;
    out.demand_thrust_n = a.demand_thrust_n;
}

/// Runs the mixer until SIGINT or SIGTERM.
///
/// The fallback ladder (docs/faults.md): a fresh wrench is allocated; a late one (older
/// than the current tick of `plant/imu`, the vehicle's clock) is held while younger than
/// the link timeout; past it the link is lost and the scenario's failsafe runs (seed 003:
/// motors off; or a level descent). In lockstep the mixer waits for each tick's wrench up
/// to the run's grace (times 3), then serves the ticks on the clock; in realtime a watchdog
/// thread wakes it every 5 ms so silence is noticed.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let scenario = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Mixer.name(),
        args.waits(scenario.mode),
    )?;
    bus.arm_faults(&scenario.faults);
    let mut health = bus.health(ServiceId::Mixer)?;
    let wrench = bus.subscriber::<Wrench>(Topic::ControllerWrench)?;
    let imu = bus.subscriber::<Imu>(Topic::PlantImu)?;
    let esc = bus.subscriber_unwoken::<Esc>(Topic::PlantEsc)?;
    let battery = match scenario.vehicle.has_topic(Topic::PlantBattery) {
        true => Some(bus.subscriber_unwoken::<Battery>(Topic::PlantBattery)?),
        false => None,
    };
    let mut actuators =
        bus.publisher::<Actuators>(Topic::MixerActuators, runtime::delivery_for(scenario.mode))?;
    let _watchdog = runtime::link::watchdog(
        &args.run_id,
        ServiceId::Mixer.name(),
        Topic::ControllerWrench,
        scenario.mode,
    )?;
    let mut core = MixerCore::new(&scenario);
    // Seed 003's connection check, when the scenario asks for it. In lockstep each check
    // instant is waited for before the first tick it is due by (its check, or the null check
    // of a silent commander), so the motors are cut on the same tick in every run; only a
    // commander gone altogether (nothing past the run's grace) stops the waiting, until
    // checks come again.
    let checks = match core.checks_commander() {
        true => Some(bus.subscriber::<Check>(Topic::CommanderCheck)?),
        false => None,
    };
    let check_grace = scenario.fallbacks.grace(1);
    let mut checks_synced = true;
    let timeout_ns = core.timeout_ns();
    let mut link = InputLink::new(scenario.mode, scenario.fallbacks.grace(3));
    let mut newest_wrench: Option<u64> = None;
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        link.wait(&wrench, &imu)?;
        let mut rejected = 0;
        loop {
            // The other inputs with each wrench, not once per wakeup, and after taking it:
            // once this loop has published, the chain may fly the next tick before the next
            // wrench is taken here (this process preempted on a loaded machine), and that
            // wrench must meet the battery and ESC samples of its own tick, in lockstep as
            // in every run of it. They are all queued once the wrench is: the plant sent them
            // before the message that started the tick's chain.
            let next = wrench.try_recv_in_order(&mut newest_wrench, &mut rejected)?;
            side_inputs(
                &imu,
                battery.as_ref(),
                &esc,
                &mut core,
                &mut link,
                &mut health,
            )?;
            let Some(w) = next else {
                break;
            };
            let t_in = clock::monotonic_ns();
            let h = w.header;
            if let Some(sub) = &checks {
                let wait = scenario.mode == TimeMode::Lockstep && checks_synced;
                await_check(sub, &mut core, h.sim_time_ns, wait, check_grace, &stop)?;
                // Nothing of the instant past the grace (the commander gone): no more
                // waiting until a check comes again.
                checks_synced = core.has_check_due(h.sim_time_ns);
            }
            let (a, state) = match core.commander_lost(h.sim_time_ns) {
                Some(off) => (off, failsafe::COMMANDER_LOST),
                None => {
                    let Some(a) = core.wrench(&w, link.clock_ns) else {
                        health.counters().rejected_inputs += 1;
                        link.rejected(h.sim_time_ns);
                        continue;
                    };
                    if a.saturation & !ipc_types::saturation::LIMITS_OFF != 0 {
                        health.counters().limit_events += 1;
                    }
                    health.counters().extra += u64::from(a.qp_solves);
                    (a, failsafe::NONE)
                }
            };
            if !link.input(h.sim_time_ns) {
                // Its tick was already served from the fallback; it is held for the next.
                continue;
            }
            actuators.publish(h.sim_time_ns, h.source_sim_time_ns, |out| {
                write(out, &a, &w.force_b_n, &w.torque_b_nm, state)
            })?;
            core.sent(h.sim_time_ns, &a);
            link.served(h.sim_time_ns);
            set_link_state(&mut health, state, h.sim_time_ns)?;
            health.step(h.sim_time_ns, clock::monotonic_ns() - t_in)?;
        }
        health.counters().rejected_inputs += rejected;

        // A tick of the clock without its wrench?
        let Some((clock_ns, age)) = link.due(core.contact_ns(), timeout_ns, wrench.publishers())
        else {
            continue;
        };
        let t_in = clock::monotonic_ns();
        let (alloc, state) = match core.commander_lost(clock_ns) {
            Some(off) => (off, failsafe::COMMANDER_LOST),
            None => core.fallback(clock_ns, age),
        };
        health.counters().deadline_misses += 1;
        actuators.publish(clock_ns, clock_ns, |out| {
            write(out, &alloc, &[0.0; 3], &[0.0; 3], state)
        })?;
        core.sent(clock_ns, &alloc);
        link.served(clock_ns);
        set_link_state(&mut health, state, clock_ns)?;
        health.step(clock_ns, clock::monotonic_ns() - t_in)?;
    }
    health.finish()?;
    Ok(())
}

/// Takes the commander's checks queued; in lockstep (`wait`), first waits up to `grace` for
/// the one due by tick `t_ns`.
fn await_check(
    sub: &Sub<Check>,
    core: &mut MixerCore,
    t_ns: u64,
    wait: bool,
    grace: Duration,
    stop: &StopFlag,
) -> Result<()> {
    let since = Instant::now();
    loop {
        while let Some(c) = sub.try_recv()? {
            core.check(c.header.sim_time_ns, c.sent == 1);
        }
        if !wait || core.has_check_due(t_ns) || since.elapsed() > grace || stop.is_set() {
            return Ok(());
        }
        sub.wait(Duration::from_millis(1))?;
    }
}

/// Takes the IMU samples (the vehicle's clock), the battery measurements and the ESC
/// telemetry queued.
fn side_inputs(
    imu: &Sub<Imu>,
    battery: Option<&Sub<Battery>>,
    esc: &Sub<Esc>,
    core: &mut MixerCore,
    link: &mut InputLink,
    health: &mut HealthReporter,
) -> Result<()> {
    while let Some(m) = imu.try_recv()? {
        let t = m.header.sim_time_ns;
        link.clock(t);
        core.clock(t);
    }
    if let Some(sub) = battery {
        while let Some(m) = sub.try_recv()? {
            if !core.battery(m.voltage_v) {
                health.counters().rejected_inputs += 1;
            }
        }
    }
    while let Some(m) = esc.try_recv()? {
        if let Some(k) = core.esc(&m) {
            tracing::warn!(
                "mixer: rotor {} does not follow its commands (telemetry at t = {:.3} s): reallocating on the other three",
                k + 1,
                m.header.sim_time_ns as f64 * 1e-9
            );
        }
    }
    Ok(())
}

/// Publishes the health at once when the link state changes (DEGRADED on any fallback; the
/// launcher reads which one on `mixer/actuators`).
fn set_link_state(health: &mut HealthReporter, state: u32, sim_ns: u64) -> Result<()> {
    let s = if state == failsafe::NONE {
        service_state::RUNNING
    } else {
        service_state::DEGRADED
    };
    Ok(health.set_state_at(s, sim_ns)?)
}
