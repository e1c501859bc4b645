//! The plant's iceoryx2 wiring and loop.

use crate::core::PlantCore;
use anyhow::Result;
use ipc_types::{
    Actuators, Battery, Esc, Imu, LoadCell, Mocap, Range, RunControl, ServiceId, TICK_NS, Topic,
    Truth, run_command, service_state,
};
use runtime::{Bus, ServiceArgs, StopFlag, Sub, clock};
use scenario::TimeMode;
use std::time::Duration;

/// Waits (lockstep) for the command computed from the truth of `t_ns`. `None` on stop.
/// While it waits, the IMU (the vehicle's clock) hands its last tick to any consumer that
/// joined meanwhile (a restarted mixer), so the run goes on.
fn await_command(
    sub: &Sub<Actuators>,
    t_ns: u64,
    stop: &StopFlag,
    clock_pub: &runtime::Pub<Imu>,
) -> Result<Option<Actuators>> {
    loop {
        while let Some(a) = sub.try_recv()? {
            if a.header.source_sim_time_ns == t_ns {
                return Ok(Some(a));
            }
        }
        if stop.is_set() {
            return Ok(None);
        }
        if !sub.wait(Duration::from_millis(100))? {
            clock_pub.update_connections()?;
        }
    }
}

/// Waits for the launcher's command `command` (at `t_ns`). False on stop.
fn await_control(
    control: &Sub<RunControl>,
    command: u32,
    t_ns: u64,
    stop: &StopFlag,
) -> Result<bool> {
    loop {
        while let Some(c) = control.try_recv()? {
            if c.command == command && c.header.sim_time_ns == t_ns {
                return Ok(true);
            }
        }
        if stop.is_set() {
            return Ok(false);
        }
        control.wait(Duration::from_millis(100))?;
    }
}

/// How far behind its wall-clock schedule a realtime plant may fall and still catch up
/// (ns): 20 ticks.
pub const SLIP_NS: u64 = 20 * TICK_NS;

