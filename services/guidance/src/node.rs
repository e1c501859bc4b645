//! The guidance's iceoryx2 wiring and loop.
//!
//! The budget is wall-clock time in realtime mode. In lockstep, where simulated time does not
//! pass while the guidance solves, it is charged in SQP iterations of a nominal cost
//! (`lockstep-iteration-ms`), so the same scenario gives the same plans at any machine load.
//!
//! Before the clock starts it solves the first plan from the scenario's initial state
//! ([`Guide::prepare`]; in realtime that plan is published at once, in force from t = 0). At
//! each sampling instant t_k = k t_s it takes the state estimate of t_k, moves along its
//! route ([`Guide`]: the waypoints, then the wayset), aims at the current one or at an
//! intermediate target on the way to it ([`Guide::aim`]), solves from the previous plan
//! shifted by one sample within the budget, and publishes `guidance/plan` with its solve
//! report. A solve that runs out of budget publishes its iterate marked degraded when that
//! passes its checks, otherwise the previous plan shifted; past `no-plan-timeout-s` without
//! an accepted plan, that plan is marked `no plan` (the controller does not fly it) and the
//! health says why. Every sample gets exactly one plan, so a lockstep controller that waits
//! for it never waits in vain.
//!
//! The commander's run-time targets (`commander/target`, a ground station's take-off,
//! waypoints, mission items, landing) supersede the route from their tick on, as they do
//! for the controller ([`controller::target::Targets`]): a position target is aimed at
//! where its ramp is (moving toward it at the target's speed), so the plan flies the
//! commander's moves at their speeds and its mission items in turn. While the vehicle is
//! to idle (an idle target, or the mission's idle item before any target: on the ground,
//! disarmed), the plans hold it where it is, and the controller stops the motors.

use crate::model::{ClosedLoop, State};
use crate::sqp::{Budget, Config, Iterate, Nlp, Prepared, Solution, Status};
use anyhow::{Context, Result};
use controller::target::{Command, Targets};
use ipc_types::{
    EstimatedState, Plan, ServiceId, TICK_NS, Target, Topic, health_reason, plan_status,
    service_state, target_kind,
};
use runtime::{Bus, ServiceArgs, StopFlag, clock};
use scenario::{GuidanceConfig, Scenario, TimeMode};
use std::time::Duration;

/// The NLP of a scenario.
pub fn nlp_of(sc: &Scenario, g: &GuidanceConfig) -> Nlp {
    // The prediction model of the vehicle and its flight law; a kind without one is refused
    // by the scenario's validation.
    let model = match sc.model {
        scenario::VehicleConfig::TiltQuad(tq) => {
            ClosedLoop::new(tq.params, sc.gains, g.sample_time_s(), g.substeps)
        }
        scenario::VehicleConfig::QuadX(_) | scenario::VehicleConfig::QuadPlus(_) => {
            unreachable!("validation refuses [guidance] for a kind without a prediction model")
        }
    };
    let cfg = Config {
        horizon: g.horizon,
        rho: g.rho,
        kkt_tol: g.kkt_tol,
        max_iterations: g.max_iterations,
        terminal_slack_weight: g.terminal_weight,
        spin_margin: g.spin_margin,
        exact_curvature: true,
        qp_solver: match g.qp_solver() {
            scenario::QpSolverKind::Clarabel => crate::sqp::QpSolver::Clarabel,
            scenario::QpSolverKind::Riccati => crate::sqp::QpSolver::Riccati,
        },
    };
    Nlp::new(model, cfg, sc.wayset.center, sc.wayset.half_width)
}

/// What one sample publishes.
pub struct Outcome {
    /// Why no plan has been accepted for the no-plan timeout, one of [`health_reason`]
    /// (`NONE` otherwise; the status is then [`plan_status::NO_PLAN`]).
    pub reason: u32,
    /// The plan's iterate.
    pub iterate: Iterate,
    /// One of [`plan_status`].
    pub status: u32,
    /// The solve.
    pub solution: Solution,
    /// Whether the budget was hit.
    pub deadline_missed: bool,
    /// The preparation phase of a real-time iteration (zero for the SQP).
    pub prepare_time: Duration,
}

