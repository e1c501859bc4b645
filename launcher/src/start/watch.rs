//! What the launcher reads of a flight: the end condition, the estimation errors, the
//! guidance's plans, the rotor extremes and the supervision's events.

use super::observer::Observer;
use crate::summary::Summary;
use crate::supervise::Supervision;
use anyhow::Result;
use ipc_types::{
    Actuators, Battery, EstimatedState, Health, Plan, ServiceId, Topic, Truth, Wrench, event_kind,
    saturation,
};
use runtime::digest::Fnv;
use runtime::{Bus, Sub};
use scenario::Scenario;
use std::collections::BTreeMap;

/// Sums of squared estimation errors, matched tick by tick against the truth.
#[derive(Default)]
pub struct EstimationWatch {
    truths: std::collections::VecDeque<(u64, [f64; 12], [f64; 4])>,
    pending: std::collections::VecDeque<EstimatedState>,
    n: u64,
    pos2: f64,
    vel2: f64,
    att2: f64,
    rate2: f64,
    max_pos: f64,
    pub degraded: u64,
}

impl EstimationWatch {
    fn truth(&mut self, t: &Truth) {
        if self.truths.len() >= 4096 {
            self.truths.pop_front();
        }
        self.truths
            .push_back((t.header.sim_time_ns, t.x(), t.quat_gb));
        self.settle();
    }

    fn estimate(&mut self, e: &EstimatedState) {
        self.pending.push_back(*e);
        self.settle();
    }

    /// Compares every pending estimate whose tick's truth has arrived.
    fn settle(&mut self) {
        let Some(&(newest, _, _)) = self.truths.back() else {
            return;
        };
        while let Some(e) = self.pending.front().copied() {
            let t = e.header.sim_time_ns;
            if t > newest {
                break;
            }
            self.pending.pop_front();
            while self.truths.front().is_some_and(|(tt, _, _)| *tt < t) {
                self.truths.pop_front();
            }
            let Some(&(tt, x, q)) = self.truths.front() else {
                continue;
            };
            if tt != t {
                continue;
            }
            let d = |a: usize| (0..3).map(|i| (e.x[a + i] - x[a + i]).powi(2)).sum::<f64>();
            self.n += 1;
            self.pos2 += d(0);
            self.vel2 += d(6);
            self.rate2 += d(9);
            self.max_pos = self.max_pos.max(d(0).sqrt());
            // The angle between the two attitudes: 2 acos |<q, q_est>|.
            let dot: f64 = (0..4).map(|i| q[i] * e.quat_gb[i]).sum::<f64>().abs();
            let angle = 2.0 * dot.min(1.0).acos();
            self.att2 += angle * angle;
            if e.health != ipc_types::estimate_health::OK {
                self.degraded += 1;
            }
        }
    }

    pub fn figures(&self, mode: scenario::EstimatorMode) -> crate::summary::EstimationRms {
        let n = self.n.max(1) as f64;
        crate::summary::EstimationRms {
            mode: match mode {
                scenario::EstimatorMode::Truth => "truth",
                scenario::EstimatorMode::Filter => "filter",
                scenario::EstimatorMode::Complementary => "complementary",
            }
            .into(),
            samples: self.n,
            position_m: (self.pos2 / n).sqrt(),
            velocity_mps: (self.vel2 / n).sqrt(),
            attitude_rad: (self.att2 / n).sqrt(),
            body_rates_radps: (self.rate2 / n).sqrt(),
            max_position_m: self.max_pos,
            degraded_ticks: self.degraded,
        }
    }
}

/// What the launcher tracks of the flight.
pub struct Watch {
    pub estimation: EstimationWatch,
    /// The end condition on the truth, the plant's rule (`scenario::EndCondition`): the
    /// guidance's route (its waypoints, then the wayset), the hold, the time limit.
    pub end: scenario::EndCondition,
    pub wayset: scenario::Wayset,
    pub last_t_ns: u64,
    /// The tick whose truth ended the flight: what the others sent up to it still belongs
    /// to the flight, though it arrives after that truth (in lockstep a flight can run
    /// hundreds of ticks between two drains, the truth topic drained first).
    pub ended_at_ns: Option<u64>,
    /// The newest estimate (the commander decides on it).
    pub last_estimate: Option<ipc_types::EstimatedState>,
    pub next_seq: u64,
    pub digest: Fnv,
    pub guidance: GuidanceWatch,
    /// Largest applied and demanded rotor tilts (rad), for a vehicle that tilts its rotors.
    pub max_tilt_rad: f64,
    /// See `max_tilt_rad`.
    pub max_tilt_demand_rad: f64,
    /// The guidance's sampling, when the scenario flies with it.
    pub guidance_config: Option<scenario::GuidanceConfig>,
    pub sup: Supervision,
    pub s: Summary,
    /// The trajectory's tracking, for a trajectory-tracking vehicle.
    pub tracking: Option<super::tracking::TrackingWatch>,
    /// The step response of an attitude step, for a vehicle flown on attitude references.
    pub step: Option<super::step::StepWatch>,
}