/// Runs the plant until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let bus = Bus::new(&args.run_id, ServiceId::Plant.name(), args.waits(sc.mode))?;
    let mut health = bus.health(ServiceId::Plant)?;
    let delivery = runtime::delivery_for(sc.mode);
    let mut truth = bus.publisher::<Truth>(Topic::PlantTruth, delivery)?;
    let mut imu = bus.publisher::<Imu>(Topic::PlantImu, delivery)?;
    let mut mocap = bus.publisher::<Mocap>(Topic::PlantMocap, delivery)?;
    let mut range = bus.publisher::<Range>(Topic::PlantRange, delivery)?;
    let mut esc = bus.publisher::<Esc>(Topic::PlantEsc, delivery)?;
    let mut battery = match sc.vehicle.has_topic(Topic::PlantBattery) {
        true => Some(bus.publisher::<Battery>(Topic::PlantBattery, delivery)?),
        false => None,
    };
    let mut load_cell = match sc.has_topic(Topic::PlantLoadCell) {
        true => Some(bus.publisher::<LoadCell>(Topic::PlantLoadCell, delivery)?),
        false => None,
    };
    let actuators = bus.subscriber::<Actuators>(Topic::MixerActuators)?;
    let control = bus.subscriber::<RunControl>(Topic::LauncherControl)?;
    health.set_state(service_state::READY)?;
    // Simulated time starts when the launcher says every consumer is connected.
    if !await_control(&control, run_command::START, 0, &stop)? {
        health.finish()?;
        return Ok(());
    }

    let end_ns = sc.time_limit_ns;
    // Lockstep: the flight's end condition judged here as the launcher judges it, so the
    // plant holds after the very tick the flight ends at and every run of the scenario
    // (and its recording) ends there too.
    let mut end = (sc.mode == TimeMode::Lockstep).then(|| sc.end_condition());
    let mut core = PlantCore::new(&sc);
    let mut t_ns = 0u64;
    // Timing runs: the same hop to the estimator over a Unix socket, for comparison. The
    // datagram goes before the estimator's trigger message on even ticks and after it on odd
    // ones, so neither transport is favoured by the order.
    let baseline = match runtime::baseline::baseline_path() {
        Some(path) => Some(runtime::baseline::BaselineSender::connect(&path)?),
        None => None,
    };
    // Where in the tick's sends the datagram goes: 0 just before the chain's trigger (the
    // IMU in mode filter, the truth in mode truth), 1 just after it; even ticks before, odd
    // ticks after.
    let trigger_is_truth = sc.estimator == scenario::EstimatorMode::Truth;
    let baseline_slot = |t_ns: u64| u8::from((t_ns / TICK_NS) % 2 == 1);
    let send_baseline = |slot: u8, t_ns: u64| {
        if let Some(b) = &baseline
            && baseline_slot(t_ns) == slot
        {
            b.send(t_ns);
        }
    };
    // Lockstep breakpoints: the ticks a kill or a stall is due at. The plant holds before
    // it publishes such a tick, when every other service is done with the tick before, so
    // the fault hits the same state in every run (the launcher says when to go on: after the
    // kill, the reaping, and a restarted successor's READY).
    let mut breakpoints: std::collections::BTreeSet<u64> = match sc.mode {
        TimeMode::Lockstep => sc
            .faults
            .iter()
            .filter_map(|f| f.breakpoint_ns(TICK_NS))
            .collect(),
        TimeMode::Realtime => Default::default(),
    };
    let mut wall_start = clock::monotonic_ns() + TICK_NS;
    health.set_state(service_state::RUNNING)?;

    while !stop.is_set() {
        if breakpoints.remove(&t_ns) {
            health.set_state_at(service_state::PAUSED, t_ns)?;
            if !await_control(&control, run_command::RESUME, t_ns, &stop)? {
                break;
            }
            health.set_state_at(service_state::RUNNING, t_ns)?;
        }
        let t_out = clock::monotonic_ns();
        // The sensors first, the IMU last of them: an estimator woken by the IMU of this
        // tick finds the tick's motion capture and range already queued.
        let out = core.outputs(t_ns);
        let (tv, ev, readings) = (out.truth, out.esc, out.readings);
        if let (Some(p), Some(b)) = (&mut battery, out.battery) {
            p.publish(t_ns, t_ns, |m| *m = b)?;
        }
        if let (Some(p), Some(c)) = (&mut load_cell, out.load_cell) {
            p.publish(t_ns, t_ns, |m| *m = c)?;
        }
        // The message that starts the chain (the IMU in mode filter, the truth in mode truth)
        // goes last, so consumers that preempt the plant (a chain above it in priority) find
        // everything else of the tick already out; the truth, the tick's own output, goes
        // first when it is not the trigger.
        if !trigger_is_truth {
            truth.publish(t_ns, t_ns, |m| *m = tv)?;
            esc.publish(t_ns, t_ns, |m| *m = ev)?;
        }
        for s in &readings.mocap {
            mocap.publish(t_ns, s.sample_ns, |m| {
                m.pos_g_m = s.pos;
                m.quat_gb = s.quat;
            })?;
        }
        if let Some(s) = readings.range {
            range.publish(t_ns, t_ns, |m| {
                m.distance_m = s.distance.unwrap_or(0.0);
                m.valid = u32::from(s.distance.is_some());
            })?;
        }
        if trigger_is_truth {
            if let Some(s) = readings.imu {
                imu.publish(t_ns, t_ns, |m| {
                    m.gyro_radps = s.gyro;
                    m.accel_mps2 = s.accel;
                })?;
            }
            esc.publish(t_ns, t_ns, |m| *m = ev)?;
        }
        send_baseline(0, t_ns);
        if trigger_is_truth {
            truth.publish(t_ns, t_ns, |m| *m = tv)?;
        } else if let Some(s) = readings.imu {
            imu.publish(t_ns, t_ns, |m| {
                m.gyro_radps = s.gyro;
                m.accel_mps2 = s.accel;
            })?;
        }
        send_baseline(1, t_ns);
        let ended = end.as_mut().is_some_and(|e| e.tick(t_ns, &tv.x()).done);
        if t_ns >= end_ns || ended {
            // The time limit (or, in lockstep, the end condition): hold the last state until
            // the launcher stops the run.
            while !stop.is_set() {
                actuators.wait(Duration::from_millis(100))?;
                while actuators.try_recv()?.is_some() {}
            }
            break;
        }
        let received = match sc.mode {
            TimeMode::Lockstep => match await_command(&actuators, t_ns, &stop, &imu)? {
                Some(a) => Some(a),
                None => break,
            },
            TimeMode::Realtime => {
                let mut deadline = wall_start + t_ns + TICK_NS;
                // Fallen further behind than SLIP_NS (this process or the machine stalled):
                // the schedule slips rather than flying the missed ticks back to back, so
                // simulated time keeps the pace of the wall clock that ground stations and
                // other hosts live on (a 2.9 s stall once put 3.9 s of simulated time
                // between two heartbeats a ground station sent 1 s apart). The slipped wall
                // time is counted (the summary's `clock_slip_s`).
                let now = clock::monotonic_ns();
                if now > deadline + SLIP_NS {
                    let slip = now - deadline;
                    wall_start += slip;
                    deadline += slip;
                    health.counters().extra += slip;
                }
                let spin_ns = sc.plant.deadline_spin_us * 1000;
                clock::sleep_until_ns(deadline.saturating_sub(spin_ns));
                while spin_ns > 0 && clock::monotonic_ns() < deadline {
                    std::hint::spin_loop();
                }
                let mut newest = None;
                while let Some(a) = actuators.try_recv()? {
                    newest = Some(a);
                }
                if newest.is_none_or(|a| a.header.source_sim_time_ns != t_ns) {
                    core.late();
                    health.counters().deadline_misses += 1;
                }
                newest
            }
        };
        let t_in = clock::monotonic_ns();
        if let Some(a) = received
            && !core.command(&a)
        {
            health.counters().rejected_inputs += 1;
        }
        if core.advance(t_ns) != 0 {
            health.counters().limit_events += 1;
        }
        t_ns += TICK_NS;
        // Cost of a tick: the integration and the publish of the next truth; in realtime
        // mode the sleep is not counted.
        let cost = match sc.mode {
            TimeMode::Lockstep => clock::monotonic_ns() - t_in,
            TimeMode::Realtime => clock::monotonic_ns() - t_in.max(t_out),
        };
        health.step(t_ns, cost)?;
    }
    health.finish()?;
    Ok(())
}