/// Where a sample's solve starts from.
#[derive(Clone, Copy)]
pub enum Warm<'a> {
    /// Nothing: the cold start.
    Cold,
    /// The previous sample's plan, shifted by one sample.
    Previous(&'a Iterate),
    /// A plan of the same instant (solved before the start), rebased on x_0.
    Prepared(&'a Iterate),
}

/// Solves one sample from `warm`.
pub fn solve_sample(nlp: &mut Nlp, warm: Warm, x0: &State, budget: Budget) -> Outcome {
    let (start, prev) = match warm {
        Warm::Previous(p) => {
            nlp.shift_curvature();
            (nlp.shifted(p, x0), Some(p))
        }
        Warm::Prepared(p) => (nlp.rebased(p, x0), Some(p)),
        Warm::Cold => {
            nlp.reset_curvature();
            (nlp.cold_start(x0), None)
        }
    };
    let solution = nlp.solve(start.clone(), budget);
    outcome_of(nlp, solution, start, prev.is_some())
}

/// What a solve from `start` publishes: its iterate when converged, or when stopped early
/// at an iterate that passes the checks (degraded); otherwise `start` (the previous plan
/// shifted, or the cold start of a first sample).
fn outcome_of(nlp: &Nlp, solution: Solution, start: Iterate, had_prev: bool) -> Outcome {
    let deadline_missed = solution.status == Status::Deadline;
    let (iterate, status) = if solution.status == Status::Converged {
        (solution.iterate.clone(), plan_status::CONVERGED)
    } else if solution.iterations > 0 && nlp.acceptable(&solution.iterate) {
        (solution.iterate.clone(), plan_status::DEGRADED)
    } else if had_prev {
        (start, plan_status::PREVIOUS_SHIFTED)
    } else {
        // The first sample, with nothing acceptable: the cold start holds position.
        (start, plan_status::DEGRADED)
    };
    Outcome {
        iterate,
        status,
        solution,
        deadline_missed,
        reason: health_reason::NONE,
        prepare_time: Duration::ZERO,
    }
}

/// The feedback phase of a real-time iteration prepared after `prev`, from `x0`: its plan
/// when the QP was solved and the iterate passes the checks (published as converged: the
/// method's step is complete), otherwise the previous plan shifted. A lockstep budget of
/// no iteration (a starved guidance) takes no step; a realtime one is missed when the
/// feedback took longer.
pub fn rti_sample(
    nlp: &mut Nlp,
    prepared: &Prepared,
    prev: &Iterate,
    x0: &State,
    budget: Budget,
) -> Outcome {
    let solution = if budget == Budget::Iterations(0) {
        let iterate = nlp.shifted(prev, x0);
        Solution {
            status: Status::Deadline,
            iterations: 0,
            kkt: f64::NAN,
            violation: nlp.violation(&iterate),
            cost: nlp.objective(&iterate),
            solve_time: Duration::ZERO,
            qp_iterations: 0,
            iterate,
        }
    } else {
        nlp.rti_feedback(prepared, x0)
    };
    let deadline_missed = match budget {
        Budget::Iterations(0) => true,
        Budget::Wall(b) => solution.solve_time > b,
        Budget::Iterations(_) | Budget::Unlimited => false,
    };
    let (iterate, status) =
        if solution.status == Status::Iterated && nlp.acceptable(&solution.iterate) {
            (solution.iterate.clone(), plan_status::CONVERGED)
        } else {
            (nlp.shifted(prev, x0), plan_status::PREVIOUS_SHIFTED)
        };
    Outcome {
        iterate,
        status,
        solution,
        deadline_missed,
        reason: health_reason::NONE,
        prepare_time: prepared.time,
    }
}

/// The guidance of one flight without transport: the NLP, the waysets to fly in order, the
/// plan of the previous sample.
pub struct Guide {
    nlp: Nlp,
    route: scenario::RouteProgress,
    /// Whether the last sample's state was inside the last waypoint.
    at_end: bool,
    prev: Option<Iterate>,
    /// Whether `prev` was solved for the coming sample's instant ([`Guide::prepare`]).
    prepared: bool,
    /// The farthest the NLP's target is put from the vehicle (m).
    reach_m: f64,
    /// How much farther the target is put per m/s of the vehicle's speed (s).
    reach_per_speed_s: f64,
    /// The sample of the last accepted plan (or the first sample).
    accepted_ns: Option<u64>,
    no_plan_timeout_ns: u64,
    /// The time base of `prev` (its y_bar_0 holds from there).
    prev_base_ns: u64,
    sample_ns: u64,
    /// The commander's run-time targets.
    targets: Targets,
    /// Where the last position target's ramp was (a new one's ramp starts there).
    ramp: Option<nalgebra::Vector3<f64>>,
    /// The mission's idle items: (from when, idle), in time order.
    idle_items: Vec<(u64, bool)>,
    /// The box a run-time target is reached within (the scenario's wayset's).
    target_half_width: [f64; 12],
    /// How each sample is solved.
    method: scenario::MethodKind,
    /// The real-time iteration prepared for the next sample.
    next: Option<Prepared>,
}

/// Why a solve gave nothing acceptable, as a [`health_reason`].
fn cause(s: &Solution) -> u32 {
    match s.status {
        Status::Deadline | Status::MaxIterations if s.iterations == 0 => {
            health_reason::NO_PLAN_BUDGET
        }
        Status::Stalled => health_reason::NO_PLAN_STALLED,
        Status::SubproblemFailed => health_reason::NO_PLAN_SUBPROBLEM,
        // Iterations were made, and their iterate failed the acceptance checks.
        Status::Deadline | Status::MaxIterations | Status::Converged | Status::Iterated => {
            health_reason::NO_PLAN_INFEASIBLE
        }
    }
}

impl Guide {
    /// The guidance of a scenario, before its first sample.
    pub fn new(sc: &Scenario, g: &GuidanceConfig) -> Self {
        Self {
            nlp: nlp_of(sc, g),
            route: scenario::RouteProgress::new(sc.route()),
            at_end: false,
            prev: None,
            prepared: false,
            reach_m: g.reach_m,
            reach_per_speed_s: g.reach_per_speed_s,
            accepted_ns: None,
            no_plan_timeout_ns: g.no_plan_timeout_ns,
            prev_base_ns: 0,
            sample_ns: g.sample_time_ns,
            targets: Targets::default(),
            ramp: None,
            idle_items: sc.mission.iter().map(|m| (m.t_ns, m.idle)).collect(),
            target_half_width: sc.wayset.half_width,
            method: g.method,
            next: None,
        }
    }

    /// The preparation phase of the next sample's real-time iteration (`method = "rti"`),
    /// between samples: the last plan shifted and linearised. Nothing for the SQP, or before
    /// the first sample (which the plan solved before the start serves).
    pub fn prepare_next(&mut self) {
        if self.method != scenario::MethodKind::Rti || self.prepared {
            return;
        }
        if let Some(prev) = &self.prev {
            self.next = Some(self.nlp.rti_prepare(prev));
        }
    }

    /// A run-time target of the commander; false when it is refused (as the controller
    /// refuses it).
    pub fn target_received(&mut self, t: Target) -> bool {
        self.targets.insert(t)
    }

    /// Whether the vehicle idles at `t_ns` (motors stopped: an idle target in force, or the
    /// mission's idle item before any target), so no plan is flown.
    pub fn idles(&self, t_ns: u64) -> bool {
        match self.targets.due(t_ns) {
            Some(t) => t.kind != target_kind::POSITION,
            None => self
                .idle_items
                .iter()
                .rev()
                .find(|(from, _)| *from <= t_ns)
                .is_some_and(|(_, idle)| *idle),
        }
    }

    /// The wayset a run-time target or the mission's idle gives at `t_ns` from `x`: the
    /// target's ramp point (level, at its heading) for a position target, where the vehicle
    /// is for an idle one or the mission's idle item; `None` when the route is flown.
    fn commanded(&mut self, t_ns: u64, x: &State) -> Option<[f64; 12]> {
        let here = nalgebra::Vector3::new(x[0], x[1], x[2]);
        let mut c = [0.0; 12];
        c[..3].copy_from_slice(here.as_slice());
        c[5] = x[5];
        match self.targets.command(t_ns, self.ramp.unwrap_or(here)) {
            Some((_, Command::Position(y))) => {
                self.ramp = Some(y.pos_g);
                c[..3].copy_from_slice(y.pos_g.as_slice());
                c[3..6].copy_from_slice(y.euler.as_slice());
                Some(c)
            }
            Some(_) => {
                self.ramp = None;
                Some(c)
            }
            None => self.idles(t_ns).then_some(c),
        }
    }

    /// The NLP (its target is the current waypoint).
    pub fn nlp(&self) -> &Nlp {
        &self.nlp
    }

    /// The index of the waypoint flown to.
    pub fn target(&self) -> usize {
        self.route.index()
    }

    /// Whether the last waypoint has been reached.
    pub fn finished(&self) -> bool {
        self.at_end
    }

    /// Moves on along the route from state `x` at `t_ns` ([`scenario::RouteProgress`]).
    fn advance(&mut self, t_ns: u64, x: &State) {
        let x: [f64; 12] = (*x).into();
        self.route.advance(t_ns, &x);
        self.at_end = self.route.at_last() && self.route.current().reached(&x);
    }

    /// The wayset the NLP aims at from `x`: the current waypoint when its centre is within
    /// reach of the position, otherwise the same box moved toward the position until it is
    /// (an intermediate target on the straight line, which moves with the vehicle). The
    /// reach grows with the speed: `reach-m` + `reach-per-speed-s` |v|, so a vehicle at rest
    /// gets a target its horizon nearly reaches (a well-conditioned first solve) and a
    /// moving one a target far enough ahead to keep its speed.
    pub fn aim(&self, x: &State) -> ([f64; 12], [f64; 12]) {
        let w = &self.route.current().wayset;
        self.aim_at(w.center, w.half_width, x)
    }

    /// [`Guide::aim`] at the wayset of `center` and `half_width`.
    fn aim_at(
        &self,
        center: [f64; 12],
        half_width: [f64; 12],
        x: &State,
    ) -> ([f64; 12], [f64; 12]) {
        let mut c = center;
        let d: [f64; 3] = std::array::from_fn(|k| c[k] - x[k]);
        let dist = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        let speed = (x[6] * x[6] + x[7] * x[7] + x[8] * x[8]).sqrt();
        let reach = self.reach_m + self.reach_per_speed_s * speed;
        if dist > reach {
            for k in 0..3 {
                c[k] = x[k] + d[k] * reach / dist;
            }
        }
        (c, half_width)
    }

    /// The plan of the first sample solved before the start, from the scenario's initial
    /// state, without a budget (no time passes yet): the first sample then starts from it
    /// (rebased on the state it gets) and needs a few iterations at most, so a start in
    /// motion or far from the wayset has its first plan within its budget.
    pub fn prepare(&mut self, x0: &State) -> Outcome {
        let o = self.solve(0, x0, Budget::Unlimited);
        self.prev = Some(o.iterate.clone());
        self.prev_base_ns = 0;
        self.prepared = true;
        o
    }

    /// The command the last plan gives at `t_ns` (what the controller flies then, once
    /// that plan is in force), or `None` before it or past its horizon.
    pub fn command_at(&self, t_ns: u64) -> Option<crate::model::Command> {
        let prev = self.prev.as_ref()?;
        let j = (t_ns.checked_sub(self.prev_base_ns)? / self.sample_ns) as usize;
        (j < self.nlp.layout.n).then(|| self.nlp.plan_command(prev, j))
    }

    fn solve(&mut self, t_ns: u64, x0: &State, budget: Budget) -> Outcome {
        let leg = self.route.index();
        self.advance(t_ns, x0);
        // The route moved on to its next waypoint: the terminal set jumps (a quarter turn
        // of heading, say), farther than one Newton step from the last plan can follow.
        let jumped = self.route.index() != leg;
        let (c, hw) = match self.commanded(t_ns, x0) {
            Some(c) => self.aim_at(c, self.target_half_width, x0),
            None => self.aim(x0),
        };
        if c != self.nlp.center() || hw != self.nlp.half_width() {
            self.nlp.retarget(&c, &hw);
        }
        if let (scenario::MethodKind::Rti, Some(p), false) =
            (self.method, &self.prev, self.prepared)
        {
            let prepared = match self.next.take() {
                Some(n) => n,
                None => self.nlp.rti_prepare(p),
            };
            if !jumped {
                return rti_sample(&mut self.nlp, &prepared, p, x0, budget);
            }
            // At a jump the sample is the SQP's, within the budget, from the prepared
            // point (the curvature is shifted already).
            let start = self.nlp.shifted(p, x0);
            let solution = self.nlp.solve(start.clone(), budget);
            let mut o = outcome_of(&self.nlp, solution, start, true);
            o.prepare_time = prepared.time;
            return o;
        }
        let warm = match (&self.prev, self.prepared) {
            (None, _) => Warm::Cold,
            (Some(p), false) => Warm::Previous(p),
            (Some(p), true) => Warm::Prepared(p),
        };
        solve_sample(&mut self.nlp, warm, x0, budget)
    }

    /// The plan of the sample at `t_ns` from state `x0`.
    pub fn sample(&mut self, t_ns: u64, x0: &State, budget: Budget) -> Outcome {
        let mut o = self.solve(t_ns, x0, budget);
        self.prev = Some(o.iterate.clone());
        self.prev_base_ns = t_ns;
        self.prepared = false;
        let since = *self.accepted_ns.get_or_insert(t_ns);
        if o.status == plan_status::PREVIOUS_SHIFTED {
            if t_ns - since >= self.no_plan_timeout_ns {
                o.status = plan_status::NO_PLAN;
                o.reason = cause(&o.solution);
            }
        } else {
            self.accepted_ns = Some(t_ns);
        }
        o
    }
}

/// Writes a plan message.
pub fn write_plan(
    nlp: &Nlp,
    o: &Outcome,
    target: usize,
    (start_ns, sample_ns): (u64, u64),
    m: &mut Plan,
) {
    let n = nlp.layout.n;
    m.start_ns = start_ns;
    m.sample_ns = sample_ns;
    m.solve_ns = o.solution.solve_time.as_nanos() as u64;
    m.cost = nlp.objective(&o.iterate);
    m.kkt = o.solution.kkt;
    m.violation = nlp.violation(&o.iterate);
    m.intersample_spin_radps = nlp.intersample_peak_spin(&o.iterate);
    m.horizon = n as u32;
    m.status = o.status;
    m.iterations = o.solution.iterations as u32;
    m.prepare_ns = o.prepare_time.as_nanos() as u64;
    m.qp_iterations = o.solution.qp_iterations as u32;
    m.method = u32::from(o.prepare_time > Duration::ZERO);
    m.deadline_missed = u32::from(o.deadline_missed);
    m.target = target as u32;
    m.reason = o.reason;
    for j in 0..n {
        m.y_bar[j].copy_from_slice(nlp.plan_command(&o.iterate, j).as_slice());
        m.x_pred[j].copy_from_slice(nlp.plan_state(&o.iterate, j + 1).as_slice());
        for (r, rs) in nlp.plan_rotors(&o.iterate, j).iter().enumerate() {
            m.spin_radps[j][r] = rs.spin_radps;
            m.eps_rad[j][r] = rs.eps_rad;
            m.eta_rad[j][r] = rs.eta_rad;
        }
    }
}

/// Runs the guidance until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    run_until(args, &StopFlag::install()?, None)
}

