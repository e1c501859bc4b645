//! The flight: the supervision state of a run while simulated time goes on, from START to
//! the end condition, a failure or an interrupt.

use super::observer::Observer;
use super::setup::Run;
use super::watch::drain;
use crate::supervise::FaultPlayer;
use anyhow::Result;
use ipc_types::{ServiceId, event_kind, run_command, service_state};
use runtime::clock;
use scenario::Scenario;
use scenario::faults::FaultKind;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// How long a lockstep flight's end waits for its end tick's estimate (wall time).
const END_ESTIMATE_WAIT: Duration = Duration::from_millis(500);

/// How often the launcher drains its queues and checks its children while a run flies.
const SUPERVISOR_PERIOD: Duration = Duration::from_millis(2);

/// What the launcher keeps to supervise a flight: the faults it plays, the processes gone
/// or restarted, the lockstep breakpoints, the failures.
pub struct Flight<'a> {
    sc: &'a Scenario,
    stall_timeout_s: f64,
    /// The kills and stalls the launcher plays, and the logs of the others.
    pub player: FaultPlayer,
    /// Flight processes that exited and were not restarted (killed by a fault): the run
    /// goes on without them, on the others' fallbacks.
    pub gone: Vec<ServiceId>,
    restarts: BTreeMap<ServiceId, u32>,
    /// A restarted controller's pid: it gets the mission once it is READY (its subscriber
    /// exists then; the setpoints keep no history).
    mission_for: Option<u32>,
    /// Lockstep breakpoints (the plant PAUSED before the tick a kill or stall is due at):
    /// the one resumed last; the processes killed and not yet reaped; the successors not yet
    /// READY. The plant goes on once both lists are empty.
    resumed_ns: Option<u64>,
    unreaped: Vec<ServiceId>,
    unready: Vec<(ServiceId, u32)>,
    recorder_gone: bool,
    /// The instant of the commander's next connection check.
    next_check_ns: u64,
    last_progress: (Instant, u64),
    /// Why the run failed (a process died or stalled, an interrupt).
    pub failures: Vec<String>,
    /// Wall clock at START and at the end of the flight (ns).
    pub wall_ns: (u64, u64),
}

impl<'a> Flight<'a> {
    /// Before START.
    pub fn new(sc: &'a Scenario, stall_timeout_s: f64) -> Self {
        Self {
            sc,
            stall_timeout_s,
            player: FaultPlayer::new(&sc.faults),
            gone: Vec::new(),
            restarts: BTreeMap::new(),
            mission_for: None,
            resumed_ns: None,
            unreaped: Vec::new(),
            unready: Vec::new(),
            recorder_gone: false,
            next_check_ns: 0,
            last_progress: (Instant::now(), 0),
            failures: Vec::new(),
            wall_ns: (0, 0),
        }
    }

    /// Starts simulated time and supervises until the flight ends.
    pub fn fly(&mut self, run: &mut Run, observer: &mut dyn Observer) -> Result<()> {
        self.wall_ns.0 = clock::monotonic_ns();
        run.control
            .publish(0, 0, |c| c.command = run_command::START)?;
        self.last_progress = (Instant::now(), 0);
        let mut done = false;
        while !done {
            run.ports.truth.wait(SUPERVISOR_PERIOD)?;
            drain(
                &run.ports,
                &mut run.watch,
                &mut done,
                &mut run.last_health,
                &mut *observer,
            )?;
            if !self.step(run)? {
                break;
            }
        }
        // Lockstep: the end tick's estimate is of the flight, and it comes after the tick's
        // truth, which ended it: wait for it (a short while: an estimator a fault killed
        // sends none), or the estimation figures would count it in one run and not in the
        // next (a campaign's table differed so, the flight the same to the bit).
        if let (scenario::TimeMode::Lockstep, Some(end)) = (self.sc.mode, run.watch.ended_at_ns) {
            let t0 = Instant::now();
            while run
                .watch
                .last_estimate
                .is_none_or(|e| e.header.sim_time_ns < end)
                && t0.elapsed() < END_ESTIMATE_WAIT
            {
                std::thread::sleep(Duration::from_micros(200));
                drain(
                    &run.ports,
                    &mut run.watch,
                    &mut done,
                    &mut run.last_health,
                    &mut *observer,
                )?;
            }
        }
        self.player.resume_all(&run.procs);
        // What is still queued of the flight, then nothing more: the drains while the
        // processes stop ignore what comes (its events would miss the recording).
        drain(
            &run.ports,
            &mut run.watch,
            &mut done,
            &mut run.last_health,
            observer,
        )?;
        run.watch.ended_at_ns = None;
        self.wall_ns.1 = clock::monotonic_ns();
        Ok(())
    }

