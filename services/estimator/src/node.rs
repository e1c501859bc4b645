//! The estimator's iceoryx2 wiring and loops: drain, step the filter (or copy the truth),
//! publish, report health.

use crate::{estimate_from_truth, valid};
use anyhow::Result;
use ipc_types::{
    EstimatedState, HOPS_PER_MESSAGE, Hops, Imu, Mocap, Range, ServiceId, Topic, Truth,
    estimate_health, service_state,
};
use runtime::baseline::{BaselineReceiver, baseline_path};
use runtime::{Bus, Pub, ServiceArgs, StopFlag, clock};
use scenario::EstimatorMode;
use std::collections::VecDeque;
use std::time::Duration;

/// The plant-to-estimator hop over iceoryx2 and over the baseline socket, in timing runs
/// (`launcher timing`); a no-op otherwise. Published on `estimator/hops`.
struct HopProbe {
    out: Pub<Hops>,
    baseline: Option<BaselineReceiver>,
    iceoryx2: Vec<u32>,
}

impl HopProbe {
    fn new(bus: &Bus) -> Result<Self> {
        let baseline = match baseline_path() {
            Some(p) => Some(BaselineReceiver::bind(&p)?),
            None => None,
        };
        Ok(Self {
            out: bus.publisher::<Hops>(Topic::EstimatorHops, runtime::Delivery::BestEffort)?,
            baseline,
            iceoryx2: Vec::with_capacity(HOPS_PER_MESSAGE),
        })
    }

    /// A message of the tick `t_ns` stamped `wall_publish_ns` by the plant, just received.
    fn received(&mut self, t_ns: u64, wall_publish_ns: u64) -> Result<()> {
        let Some(b) = &self.baseline else {
            return Ok(());
        };
        let lat = clock::monotonic_ns().saturating_sub(wall_publish_ns);
        self.iceoryx2.push(u32::try_from(lat).unwrap_or(u32::MAX));
        if self.iceoryx2.len() == HOPS_PER_MESSAGE {
            let uds = b.take(HOPS_PER_MESSAGE);
            let iox = std::mem::take(&mut self.iceoryx2);
            self.out.publish(t_ns, t_ns, |m| {
                m.iceoryx2_count = iox.len() as u32;
                m.iceoryx2_ns[..iox.len()].copy_from_slice(&iox);
                m.uds_count = uds.len() as u32;
                m.uds_ns[..uds.len()].copy_from_slice(&uds);
            })?;
        }
        Ok(())
    }
}

/// Runs the estimator until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    match sc.estimator {
        EstimatorMode::Truth => run_truth(args, &sc),
        EstimatorMode::Filter => run_filter(args, &sc),
        EstimatorMode::Complementary => run_complementary(args, &sc),
    }
}

/// Mode `filter`: one estimate per IMU sample.
fn run_filter(args: &ServiceArgs, sc: &scenario::Scenario) -> Result<()> {
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Estimator.name(),
        args.waits(sc.mode),
    )?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Estimator)?;
    let imu = bus.subscriber::<Imu>(Topic::PlantImu)?;
    let mocap = bus.subscriber_unwoken::<Mocap>(Topic::PlantMocap)?;
    let range = bus.subscriber_unwoken::<Range>(Topic::PlantRange)?;
    let mut state =
        bus.publisher::<EstimatedState>(Topic::EstimatorState, runtime::delivery_for(sc.mode))?;
    let mut hops = HopProbe::new(&bus)?;
    let mut f = crate::filter::Filter::new(
        sc.filter,
        sc.sensors,
        sc.vehicle.gravity_mps2(),
        &sc.initial,
        0,
    );
    // A process that joins a running system (a restart) cannot start from the scenario's
    // initial state: it waits for a motion-capture fix and starts there, at rest, with the
    // filter's wide initial covariance. Until then it publishes nothing (the controller
    // flies on its own fallback).
    let mut joined: Option<bool> = None;
    // Samples that arrived ahead of the IMU sample being processed (realtime, behind).
    let mut mocap_due: VecDeque<Mocap> = VecDeque::new();
    let mut range_due: VecDeque<Range> = VecDeque::new();
    health.set_state(service_state::READY)?;
    while !stop.is_set() {
        if !imu.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(m) = imu.try_recv()? {
            let t_in = clock::monotonic_ns();
            let t = m.header.sim_time_ns;
            hops.received(t, m.header.wall_publish_ns)?;
            while let Some(s) = mocap.try_recv()? {
                mocap_due.push_back(s);
            }
            if *joined.get_or_insert(t > 0) {
                let fix = mocap_due.iter().rev().find(|s| {
                    s.header.sim_time_ns <= t
                        && s.pos_g_m
                            .iter()
                            .chain(s.quat_gb.iter())
                            .all(|v| v.is_finite())
                });
                let Some(fix) = fix else {
                    continue;
                };
                let e = vehicle::rotation::euler_from_quat(&vehicle::rotation::quat_from_array(
                    fix.quat_gb,
                ));
                let p = fix.pos_g_m;
                let x0 = [
                    p[0], p[1], p[2], e.x, e.y, e.z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                ];
                f = crate::filter::Filter::new(
                    sc.filter,
                    sc.sensors,
                    sc.vehicle.gravity_mps2(),
                    &x0,
                    t,
                );
                mocap_due.retain(|s| s.header.sim_time_ns > t);
                joined = Some(false);
                tracing::info!(
                    "joined the running system at t = {:.3} s from a motion-capture fix",
                    t as f64 * 1e-9
                );
            }
            f.imu(t, m.gyro_radps, m.accel_mps2);
            while let Some(s) = range.try_recv()? {
                range_due.push_back(s);
            }
            while mocap_due.front().is_some_and(|s| s.header.sim_time_ns <= t) {
                if let Some(s) = mocap_due.pop_front() {
                    f.mocap(s.header.source_sim_time_ns, s.pos_g_m, s.quat_gb);
                }
            }
            while range_due.front().is_some_and(|s| s.header.sim_time_ns <= t) {
                if let Some(s) = range_due.pop_front()
                    && s.header.sim_time_ns == t
                {
                    f.range(t, (s.valid == 1).then_some(s.distance_m));
                }
            }
            let e = f.estimate();
            state.publish(t, t, |out| {
                out.x = e.x;
                out.quat_gb = e.quat_gb;
                out.variance = e.variance;
                out.health = e.health;
                out.mode = ipc_types::estimator_mode::FILTER;
            })?;
            let c = f.counters;
            health.counters().rejected_inputs =
                c.imu_rejected + c.mocap_rejected + c.range_rejected;
            health.counters().extra = c.mocap_fused;
            let stale = estimate_health::MOCAP_STALE | estimate_health::RANGE_STALE;
            health.set_state(if e.health & stale != 0 {
                service_state::DEGRADED
            } else {
                service_state::RUNNING
            })?;
            health.step(t, clock::monotonic_ns() - t_in)?;
        }
    }
    health.finish()?;
    Ok(())
}