impl Watch {
    fn truth(&mut self, t: &Truth) -> bool {
        let h = t.header;
        if h.seq != self.next_seq {
            self.s.truth_gaps += 1;
        }
        self.next_seq = h.seq + 1;
        self.s.truth_messages += 1;
        self.estimation.truth(t);
        self.sup.truth(t);
        runtime::digest::feed_truth(&mut self.digest, t);
        self.last_t_ns = h.sim_time_ns;
        fold_rotor_maxima(
            (&t.spin_radps, &t.tilt_eps_rad, &t.tilt_eta_rad),
            &mut self.s.max_spin_applied_radps,
            &mut self.max_tilt_rad,
        );
        self.s.plant_clamps = t.clamp_count;
        self.s.late_commands = t.late_commands;
        let x = t.x();
        if let Some(s) = &mut self.step {
            s.truth(h.sim_time_ns, &t.quat_gb);
        }
        if let Some(tr) = &mut self.tracking {
            tr.truth(t);
        }
        let end = self.end.tick(h.sim_time_ns, &x);
        for &(k, since) in &end.passed {
            self.waypoint_passed(h.sim_time_ns, k, since);
        }
        if end.in_wayset == Some(true) {
            let c = &self.wayset.center;
            let err =
                ((x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2) + (x[2] - c[2]).powi(2)).sqrt();
            self.s.max_position_error_after_entry_m = Some(
                self.s
                    .max_position_error_after_entry_m
                    .unwrap_or(0.0)
                    .max(err),
            );
        } else if end.in_wayset == Some(false) {
            self.s.max_position_error_after_entry_m = None;
        }
        end.done
    }

    /// Waypoint `k` of the route passed at `t_ns`, reached at `since`: its time and event.
    fn waypoint_passed(&mut self, t_ns: u64, k: usize, since: u64) {
        let c = self.end.route.waypoints()[k].wayset.center;
        self.s.waypoints.push(crate::summary::WaypointTime {
            center_position_m: [c[0], c[1], c[2]],
            reached_s: Some(since as f64 * 1e-9),
        });
        let detail = format!(
            "waypoint {} of {} at [{}, {}, {}] m reached at t = {:.3} s",
            k + 1,
            self.end.route.waypoints().len() - 1,
            c[0],
            c[1],
            c[2],
            since as f64 * 1e-9
        );
        self.sup.push(
            t_ns,
            event_kind::WAYPOINT_REACHED,
            k as u32,
            Some(ServiceId::Guidance),
            &detail,
        );
    }

    /// The waypoints the flight never reached, for the summary.
    pub fn waypoints_left(&mut self) {
        let route = self.end.route.waypoints();
        let n = route.len() - 1;
        for wp in &route[self.s.waypoints.len().min(n)..n] {
            let c = wp.wayset.center;
            self.s.waypoints.push(crate::summary::WaypointTime {
                center_position_m: [c[0], c[1], c[2]],
                reached_s: None,
            });
        }
    }

