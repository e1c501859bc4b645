//! The estimator, in its first honest mode: `truth`.
//!
//! Subscribes to `plant/truth` (1 kHz) and publishes `estimator/state` (1 kHz): the x of
//! seed 000 eq. (14), the quaternion and a health word. A truth message that is not finite
//! or not a unit quaternion is rejected and counted; the last valid estimate is published
//! again for that tick, flagged `INPUT_REJECTED`, so the loop downstream keeps its pace.
//! (A later mode adds simulated sensors and filtering.)

use anyhow::Result;
use ipc_types::{EstimatedState, ServiceId, Topic, Truth, estimate_health, service_state};
use runtime::{Bus, ServiceArgs, StopFlag, clock};
use std::time::Duration;

/// Whether a truth message can be used.
pub fn valid(t: &Truth) -> bool {
    let finite = t
        .pos_g_m
        .iter()
        .chain(&t.euler_rad)
        .chain(&t.vel_g_mps)
        .chain(&t.omega_b_radps)
        .chain(&t.quat_gb)
        .all(|v| v.is_finite());
    let norm: f64 = t.quat_gb.iter().map(|v| v * v).sum::<f64>().sqrt();
    finite && (norm - 1.0).abs() < 1e-6
}

/// The estimate of a valid truth message.
pub fn estimate_from_truth(t: &Truth, out: &mut EstimatedState) {
    out.x = t.x();
    out.quat_gb = t.quat_gb;
    out.health = estimate_health::OK;
    out.mode = 0;
}

/// Runs the estimator until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let bus = Bus::new(&args.run_id, ServiceId::Estimator.name())?;
    let mut health = bus.health(ServiceId::Estimator)?;
    let truth = bus.subscriber::<Truth>(Topic::PlantTruth)?;
    let mut state =
        bus.publisher::<EstimatedState>(Topic::EstimatorState, runtime::delivery_for(sc.mode))?;
    let mut last: Option<EstimatedState> = None;
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        if !truth.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(t) = truth.try_recv()? {
            let t_in = clock::monotonic_ns();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_non_finite_and_non_unit_truth() {
        let mut t = Truth {
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..Truth::default()
        };
        assert!(valid(&t));
        t.vel_g_mps[1] = f64::NAN;
        assert!(!valid(&t));
        t.vel_g_mps[1] = 0.0;
        t.quat_gb = [0.5, 0.0, 0.0, 0.0];
        assert!(!valid(&t));
    }

    #[test]
    fn estimate_is_x_of_eq_14() {
        let t = Truth {
            pos_g_m: [1.0, 2.0, 3.0],
            euler_rad: [0.1, 0.2, 0.3],
            vel_g_mps: [4.0, 5.0, 6.0],
            omega_b_radps: [0.4, 0.5, 0.6],
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..Truth::default()
        };
        let mut e = EstimatedState::default();
        estimate_from_truth(&t, &mut e);
        assert_eq!(
            e.x,
            [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 4.0, 5.0, 6.0, 0.4, 0.5, 0.6]
        );
    }
}