/// Runs the guidance until `stop` is set, waiting as `waits` says (default: as the mode
/// says; a stop set from inside the process, with no signal to end a blocking wait, needs
/// [`runtime::WaitMode::BlockTimed`]).
pub fn run_until(
    args: &ServiceArgs,
    stop: &StopFlag,
    waits: Option<runtime::WaitMode>,
) -> Result<()> {
    let sc = args.load_scenario()?;
    let g = sc
        .guidance
        .clone()
        .context("the scenario has no [guidance] table")?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Guidance.name(),
        waits.unwrap_or(args.waits(sc.mode)),
    )?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Guidance)?;
    let state = bus.subscriber::<EstimatedState>(Topic::EstimatorState)?;
    let targets = bus.subscriber_unwoken::<Target>(Topic::CommanderTarget)?;
    let mut plan = bus.publisher::<Plan>(Topic::GuidancePlan, runtime::delivery_for(sc.mode))?;
    let mut guide = Guide::new(&sc, &g);
    let sample_ns = g.sample_time_ns;
    let delay_ns = g.delay_ns;
    let mut next_ns = 0u64;
    // The newest state accepted.
    let mut good_ns: Option<u64> = None;
    // The first plan, solved from the scenario's initial state before the clock starts. In
    // realtime it is published now, in force from t = 0, so the controller flies a plan
    // from the first tick instead of its hold (which, for a start in motion, demands more
    // than the rotors give); in lockstep, where the first sample waits for its solve, it is
    // only the warm start of that solve.
    // A successor (a restart mid-flight) starts cold from the state it gets.
    if !args.successor {
        let first = guide.prepare(&State::from_column_slice(&sc.initial));
        if sc.mode == TimeMode::Realtime {
            plan.publish(0, 0, |m| {
                write_plan(guide.nlp(), &first, guide.target(), (0, sample_ns), m)
            })?;
        }
    }
    health.set_state(service_state::READY)?;

    while !stop.is_set() {
        // Until the first state, often: a controller that subscribes after the first plan
        // was published gets it (the topic's history) on the next connection update.
        let wait = if good_ns.is_none() { 10 } else { 100 };
        let woken = state.wait(Duration::from_millis(wait))?;
        // A controller that joined since (a restarted one) gets the plans kept for it now,
        // not with the next sample's plan.
        plan.update_connections()?;
        if !woken {
            continue;
        }
        // The newest state at or after the next sampling instant.
        let mut sample: Option<EstimatedState> = None;
        while let Some(s) = state.try_recv()? {
            if !s.x.iter().all(|v| v.is_finite() && v.abs() < 1e4) {
                health.counters().rejected_inputs += 1;
                let t = s.header.sim_time_ns;
                if t.saturating_sub(*good_ns.get_or_insert(t)) >= g.no_plan_timeout_ns {
                    health.set_reason_at(health_reason::REJECTED_STATE, t)?;
                }
                continue;
            }
            good_ns = Some(s.header.sim_time_ns);
            if s.header.sim_time_ns >= next_ns {
                sample = Some(s);
                if sc.mode == TimeMode::Lockstep {
                    break;
                }
            }
        }
        let Some(s) = sample else { continue };
        // The run-time targets sent since: in lockstep each is published before the tick
        // it takes effect at, so before the estimate of any sample it is due at.
        while let Some(t) = targets.try_recv()? {
            if !guide.target_received(t) {
                health.counters().rejected_inputs += 1;
            }
        }
        let t_k = s.header.sim_time_ns;
        // Realtime and behind: the instants in between had no plan.
        health.counters().deadline_misses += g.samples_skipped(next_ns, t_k);
        let t_in = clock::monotonic_ns();
        let x0 = State::from_column_slice(&s.x);
        let budget_ms = g.budget_at(t_k);
        let budget = match sc.mode {
            TimeMode::Realtime => Budget::Wall(Duration::from_secs_f64(budget_ms * 1e-3)),
            // Charged in iterations of the nominal cost, so the run stays deterministic.
            TimeMode::Lockstep => {
                Budget::Iterations((budget_ms / g.lockstep_iteration_ms).floor() as usize)
            }
        };
        // In realtime the solve takes time the vehicle flies on: the plan is solved from the
        // state one sample ahead, predicted under the command in force until then (the last
        // plan's), on that sample's time base, and takes effect there (or when it arrives,
        // if later). So its y_bar_0 meets the state it was planned from, however long the
        // solve took (delay compensation; in lockstep the plan takes effect at t_k + d).
        // An idle vehicle flies no plan: its state one sample ahead is the one it has.
        let (t_plan, x_plan) = match (sc.mode, guide.command_at(t_k)) {
            (TimeMode::Realtime, _) if guide.idles(t_k) => (t_k + sample_ns, x0),
            (TimeMode::Realtime, Some(y)) => (t_k + sample_ns, guide.nlp().model.step(&x0, &y)),
            _ => (t_k, x0),
        };
        let outcome = guide.sample(t_plan, &x_plan, budget);
        let start_ns = match sc.mode {
            TimeMode::Lockstep => t_k + delay_ns,
            TimeMode::Realtime => t_plan.max(
                t_k + (outcome.solution.solve_time.as_nanos() as u64).div_ceil(TICK_NS) * TICK_NS,
            ),
        };
        plan.publish(t_plan, s.header.source_sim_time_ns, |m| {
            write_plan(
                guide.nlp(),
                &outcome,
                guide.target(),
                (start_ns, sample_ns),
                m,
            )
        })?;
        if outcome.deadline_missed {
            health.counters().deadline_misses += 1;
        }
        if outcome.status != plan_status::CONVERGED {
            health.counters().limit_events += 1;
        }
        health.counters().extra += outcome.solution.iterations as u64;
        // The next sample is due on the instant after this plan's. In realtime that is one
        // sample after the plan's own instant: a state taken late (off the grid, after a
        // stall) starts a plan one sample on from it, and the sample after that must come
        // from a state the plan covers, or it would be planned unpredicted, before this one.
        next_ns = match sc.mode {
            TimeMode::Lockstep => g.next_sample_ns(t_k),
            TimeMode::Realtime => t_plan.max(g.next_sample_ns(t_k)),
        };
        health.set_state_at(
            if outcome.status == plan_status::CONVERGED {
                service_state::RUNNING
            } else {
                service_state::DEGRADED
            },
            t_k,
        )?;
        health.set_reason_at(outcome.reason, t_k)?;
        health.step(t_k, clock::monotonic_ns() - t_in)?;
        // A real-time iteration's preparation, before the next state arrives.
        guide.prepare_next();
    }
    health.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sqp::tests::{paper_nlp, x0};

    /// The run-time targets as the guidance aims at them (mavlink-guided): the mission's
    /// idle item, then an idle target, hold the vehicle where it is; a position target is
    /// aimed at its ramp, from where the vehicle was toward the target at the target's
    /// speed, level at its heading, in the scenario's wayset box.
    #[test]
    fn run_time_targets_are_aimed_at_their_ramps_and_idle_holds_where_it_is() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let sc = Scenario::load(&dir.join("mavlink-guided.toml")).expect("the scenario");
        let mut guide = Guide::new(&sc, sc.guidance.as_ref().expect("[guidance]"));
        let mut x = State::zeros();
        x[0] = 0.3;
        x[5] = 0.2;
        let here = |x: &State| {
            let mut c = [0.0; 12];
            c[0] = x[0];
            c[5] = x[5];
            c
        };
        assert!(guide.idles(0));
        assert_eq!(guide.commanded(0, &x), Some(here(&x)));
        let second = 1_000_000_000;
        let target = |seq: u32, kind: u32, from: u64| Target {
            seq,
            kind,
            valid_from_ns: from,
            pos_g_m: [0.3, 0.0, 1.0],
            yaw_rad: 0.2,
            speed_mps: 0.5,
            ..Target::default()
        };
        assert!(guide.target_received(target(1, target_kind::IDLE, second)));
        assert!(!guide.target_received(Target {
            seq: 0,
            ..target(9, target_kind::POSITION, 0)
        }));
        assert!(guide.idles(second));
        assert_eq!(guide.commanded(second, &x), Some(here(&x)));
        assert!(guide.target_received(target(2, target_kind::POSITION, 2 * second)));
        assert!(!guide.idles(2 * second));
        // First seen 0.4 s into the climb at 0.5 m/s: 0.2 m above where the vehicle is
        // then (the ramp starts there).
        let mut moved = x;
        moved[2] = 0.05;
        let c = guide
            .commanded(2 * second + 400_000_000, &moved)
            .expect("aimed");
        let want = [0.3, 0.0, 0.25, 0.0, 0.0, 0.2];
        for k in 0..6 {
            assert!((c[k] - want[k]).abs() < 1e-12, "{k}: {c:?}");
        }
        assert!(c[6..].iter().all(|v| *v == 0.0), "at rest: {c:?}");
        let (_, hw) = guide.aim_at(c, guide.target_half_width, &moved);
        assert_eq!(hw, sc.wayset.half_width);
        // The whole way up, then held there.
        let c = guide.commanded(5 * second, &moved).expect("aimed");
        assert!((c[2] - 1.0).abs() < 1e-12, "{c:?}");
    }

    /// A solve stopped by its budget after an iteration publishes that iterate (DEGRADED)
    /// when it passes the checks, the previous plan shifted when it does not, and never
    /// calls itself converged; with no iteration at all it is the previous plan shifted.
    #[test]
    fn a_solve_stopped_by_its_budget_is_degraded_or_the_shifted_plan() {
        let mut nlp = paper_nlp();
        let first = nlp.cold_start(&x0());
        let first = nlp.solve(first, Budget::Iterations(100));
        assert_eq!(first.status, Status::Converged);
        let prev = first.iterate;
        let x1 = nlp.model.step(&x0(), &nlp.plan_command(&prev, 0));
        let none = solve_sample(&mut nlp, Warm::Previous(&prev), &x1, Budget::Iterations(0));
        assert!(none.deadline_missed);
        assert_eq!(none.status, plan_status::PREVIOUS_SHIFTED);
        assert_eq!(none.iterate.w, nlp.shifted(&prev, &x1).w);
        // Every iteration count short of convergence is a missed deadline, published as
        // its iterate when that passes the checks; some count short of it does.
        let mut degraded = 0;
        for n in 1..=20 {
            let o = solve_sample(&mut nlp, Warm::Previous(&prev), &x1, Budget::Iterations(n));
            if o.solution.status == Status::Converged {
                assert_eq!(o.status, plan_status::CONVERGED);
                assert!(!o.deadline_missed);
                break;
            }
            assert!(o.deadline_missed, "{n}");
            assert_eq!(o.solution.iterations, n);
            if nlp.acceptable(&o.solution.iterate) {
                assert_eq!(o.status, plan_status::DEGRADED, "{n}");
                assert_eq!(o.iterate.w, o.solution.iterate.w);
                degraded += 1;
            } else {
                assert_eq!(o.status, plan_status::PREVIOUS_SHIFTED, "{n}");
                assert_eq!(o.iterate.w, nlp.shifted(&prev, &x1).w);
            }
        }
        assert!(
            degraded > 0,
            "no iterate short of convergence was acceptable"
        );
    }
}
