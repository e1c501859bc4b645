//! The controller's iceoryx2 wiring and loop.

use crate::mission::{self, Mission};
use crate::plan::{self, PlanFollower};
use anyhow::Result;
use ipc_types::{
    EstimatedState, Plan, ServiceId, Setpoint, Topic, Wrench, control_mode, service_state,
};
use runtime::{Bus, ServiceArgs, StopFlag, clock};
use scenario::TimeMode;
use std::time::Duration;
use vehicle::Vector3;
use vehicle::control::{OutputCommand, pd_control};

/// Largest |theta| accepted (rad): M(alpha) of eq. (16) is singular at pi/2.
const PITCH_LIMIT: f64 = 1.4;

fn valid(s: &EstimatedState) -> bool {
    s.x.iter().all(|v| v.is_finite()) && s.x[4].abs() < PITCH_LIMIT
}

/// Runs the controller until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let bus = Bus::new(&args.run_id, ServiceId::Controller.name())?;
    let mut health = bus.health(ServiceId::Controller)?;
    let state = bus.subscriber::<EstimatedState>(Topic::EstimatorState)?;
    let setpoints = bus.subscriber::<Setpoint>(Topic::CommanderSetpoint)?;
    let mut wrench =
        bus.publisher::<Wrench>(Topic::ControllerWrench, runtime::delivery_for(sc.mode))?;
    let plans = match sc.guidance {
        Some(_) => Some(bus.subscriber::<Plan>(Topic::GuidancePlan)?),
        None => None,
    };
    let (sample_ns, delay_ns) = sc.guidance.as_ref().map_or((1, 0), |g| {
        (
            (g.sample_time_s * 1e9).round() as u64,
            (g.delay_s * 1e9).round() as u64,
        )
    });
    let mut follower = PlanFollower::default();
    let mut mission = Mission::default();
    let mut hold: Option<OutputCommand> = None;
    let mut last: Option<Wrench> = None;
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        if !state.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(s) = setpoints.try_recv()? {
            if mission::valid(&s) {
                mission.insert(s);
            } else {
                health.counters().rejected_inputs += 1;
            }
        }
        while let Some(s) = state.try_recv()? {
            let h = s.header;
            if let Some(sub) = &plans {
                // Lockstep: the plan of the latest sample due must be in before this tick.
                let due = (sc.mode == TimeMode::Lockstep && h.sim_time_ns >= delay_ns)
                    .then(|| (h.sim_time_ns - delay_ns) / sample_ns * sample_ns);
                loop {
                    while let Some(p) = sub.try_recv()? {
                        if plan::valid(&p) {
                            follower.insert(p);
                        } else {
                            health.counters().rejected_inputs += 1;
                        }
                    }
                    if due.is_none_or(|t| follower.has_sample(t)) || stop.is_set() {
                        break;
                    }
                    sub.wait(Duration::from_millis(100))?;
                }
            }
            let t_in = clock::monotonic_ns();
            let out = if valid(&s) {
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
                w
            } else {
                health.counters().rejected_inputs += 1;
                match last {
                    Some(w) => w,
                    None => continue,
                }
            };
            wrench.publish(h.sim_time_ns, h.source_sim_time_ns, |m| *m = out)?;
            health.set_state(service_state::RUNNING)?;
            health.step(h.sim_time_ns, clock::monotonic_ns() - t_in)?;
        }
    }
    health.finish()?;
    Ok(())
}