    /// The commander's connection checks (seed 003's GUI): one for each check instant the
    /// flight has reached, unless a `commander-silence` holds then (in lockstep a null
    /// check says so, [`ipc_types::Check::sent`]). In lockstep each goes out one check
    /// period ahead of its instant (its stamp and content are the same), so the mixer, which
    /// waits for it, does not wait for the launcher to wake.
    fn send_checks(&mut self, run: &mut Run) -> Result<()> {
        let lead = match self.sc.mode {
            scenario::TimeMode::Lockstep => ipc_types::CHECK_PERIOD_NS,
            scenario::TimeMode::Realtime => 0,
        };
        while self.next_check_ns <= run.watch.last_t_ns + lead {
            let t = self.next_check_ns;
            let silent = self
                .sc
                .faults
                .iter()
                .any(|f| f.kind == FaultKind::CommanderSilence && f.active(t));
            // With a source in command, its link keeps the check alive (seed 003's check
            // is the ground station's).
            let silent = silent || !run.commander.checks_alive(t);
            if !silent || self.sc.mode == scenario::TimeMode::Lockstep {
                let count = run.check.sent();
                run.check.publish(t, t, |c| {
                    c.count = count;
                    c.sent = u32::from(!silent);
                })?;
            }
            self.next_check_ns += ipc_types::CHECK_PERIOD_NS;
        }
        Ok(())
    }

    /// One supervision step after a drain; false when the flight must end.
    fn step(&mut self, run: &mut Run) -> Result<bool> {
        self.command(run)?;
        self.send_checks(run)?;
        if let Some(pid) = self.mission_for
            && run
                .last_health
                .get(&ServiceId::Controller)
                .is_some_and(|h| h.pid == pid && h.state >= service_state::READY)
        {
            crate::supervise::publish_mission(&mut run.setpoint, self.sc)?;
            self.mission_for = None;
        }
        let paused_ns = run
            .last_health
            .get(&ServiceId::Plant)
            .filter(|h| h.state == service_state::PAUSED)
            .map(|h| h.header.sim_time_ns)
            .filter(|&t| self.resumed_ns != Some(t));
        let now_ns = paused_ns.map_or(run.watch.last_t_ns, |t| t.max(run.watch.last_t_ns));
        let play_ns = match paused_ns {
            Some(t) if self.guidance_idle(run, t) => t,
            _ => run.watch.last_t_ns,
        };
        // The plant resumes only once what was killed is reaped (a process already gone is
        // not reaped again).
        let killed = self.player.tick(play_ns, &run.procs, &mut run.watch.sup);
        self.unreaped
            .extend(killed.into_iter().filter(|n| !self.gone.contains(n)));
        if !self.reap(run, now_ns)? {
            return Ok(false);
        }
        // A successor READY now gets its predecessor's core and priority.
        let (ready, unready): (Vec<_>, Vec<_>) = self.unready.iter().partition(|&&(id, pid)| {
            run.last_health
                .get(&id)
                .is_some_and(|h| h.pid == pid && h.state >= service_state::READY)
        });
        self.unready = unready;
        for (id, _) in ready {
            run.apply_setting(id, "restarted ");
            if matches!(id, ServiceId::Controller | ServiceId::Guidance) {
                resend_targets(run, now_ns)?;
            }
            if id == ServiceId::Controller {
                // Every gain set, in order: the newest of each is the one flown.
                for g in &run.sent_gains {
                    let at = g.header.sim_time_ns;
                    run.gains.publish(at, at, |m| *m = *g)?;
                }
            }
        }
        if let Some(t) = paused_ns
            && play_ns == t
            && self.unreaped.is_empty()
            && self.unready.is_empty()
            && self.mission_for.is_none()
        {
            run.control
                .publish(t, t, |c| c.command = run_command::RESUME)?;
            self.resumed_ns = Some(t);
        }
        // A killed plant takes simulated time with it: the run ends there (the others have
        // no clock left to fall back on).
        if self.gone.contains(&ServiceId::Plant) {
            eprintln!(
                "launcher: the plant is gone at t = {:.3} s: the run ends",
                run.watch.last_t_ns as f64 * 1e-9
            );
            return Ok(false);
        }
        let alive: Vec<ServiceId> = run
            .procs
            .iter()
            .map(|p| p.id)
            .filter(|n| !self.gone.contains(n) && *n != ServiceId::Recorder)
            .chain(run.remote.iter().map(|r| r.0))
            .collect();
        run.watch.sup.check_heartbeats(run.watch.last_t_ns, &alive);
        self.watch_recorder(run, now_ns);
        if run.watch.s.truth_messages != self.last_progress.1 {
            self.last_progress = (Instant::now(), run.watch.s.truth_messages);
        } else if self.last_progress.0.elapsed().as_secs_f64() > self.stall_timeout_s {
            self.failures.push(format!(
                "process stall: no plant/truth for {} s at t = {:.3} s",
                self.stall_timeout_s,
                run.watch.last_t_ns as f64 * 1e-9
            ));
            return Ok(false);
        }
        if run.stop.is_set() {
            self.failures
                .push("process interrupted: the launcher got SIGINT or SIGTERM".into());
            return Ok(false);
        }
        Ok(true)
    }

