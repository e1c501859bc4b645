//! The controller's iceoryx2 wiring and loop.

use crate::dead_reckoning::DeadReckoner;
use crate::mission::{self, Mission};
use crate::plan::{self, PlanFollower};
use anyhow::Result;
use ipc_types::{
    EstimatedState, Imu, Plan, ServiceId, Setpoint, Topic, Wrench, control_mode, service_state,
};
use runtime::link::InputLink;
use runtime::{Bus, ServiceArgs, StopFlag, clock};
use scenario::TimeMode;
use std::collections::VecDeque;
use std::time::{Duration, Instant};
use vehicle::Vector3;
use vehicle::control::{OutputCommand, pd_control};

/// Largest |theta| accepted (rad): M(alpha) of eq. (16) is singular at pi/2.
const PITCH_LIMIT: f64 = 1.4;

/// Largest |position| (m), |velocity| (m/s) and |body rate| (rad/s) accepted: far outside
/// any flight, a corrupted estimate.
const STATE_LIMITS: [f64; 3] = [1e4, 1e3, 1e3];

fn valid(s: &EstimatedState) -> bool {
    let x = &s.x;
    x.iter().all(|v| v.is_finite())
        && x[4].abs() < PITCH_LIMIT
        && x[0..3].iter().all(|v| v.abs() < STATE_LIMITS[0])
        && x[6..9].iter().all(|v| v.abs() < STATE_LIMITS[1])
        && x[9..12].iter().all(|v| v.abs() < STATE_LIMITS[2])
        && s.quat_gb.iter().all(|v| v.is_finite())
}

/// What the controller keeps for its estimator fallback.
struct StateLink {
    /// The newest valid estimate.
    last: Option<EstimatedState>,
    /// IMU samples since the last estimate, for the dead reckoning.
    imu: VecDeque<(u64, [f64; 3], [f64; 3])>,
    /// The dead reckoning, once estimates have stopped.
    reckoner: Option<DeadReckoner>,
}