    fn plan(&mut self, p: &Plan) {
        let g = &mut self.guidance;
        g.plans += 1;
        let t_k = p.header.sim_time_ns;
        // Samples the guidance never took (it was stalled, or slower than its sampling
        // time) are deadlines missed too, counted as the guidance counts them.
        if let (Some(prev), Some(cfg)) = (g.last_sample_ns, &self.guidance_config) {
            let next = cfg.next_sample_ns(prev);
            let skipped = cfg.samples_skipped(next, t_k);
            if skipped > 0 {
                g.deadline_misses += skipped;
                let detail = format!(
                    "{skipped} samples from t = {:.3} s skipped: no solve was ready for them",
                    next as f64 * 1e-9
                );
                self.sup.push(
                    t_k,
                    ipc_types::event_kind::DEADLINE_MISSED,
                    ipc_types::plan_status::PREVIOUS_SHIFTED,
                    Some(ServiceId::Guidance),
                    &detail,
                );
            }
        }
        g.last_sample_ns = Some(t_k);
        g.solve.record_ns(i128::from(p.solve_ns));
        if p.method == 1 {
            g.prepare.record_ns(i128::from(p.prepare_ns));
            g.step.record_ns(i128::from(p.prepare_ns + p.solve_ns));
        }
        *g.qp_iterations.entry(p.qp_iterations).or_insert(0) += 1;
        *g.iterations.entry(p.iterations).or_insert(0) += 1;
        g.deadline_misses += u64::from(p.deadline_missed);
        if p.deadline_missed != 0 {
            let detail = format!(
                "solve of t = {:.3} s hit its budget after {} SQP iterations ({:.1} ms): {}",
                p.header.sim_time_ns as f64 * 1e-9,
                p.iterations,
                p.solve_ns as f64 * 1e-6,
                match p.status {
                    ipc_types::plan_status::CONVERGED => "converged",
                    ipc_types::plan_status::DEGRADED => "best acceptable iterate published",
                    ipc_types::plan_status::NO_PLAN => "no plan accepted for the no-plan timeout",
                    _ => "previous plan shifted",
                }
            );
            self.sup.push(
                p.header.sim_time_ns,
                event_kind::DEADLINE_MISSED,
                p.status,
                Some(ServiceId::Guidance),
                &detail,
            );
        }
        match p.status {
            ipc_types::plan_status::CONVERGED => {
                g.converged += 1;
                g.statuses.push('C');
            }
            ipc_types::plan_status::DEGRADED => {
                g.degraded += 1;
                g.statuses.push('D');
            }
            ipc_types::plan_status::NO_PLAN => {
                g.no_plan += 1;
                g.statuses.push('N');
            }
            _ => {
                g.previous_shifted += 1;
                g.statuses.push('P');
            }
        }
        g.max_intersample_spin = g.max_intersample_spin.max(p.intersample_spin_radps);
        let n = p.horizon as usize;
        g.max_predicted_spin = p.spin_radps[..n]
            .iter()
            .flatten()
            .fold(g.max_predicted_spin, |m, v| m.max(*v));
    }

    fn actuators(&mut self, a: &Actuators) {
        fold_rotor_maxima(
            (&a.demand_spin_radps, &a.demand_eps_rad, &a.demand_eta_rad),
            &mut self.s.max_spin_demand_radps,
            &mut self.max_tilt_demand_rad,
        );
        if a.saturation & !saturation::LIMITS_OFF != 0 {
            self.s.saturated_commands += 1;
            if let Some(tr) = &mut self.tracking {
                tr.saturated_ticks += 1;
            }
        }
    }
}

/// Folds four rotors' (spin, eps, eta) into the largest spin and the largest |tilt|.
fn fold_rotor_maxima(
    rotors: (&[f64; 4], &[f64; 4], &[f64; 4]),
    max_spin: &mut f64,
    max_tilt: &mut f64,
) {
    let (spin, eps, eta) = rotors;
    for k in 0..4 {
        *max_spin = max_spin.max(spin[k]);
        *max_tilt = max_tilt.max(eps[k].abs()).max(eta[k].abs());
    }
}

/// What the launcher gathers of `guidance/plan`.
#[derive(Default)]
pub struct GuidanceWatch {
    pub plans: u64,
    pub converged: u64,
    pub degraded: u64,
    pub previous_shifted: u64,
    pub no_plan: u64,
    pub deadline_misses: u64,
    /// Solve times, in fixed memory however long the run.
    pub solve: crate::dist::Dist,
    /// How many plans took each number of SQP iterations.
    pub iterations: std::collections::BTreeMap<u32, u64>,
    /// Real-time iterations: their preparation phases, and whole steps (preparation and
    /// feedback).
    pub prepare: crate::dist::Dist,
    pub step: crate::dist::Dist,
    /// How many plans took each number of QP (interior-point) iterations.
    pub qp_iterations: std::collections::BTreeMap<u32, u64>,
    pub max_predicted_spin: f64,
    pub max_intersample_spin: f64,
    pub statuses: String,
    /// The sampling instant of the newest plan.
    pub last_sample_ns: Option<u64>,
}