    /// The commander: the sources' requests decided at the newest estimate, its own moves,
    /// what it decided published (the targets first, so a source that reads a decision
    /// finds its target sent).
    fn command(&mut self, run: &mut Run) -> Result<()> {
        let e = run.watch.last_estimate;
        // The pre-arm check of the estimate: the estimator running (a degraded one too: a
        // range finder on the ground reads below its minimum range), its position source
        // and IMU fresh.
        let healthy =
            run.last_health.get(&ServiceId::Estimator).is_some_and(|h| {
                matches!(h.state, service_state::RUNNING | service_state::DEGRADED)
            }) && e.is_some_and(|e| {
                use ipc_types::estimate_health as H;
                e.health & (H::MOCAP_STALE | H::IMU_GAP) == 0
            });
        while let Some(r) = run.requests.try_recv()? {
            run.commander.request(&r, e.as_ref(), healthy);
        }
        if let Some(e) = &e {
            run.commander.tick(e);
        }
        for t in std::mem::take(&mut run.commander.targets) {
            let at = t.header.sim_time_ns;
            run.targets.publish(at, at, |m| *m = t)?;
            run.sent_targets.push(t);
        }
        for g in std::mem::take(&mut run.commander.gains) {
            let at = g.header.sim_time_ns;
            run.gains.publish(at, at, |m| *m = g)?;
            run.sent_gains.push(g);
        }
        for d in std::mem::take(&mut run.commander.decisions) {
            let at = d.header.sim_time_ns;
            if d.source == ipc_types::command_source::COMMANDER {
                let what = ipc_types::request_kind::NAMES
                    .get(d.kind as usize)
                    .copied()
                    .unwrap_or("?");
                let why = run.commander.cause();
                let text = match d.kind {
                    ipc_types::request_kind::MISSION_START if d.mission_reached == 0 => {
                        format!("mission: flying item {}", d.mission_current)
                    }
                    ipc_types::request_kind::MISSION_START
                        if d.mission_reached > d.mission_current =>
                    {
                        format!("mission: item {} reached, holding", d.mission_current)
                    }
                    ipc_types::request_kind::MISSION_START => format!(
                        "mission: item {} reached, item {} next",
                        d.mission_reached - 1,
                        d.mission_current
                    ),
                    _ => format!("{why}: {what}"),
                };
                run.watch
                    .sup
                    .push(at, ipc_types::event_kind::COMMANDER, d.mode, None, &text);
            }
            run.decisions.publish(at, at, |m| *m = d)?;
        }
        Ok(())
    }

    /// A fault is played at the breakpoint `t` once the guidance, which solves on its own
    /// between the ticks, has published the plan of the last sample before it: then no
    /// process is in the middle of anything.
    fn guidance_idle(&self, run: &Run, t: u64) -> bool {
        match &self.sc.guidance {
            Some(g) if !self.gone.contains(&ServiceId::Guidance) && t > 0 => {
                let s = g.sample_time_ns;
                run.watch
                    .guidance
                    .last_sample_ns
                    .is_some_and(|l| l >= (t - 1) / s * s)
            }
            _ => true,
        }
    }