/// Runs the controller until SIGINT or SIGTERM.
///
/// Fallback ladder (ARCHITECTURE.md): plans late or gone -> the last plan shifted by time
/// -> hold the last commanded position ([`PlanFollower`]); estimates late (older than the
/// state timeout at the vehicle's clock, `plant/imu`) -> the last wrench held for the
/// timeout, then dead reckoning on the IMU from the last estimate, level, descending
/// (mode DESCENT). In lockstep the controller waits for each tick's estimate and each
/// sample's plan up to the run's grace, then serves on the clock; in realtime a watchdog
/// thread wakes it every 5 ms.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(&args.run_id, ServiceId::Controller.name())?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Controller)?;
    let state = bus.subscriber::<EstimatedState>(Topic::EstimatorState)?;
    let imu = bus.subscriber::<Imu>(Topic::PlantImu)?;
    let setpoints = bus.subscriber::<Setpoint>(Topic::CommanderSetpoint)?;
    let mut wrench =
        bus.publisher::<Wrench>(Topic::ControllerWrench, runtime::delivery_for(sc.mode))?;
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
    let (sample_ns, delay_ns) = sc.guidance.as_ref().map_or((1, 0), |g| {
        (
            (g.sample_time_s * 1e9).round() as u64,
            (g.delay_s * 1e9).round() as u64,
        )
    });
    let fb = sc.fallbacks;
    let timeout_ns = fb.state_timeout_ns();
    let grace = fb.grace(1.0);
    let mut follower = PlanFollower::default();
    let mut mission = Mission::default();
    let mut hold: Option<OutputCommand> = None;
    let mut last: Option<Wrench> = None;
    // Lockstep: plans arrive sample by sample; once one is missing past the grace, the
    // controller stops waiting until a plan of a due sample arrives again.
    let mut plans_synced = true;
    let mut newest_plan: Option<u64> = None;
    let mut newest_state: Option<u64> = None;
    let mut input = InputLink::new(sc.mode, grace);
    let mut link = StateLink {
        last: None,
        imu: VecDeque::new(),
        reckoner: None,
    };
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        input.wait(&state, &imu)?;
        while let Some(s) = setpoints.try_recv()? {
            if mission::valid(&s) {
                mission.insert(s);
            } else {
                health.counters().rejected_inputs += 1;
            }
        }
        while let Some(m) = imu.try_recv()? {
            let t = m.header.sim_time_ns;
            input.clock(t);
            if link.imu.len() >= 4096 {
                link.imu.pop_front();
            }
            link.imu.push_back((t, m.gyro_radps, m.accel_mps2));
        }
        let mut rejected = 0;
        while let Some(s) = state.try_recv_in_order(&mut newest_state, &mut rejected)? {
            let h = s.header;
            if !valid(&s)
                || input
                    .clock_ns
                    .is_some_and(|c| c > h.sim_time_ns + timeout_ns)
            {
                health.counters().rejected_inputs += 1;
                input.rejected(h.sim_time_ns);
                continue;
            }
            link.last = Some(s);
            link.reckoner = None;
            while link
                .imu
                .front()
                .is_some_and(|(t, _, _)| *t <= h.sim_time_ns)
            {
                link.imu.pop_front();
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
                        if plan::valid(&p) {
                            follower.insert(p);
                            if due.is_some_and(|t| p.header.sim_time_ns >= t) {
                                plans_synced = true;
                            }
                        } else {
                            health.counters().rejected_inputs += 1;
                            // The sample's plan came, spoilt: fly on the previous one.
                            if due == Some(p.header.sim_time_ns) {
                                follower.skip_sample(p.header.sim_time_ns);
                            }
                        }
                    }
                    health.counters().rejected_inputs += bad;
                    if !plans_synced || due.is_none_or(|t| follower.has_sample(t)) || stop.is_set()
                    {
                        break;
                    }
                    if since.elapsed() > grace {
                        plans_synced = false;
                        health.counters().deadline_misses += 1;
                        break;
                    }
                    sub.wait(Duration::from_millis(10))?;
                }
            }
            let t_in = clock::monotonic_ns();
            // Without guidance the follower holds no plan and yields nothing.
            let active = follower
                .command(h.sim_time_ns)
                .map(|(mode, y)| (u32::MAX, mode, y))
                .or_else(|| {
                    mission
                        .active(h.sim_time_ns)
                        .map(|(i, y)| (i, control_mode::NOMINAL, y))
                });
            if let Some((_, mode, _)) = active
                && mode != control_mode::NOMINAL
            {
                health.counters().limit_events += 1;
            }
            let (index, mode, y) = match active {
                Some(a) => a,
                None => {
                    let y = *hold.get_or_insert(OutputCommand {
                        pos_g: Vector3::new(s.x[0], s.x[1], s.x[2]),
                        euler: Vector3::new(0.0, 0.0, s.x[5]),
                    });
                    (u32::MAX, control_mode::HOLD, y)
                }
            };
            let (f, t) = pd_control(&sc.vehicle, &sc.gains, &s.x, &y);
            let w = Wrench {
                force_b_n: f.into(),
                torque_b_nm: t.into(),
                setpoint_index: index,
                mode,
                ..Wrench::default()
            };
            last = Some(w);
            wrench.publish(h.sim_time_ns, h.source_sim_time_ns, |m| *m = w)?;
            input.served(h.sim_time_ns);
            health.set_state_at(
                if mode == control_mode::NOMINAL {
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
        let contact = link.last.map(|s| s.header.sim_time_ns);
        let Some((clock_ns, age)) = input.due(contact, timeout_ns, state.publishers()) else {
            continue;
        };
        let t_in = clock::monotonic_ns();
        let w = match (age <= timeout_ns, last, link.last) {
            // Late but within the timeout: the last wrench again.
            (true, Some(w), _) => w,
            // Lost: dead reckoning from the last estimate, descending.
            (_, _, Some(s)) => {
                let r = link
                    .reckoner
                    .get_or_insert_with(|| DeadReckoner::new(&s, sc.vehicle.gravity_mps2));
                for &(t, g, a) in &link.imu {
                    if t <= clock_ns {
                        r.imu(t, g, a);
                    }
                }
                link.imu.retain(|(t, _, _)| *t > clock_ns);
                let y = r.descent(clock_ns, fb.descent_rate_mps);
                let (f, t) = pd_control(&sc.vehicle, &sc.gains, &r.x(), &y);
                Wrench {
                    force_b_n: f.into(),
                    torque_b_nm: t.into(),
                    setpoint_index: u32::MAX,
                    mode: control_mode::DESCENT,
                    ..Wrench::default()
                }
            }
            // Never had an estimate: hover thrust, level, until one comes.
            (_, _, None) => Wrench {
                force_b_n: [0.0, 0.0, sc.vehicle.weight_n()],
                setpoint_index: u32::MAX,
                mode: control_mode::HOLD,
                ..Wrench::default()
            },
        };
        health.counters().deadline_misses += 1;
        wrench.publish(clock_ns, clock_ns, |m| *m = w)?;
        input.served(clock_ns);
        health.set_state_at(service_state::DEGRADED, clock_ns)?;
        health.step(clock_ns, clock::monotonic_ns() - t_in)?;
    }
    health.finish()?;
    Ok(())
}