/// Mode `complementary`: one estimate per IMU sample, of the attitude and the altitude
/// ([`crate::complementary`]); the position and velocity across the ground are zero with an
/// unbounded variance.
fn run_complementary(args: &ServiceArgs, sc: &scenario::Scenario) -> Result<()> {
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Estimator.name(),
        args.waits(sc.mode),
    )?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Estimator)?;
    let imu = bus.subscriber::<Imu>(Topic::PlantImu)?;
    let range = bus.subscriber_unwoken::<Range>(Topic::PlantRange)?;
    let mut state =
        bus.publisher::<EstimatedState>(Topic::EstimatorState, runtime::delivery_for(sc.mode))?;
    // Every mode has the timing probe's topic (a recorder waits for each of the run's topics).
    let mut hops = HopProbe::new(&bus)?;
    let x0 = &sc.initial;
    let mut f = crate::complementary::Complementary::new(
        sc.complementary_tau_s,
        vehicle::Vector3::new(x0[3], x0[4], x0[5]),
        x0[2],
    );
    let mut last_t: Option<u64> = None;
    health.set_state(service_state::READY)?;
    while !stop.is_set() {
        if !imu.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(m) = imu.try_recv()? {
            let t_in = clock::monotonic_ns();
            let t = m.header.sim_time_ns;
            hops.received(t, m.header.wall_publish_ns)?;
            let ok = m
                .gyro_radps
                .iter()
                .chain(&m.accel_mps2)
                .all(|v| v.is_finite() && v.abs() < 1e3);
            if !ok {
                health.counters().rejected_inputs += 1;
                continue;
            }
            let dt = last_t.map_or(0.0, |l| t.saturating_sub(l) as f64 * 1e-9);
            last_t = Some(t);
            f.imu(
                &vehicle::Vector3::from(m.gyro_radps),
                &vehicle::Vector3::from(m.accel_mps2),
                dt,
            );
            while let Some(s) = range.try_recv()? {
                if s.distance_m.is_finite() {
                    f.range(s.header.sim_time_ns, (s.valid == 1).then_some(s.distance_m));
                }
            }
            let e = f.euler;
            let q = vehicle::rotation::quat_to_array(&vehicle::rotation::quat_from_euler(&e));
            state.publish(t, t, |out| {
                out.x = [
                    0.0, 0.0, f.z, e[0], e[1], e[2], 0.0, 0.0, f.vz, f.rates[0], f.rates[1],
                    f.rates[2],
                ];
                out.quat_gb = q;
                out.variance = [
                    f64::MAX,
                    f64::MAX,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    f64::MAX,
                    f64::MAX,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                ];
                out.health = estimate_health::OK;
                out.mode = ipc_types::estimator_mode::COMPLEMENTARY;
            })?;
            health.set_state(service_state::RUNNING)?;
            health.step(t, clock::monotonic_ns() - t_in)?;
        }
    }
    health.finish()?;
    Ok(())
}

/// Mode `truth`: the estimate is the truth.
fn run_truth(args: &ServiceArgs, sc: &scenario::Scenario) -> Result<()> {
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Estimator.name(),
        args.waits(sc.mode),
    )?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Estimator)?;
    let truth = bus.subscriber::<Truth>(Topic::PlantTruth)?;
    let mut state =
        bus.publisher::<EstimatedState>(Topic::EstimatorState, runtime::delivery_for(sc.mode))?;
    let mut hops = HopProbe::new(&bus)?;
    let mut last: Option<EstimatedState> = None;
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        if !truth.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(t) = truth.try_recv()? {
            let t_in = clock::monotonic_ns();
            hops.received(t.header.sim_time_ns, t.header.wall_publish_ns)?;
            let mut est = EstimatedState::default();
            if valid(&t) {
                estimate_from_truth(&t, &mut est);
                last = Some(est);
            } else {
                health.counters().rejected_inputs += 1;
                match last {
                    Some(l) => {
                        est = EstimatedState {
                            health: estimate_health::INPUT_REJECTED,
                            ..l
                        }
                    }
                    // Nothing valid has ever come: there is nothing to estimate from.
                    None => continue,
                }
            }
            let h = t.header;
            state.publish(h.sim_time_ns, h.source_sim_time_ns, |m| *m = est)?;
            health.set_state(service_state::RUNNING)?;
            health.step(h.sim_time_ns, clock::monotonic_ns() - t_in)?;
        }
    }
    health.finish()?;
    Ok(())
}