    /// Reaps the flight processes that exited: restarts them by the scenario's policy, lets
    /// the run go on without a killed one, or fails the run. False when it must end.
    fn reap(&mut self, run: &mut Run, t_ns: u64) -> Result<bool> {
        for i in 0..run.procs.len() {
            let id = run.procs[i].id;
            if id == ServiceId::Recorder || self.gone.contains(&id) {
                continue;
            }
            let Some(st) = run.procs[i].poll() else {
                continue;
            };
            self.unreaped.retain(|&n| n != id);
            // Reaped: iceoryx2 sees the node dead; remove its ports so no publisher waits
            // on its queue, and so a successor starts clean.
            let cleaned = run.bus.cleanup_dead_nodes();
            let pid = run.procs[i].pid();
            // The event says what a lockstep run reproduces (no pid, no node count), so
            // every run of a scenario records the same events; stderr says the rest.
            let sup = &mut run.watch.sup;
            sup.push(
                t_ns,
                event_kind::PROCESS_EXITED,
                0,
                Some(id),
                &st.to_string(),
            );
            sup.forget(id);
            eprintln!(
                "launcher: {} exited at t = {:.3} s: {st} (pid {pid}); {cleaned} dead node(s) cleaned",
                id.name(),
                t_ns as f64 * 1e-9
            );
            let allowed = self.sc.restart.get(&id).copied().unwrap_or(0);
            let made = self.restarts.entry(id).or_insert(0);
            if *made < allowed {
                *made += 1;
                let p = run.spawner.spawn(id, &["--successor".as_ref()])?;
                let detail = format!("restart {} of {allowed}", *made);
                eprintln!(
                    "launcher: {} restarted ({detail}: pid {})",
                    id.name(),
                    p.pid()
                );
                run.procs[i] = p;
                let sup = &mut run.watch.sup;
                sup.restarts += 1;
                sup.push(t_ns, event_kind::PROCESS_RESTARTED, 0, Some(id), &detail);
                let pid = run.procs[i].pid();
                if id == ServiceId::Controller {
                    self.mission_for = Some(pid);
                }
                self.unready.push((id, pid));
            } else if self.player.killed(id) {
                self.gone.push(id);
            } else {
                self.failures.push(format!(
                    "process {} (pid {pid}) exited during the run with {st}",
                    id.name()
                ));
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// A dead recorder must not hold up the flight: once it is reaped, remove its ports so
    /// no reliable publisher waits on its queue.
    fn watch_recorder(&mut self, run: &mut Run, now_ns: u64) {
        if self.recorder_gone {
            return;
        }
        let Some(r) = run.procs.iter_mut().find(|p| p.id == ServiceId::Recorder) else {
            return;
        };
        let Some(st) = r.poll() else {
            return;
        };
        self.recorder_gone = true;
        self.unreaped.retain(|&n| n != ServiceId::Recorder);
        let n = run.bus.cleanup_dead_nodes();
        let detail = format!("{st} (pid {}); {n} dead node(s) cleaned", r.pid());
        // In the summary; the recording it was for cannot hold it any more.
        run.watch.sup.push(
            now_ns,
            event_kind::PROCESS_EXITED,
            0,
            Some(ServiceId::Recorder),
            &st.to_string(),
        );
        eprintln!(
            "launcher: the recorder exited at t = {:.3} s: {detail}; the flight goes on, the recording is incomplete",
            now_ns as f64 * 1e-9
        );
    }
}

/// The run-time targets again for a successor (a restarted controller or guidance, READY
/// now, whose subscriber missed them): the one in force at `now_ns` and every one after it,
/// in the order sent (one already held is replaced by itself).
fn resend_targets(run: &mut Run, now_ns: u64) -> Result<()> {
    let sent = &run.sent_targets;
    let from = sent
        .iter()
        .rposition(|t| t.valid_from_ns <= now_ns)
        .unwrap_or(0);
    for t in &sent[from..] {
        let at = t.header.sim_time_ns;
        run.targets.publish(at, at, |m| *m = *t)?;
    }
    Ok(())
}
