//! The controller's iceoryx2 wiring and loop.

use crate::mission::{self, Mission};
use anyhow::Result;
use ipc_types::{EstimatedState, ServiceId, Setpoint, Topic, Wrench, control_mode, service_state};
use runtime::{Bus, ServiceArgs, StopFlag, clock};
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
            let t_in = clock::monotonic_ns();
            let h = s.header;
            let out = if valid(&s) {
                let (index, mode, y) = match mission.active(h.sim_time_ns) {
                    Some((i, y)) => (i, control_mode::NOMINAL, y),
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
