//! Following `guidance/plan` by time, with the fallback ladder (docs/faults.md):
//! fresh plan -> the last plan, shifted by time, until its horizon runs out -> hold the last
//! commanded position, level.
//!
//! y_bar_j of a plan solved from the state at t_k holds over [t_k + j t_s, t_k + (j+1) t_s)
//! (the time base of the prediction), and only once the plan has taken effect, at its
//! `start_ns` (t_k + d).

use ipc_types::{Plan, control_mode};
use vehicle::OutputCommand;
use vehicle::Vector3;

/// The plans received, newest last.
#[derive(Debug, Default)]
pub struct PlanFollower {
    plans: Vec<Plan>,
    hold: Option<OutputCommand>,
    /// The newest sample whose plan came but was rejected: it has arrived, and the previous
    /// plan flies on, shifted.
    skipped: Option<u64>,
}

/// Whether a plan can be flown.
pub fn valid(p: &Plan) -> bool {
    let n = p.horizon as usize;
    // A plan the guidance marks `no plan` is not to be flown: the ladder goes on without it.
    p.status != ipc_types::plan_status::NO_PLAN
        && (1..=ipc_types::MAX_HORIZON).contains(&n)
        && p.sample_ns > 0
        && p.y_bar[..n]
            .iter()
            .flatten()
            .all(|v| v.is_finite() && v.abs() < 1e6)
}

impl PlanFollower {
    /// Adds a plan.
    pub fn insert(&mut self, p: Plan) {
        self.plans.push(p);
        self.plans.sort_by_key(|p| p.header.sim_time_ns);
        // Keep the newest few: older ones are never in force again.
        if self.plans.len() > 4 {
            self.plans.drain(..self.plans.len() - 4);
        }
    }

    /// Whether the plan of sample `t_k_ns` (or a later one) has arrived, valid or rejected.
    pub fn has_sample(&self, t_k_ns: u64) -> bool {
        self.plans
            .last()
            .is_some_and(|p| p.header.sim_time_ns >= t_k_ns)
            || self.skipped.is_some_and(|t| t >= t_k_ns)
    }

    /// Records that the plan of sample `t_k_ns` came and was rejected.
    pub fn skip_sample(&mut self, t_k_ns: u64) {
        self.skipped = Some(self.skipped.map_or(t_k_ns, |t| t.max(t_k_ns)));
    }

    /// The output command at `t_ns` and the mode it comes from; `None` before any plan is in
    /// force.
    pub fn command(&mut self, t_ns: u64) -> Option<(u32, OutputCommand)> {
        let p = self.plans.iter().rev().find(|p| p.start_ns <= t_ns)?;
        let j = ((t_ns - p.header.sim_time_ns) / p.sample_ns) as usize;
        let n = p.horizon as usize;
        if j < n {
            let y = p.y_bar[j];
            let cmd = OutputCommand {
                pos_g: Vector3::new(y[0], y[1], y[2]),
                euler: Vector3::new(y[3], y[4], y[5]),
            };
            self.hold = Some(OutputCommand {
                pos_g: cmd.pos_g,
                euler: Vector3::new(0.0, 0.0, y[5]),
            });
            // Fresh while its sample is the latest one due: at most two samples old.
            let mode = if j <= 1 {
                control_mode::NOMINAL
            } else {
                control_mode::STALE_PLAN
            };
            return Some((mode, cmd));
        }
        let y = p.y_bar[n - 1];
        let hold = *self.hold.get_or_insert(OutputCommand {
            pos_g: Vector3::new(y[0], y[1], y[2]),
            euler: Vector3::new(0.0, 0.0, y[5]),
        });
        Some((control_mode::HOLD, hold))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(t_k: u64, start: u64, x0: f64) -> Plan {
        let mut p = Plan {
            start_ns: start,
            sample_ns: 100_000_000,
            horizon: 3,
            ..Plan::default()
        };
        p.header.sim_time_ns = t_k;
        for j in 0..3 {
            p.y_bar[j] = [x0 + j as f64, 0.0, 1.0, 0.0, 0.1, 0.0];
        }
        p
    }

    #[test]
    fn follows_by_time_then_goes_stale_then_holds() {
        let mut f = PlanFollower::default();
        assert!(f.command(0).is_none());
        f.insert(plan(0, 0, 10.0));
        assert!(f.has_sample(0) && !f.has_sample(100_000_000));
        assert_eq!(
            f.command(50_000_000).map(|c| (c.0, c.1.pos_g[0])),
            Some((control_mode::NOMINAL, 10.0))
        );
        assert_eq!(
            f.command(150_000_000).map(|c| (c.0, c.1.pos_g[0])),
            Some((control_mode::NOMINAL, 11.0))
        );
        assert_eq!(
            f.command(250_000_000).map(|c| (c.0, c.1.pos_g[0])),
            Some((control_mode::STALE_PLAN, 12.0))
        );
        // Past the horizon: hold the last commanded position, level.
        let (mode, hold) = f.command(350_000_000).expect("held");
        assert_eq!(mode, control_mode::HOLD);
        assert_eq!(hold.pos_g[0], 12.0);
        assert_eq!(hold.euler[1], 0.0);
    }

    #[test]
    fn a_delayed_plan_takes_effect_at_its_start() {
        let mut f = PlanFollower::default();
        f.insert(plan(0, 0, 10.0));
        f.insert(plan(100_000_000, 120_000_000, 20.0));
        // Before the new plan's start the old one is in force (its j = 1).
        assert_eq!(f.command(110_000_000).map(|c| c.1.pos_g[0]), Some(11.0));
        assert_eq!(f.command(120_000_000).map(|c| c.1.pos_g[0]), Some(20.0));
    }
}