/// The launcher's subscriptions of the flight, drained on its own cadence.
pub struct Ports {
    pub plans: Option<Sub<Plan>>,
    pub truth: Sub<Truth>,
    pub estimates: Sub<EstimatedState>,
    pub wrench: Sub<Wrench>,
    pub actuators: Sub<Actuators>,
    pub battery: Option<Sub<Battery>>,
    pub health: Vec<(ServiceId, Sub<Health>)>,
}

impl Ports {
    /// Subscribes, unwoken: the launcher drains on its own cadence (SUPERVISOR_PERIOD), it
    /// is not one more process to wake on every tick. The queues hold a second of 1 kHz
    /// messages.
    pub fn new(bus: &Bus, sc: &Scenario) -> Result<Self> {
        Ok(Self {
            plans: match sc.guidance {
                Some(_) => Some(bus.subscriber_unwoken(Topic::GuidancePlan)?),
                None => None,
            },
            truth: bus.subscriber_unwoken(Topic::PlantTruth)?,
            estimates: bus.subscriber_unwoken(Topic::EstimatorState)?,
            wrench: bus.subscriber_unwoken(Topic::ControllerWrench)?,
            actuators: bus.subscriber_unwoken(Topic::MixerActuators)?,
            battery: match sc.vehicle.has_topic(Topic::PlantBattery) {
                true => Some(bus.subscriber_unwoken(Topic::PlantBattery)?),
                false => None,
            },
            health: ServiceId::ALL
                .iter()
                .map(|&s| Ok((s, bus.subscriber_unwoken::<Health>(Topic::Health(s))?)))
                .collect::<Result<_>>()?,
        })
    }
}

/// The newest health of each service.
pub type LastHealth = BTreeMap<ServiceId, Health>;

/// Drains every port into the watch; `done` turns true at the end condition (messages of
/// later ticks are then drained, not evaluated).
pub fn drain(
    ports: &Ports,
    watch: &mut Watch,
    done: &mut bool,
    last_health: &mut LastHealth,
    observer: &mut dyn Observer,
) -> Result<()> {
    while let Some(t) = ports.truth.try_recv()? {
        observer.truth(&t);
        if !*done {
            *done = watch.truth(&t);
            if *done {
                watch.ended_at_ns = Some(t.header.sim_time_ns);
            }
        }
    }
    // Whether a message of sim time `t_ns` is of the flight.
    let of_flight =
        |w: &Watch, done: bool, t_ns: u64| !done || w.ended_at_ns.is_some_and(|e| t_ns <= e);
    observer.drain()?;
    while let Some(e) = ports.estimates.try_recv()? {
        observer.drained(Topic::EstimatorState, &e.header);
        if of_flight(watch, *done, e.header.sim_time_ns) {
            watch.estimation.estimate(&e);
        }
        watch.last_estimate = Some(e);
    }
    while let Some(w) = ports.wrench.try_recv()? {
        observer.drained(Topic::ControllerWrench, &w.header);
        if of_flight(watch, *done, w.header.sim_time_ns) {
            watch.sup.wrench(&w);
        }
    }
    while let Some(a) = ports.actuators.try_recv()? {
        observer.drained(Topic::MixerActuators, &a.header);
        if a.header.source_sim_time_ns <= watch.last_t_ns {
            watch.actuators(&a);
        }
        if of_flight(watch, *done, a.header.sim_time_ns) {
            watch.sup.actuators(&a);
        }
    }
    if let Some(sub) = &ports.plans {
        while let Some(p) = sub.try_recv()? {
            // By the state it was solved from: a realtime plan is on the next sample's time
            // base.
            if of_flight(watch, *done, p.header.source_sim_time_ns) {
                watch.plan(&p);
            }
        }
    }
    if let Some(sub) = &ports.battery {
        while let Some(b) = sub.try_recv()? {
            observer.drained(Topic::PlantBattery, &b.header);
            let keep = of_flight(watch, *done, b.header.sim_time_ns);
            if keep && let Some(tr) = &mut watch.tracking {
                tr.battery(b.voltage_v);
            }
        }
    }
    for (id, sub) in &ports.health {
        while let Some(h) = sub.try_recv()? {
            if of_flight(watch, *done, h.header.sim_time_ns) {
                watch.sup.health(*id, &h);
            }
            last_health.insert(*id, h);
        }
    }
    Ok(())
}
