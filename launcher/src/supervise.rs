//! Supervision of a run: the events the launcher sees and makes (faults injected, processes
//! exited and restarted, heartbeats lost, state, mode and failsafe changes), published on
//! `launcher/events` so the recording holds them and listed in the summary; the process
//! faults it injects itself (kill, stall); and what the fault expectations are judged on
//! (when the expected fallback engaged, the true envelope).

use crate::procs::Proc;
use crate::summary::{Envelope, EventRecord, FaultResponse};
use anyhow::Result;
use ipc_types::{
    Actuators, Event, Health, ServiceId, Truth, Wrench, control_mode, event_kind, failsafe,
    health_reason, saturation, service_state,
};
use runtime::Pub;
use scenario::Scenario;
use scenario::faults::{ExpectedFallback, Fault, FaultKind};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// At most this many events are listed in the summary (all are published and recorded).
const SUMMARY_EVENTS: usize = 400;

/// Simulated time without a `health/<service>` message after which its heartbeat is lost
/// (services report every 100 ms of simulated time while they step; the guidance steps at
/// its sampling rate).
pub const HEARTBEAT_TIMEOUT_NS: u64 = 500_000_000;

/// Names of [`service_state`] values.
pub fn state_name(s: u32) -> &'static str {
    match s {
        service_state::STARTING => "starting",
        service_state::READY => "ready",
        service_state::RUNNING => "running",
        service_state::DEGRADED => "degraded",
        service_state::STOPPING => "stopping",
        service_state::PAUSED => "paused",
        _ => "unknown",
    }
}

fn mode_name(m: u32) -> &'static str {
    match m {
        control_mode::NOMINAL => "nominal",
        control_mode::HOLD => "hold",
        control_mode::STALE_PLAN => "stale-plan",
        control_mode::DESCENT => "descent",
        control_mode::MOTORS_OFF => "motors-off",
        _ => "unknown",
    }
}

fn failsafe_name(m: u32) -> &'static str {
    match m {
        failsafe::NONE => "none",
        failsafe::HOLD_LAST => "hold-last",
        failsafe::MOTORS_OFF => "motors-off",
        failsafe::DESCEND => "descend",
        failsafe::COMMANDER_LOST => "commander-lost: motors off",
        _ => "unknown",
    }
}

/// The run's events and what the fault expectations are judged on.
pub struct Supervision {
    publisher: Pub<Event>,
    /// Events, oldest first (the first [`SUMMARY_EVENTS`]).
    pub list: Vec<EventRecord>,
    /// Events published but not listed.
    pub unlisted: u64,
    states: BTreeMap<ServiceId, u32>,
    heartbeat: BTreeMap<ServiceId, (u64, bool)>,
    control_mode: Option<u32>,
    failsafe: Option<u32>,
    rotors_failed: u32,
    /// The newest simulated time seen on `plant/truth`.
    now_ns: u64,
    rejected: BTreeMap<ServiceId, u64>,
    reasons: BTreeMap<ServiceId, u32>,
    first_fault_ns: Option<u64>,
    expected: Option<ExpectedFallback>,
    /// First sign after the first fault that a service noticed something.
    detected_ns: Option<u64>,
    /// When the expected fallback engaged (at or after the first fault).
    engaged_ns: Option<u64>,
    /// Restarts made.
    pub restarts: u32,
    /// The true envelope.
    pub envelope: Envelope,
    /// The speed of the last truth off the ground (`None` on the ground, or before any).
    airborne_speed_mps: Option<f64>,
}

impl Supervision {
    /// Publishing on `launcher/events`.
    pub fn new(
        publisher: Pub<Event>,
        faults: &[Fault],
        expected: Option<ExpectedFallback>,
    ) -> Self {
        Self {
            publisher,
            list: Vec::new(),
            unlisted: 0,
            states: BTreeMap::new(),
            heartbeat: BTreeMap::new(),
            control_mode: None,
            failsafe: None,
            rotors_failed: 0,
            now_ns: 0,
            rejected: BTreeMap::new(),
            reasons: BTreeMap::new(),
            first_fault_ns: faults.iter().map(|f| f.start_ns).min(),
            expected,
            detected_ns: None,
            engaged_ns: None,
            restarts: 0,
            envelope: Envelope {
                min_position_m: [f64::INFINITY; 3],
                max_position_m: [f64::NEG_INFINITY; 3],
                ..Envelope::default()
            },
            airborne_speed_mps: None,
        }
    }

    fn after_fault(&self, t_ns: u64) -> bool {
        self.first_fault_ns.is_some_and(|f| t_ns >= f)
    }

    /// The streams arrive at the launcher in no fixed order: the earliest sign counts.
    fn detected(&mut self, t_ns: u64) {
        if self.after_fault(t_ns) {
            self.detected_ns = Some(self.detected_ns.map_or(t_ns, |d| d.min(t_ns)));
        }
    }

    fn engaged(&mut self, which: ExpectedFallback, t_ns: u64) {
        if self.expected == Some(which) && self.after_fault(t_ns) {
            self.engaged_ns = Some(self.engaged_ns.map_or(t_ns, |d| d.min(t_ns)));
        }
    }

    /// Records and publishes one event about `service` (`None`: the vehicle or the run).
    pub fn push(
        &mut self,
        t_ns: u64,
        kind: u32,
        value: u32,
        service: Option<ServiceId>,
        detail: &str,
    ) {
        let mut e = Event {
            kind,
            value,
            service: service.map_or([0; 16], ServiceId::name_bytes),
            ..Event::default()
        };
        let service = service.map_or("", ServiceId::name);
        e.set_detail(detail);
        if let Err(err) = self.publisher.publish(t_ns, t_ns, |m| *m = e) {
            eprintln!(
                "launcher: cannot publish an event: {:#}",
                anyhow::Error::from(err)
            );
        }
        if self.list.len() < SUMMARY_EVENTS {
            self.list.push(EventRecord {
                t_s: t_ns as f64 * 1e-9,
                kind: event_kind::name(kind).into(),
                service: service.into(),
                detail: detail.into(),
            });
        } else {
            self.unlisted += 1;
        }
        if matches!(
            kind,
            event_kind::PROCESS_EXITED | event_kind::HEARTBEAT_LOST
        ) {
            self.detected(t_ns);
        }
        if kind == event_kind::PROCESS_RESTARTED {
            self.engaged(ExpectedFallback::Restart, t_ns);
        }
    }

    /// A `health/<service>` message: state changes, rejected inputs, heartbeat.
    pub fn health(&mut self, id: ServiceId, h: &Health) {
        let name = id;
        // A process that has not stepped yet (a successor) reports simulated time 0.
        let t = match h.header.sim_time_ns {
            0 => self.now_ns,
            t => t,
        };
        if let Some((_, lost)) = self.heartbeat.get(&name)
            && *lost
        {
            // Seen again now, on the supervisor's clock like the loss: a process that
            // resumes from a stall may first send the report of the tick it stopped at.
            self.push(
                t.max(self.now_ns),
                event_kind::HEARTBEAT_BACK,
                0,
                Some(id),
                &format!("health/{} reports again", id.name()),
            );
        }
        // A starting process reports READY at simulated time 0: its heartbeat counts from
        // its first step.
        if h.state >= service_state::RUNNING {
            self.heartbeat.insert(name, (t, false));
        }
        if self.states.get(&name) != Some(&h.state) {
            let was = self.states.insert(name, h.state);
            // Into or out of a fallback; not the start-up steps nor the final STOPPING.
            if h.state == service_state::DEGRADED || was == Some(service_state::DEGRADED) {
                let detail = format!("{} -> {}", was.map_or("-", state_name), state_name(h.state));
                self.push(t, event_kind::STATE_CHANGED, h.state, Some(id), &detail);
            }
        }
        let was = self
            .reasons
            .insert(name, h.reason)
            .unwrap_or(health_reason::NONE);
        if h.reason != was {
            let detail = if h.reason == health_reason::NONE {
                format!("recovered ({} before)", health_reason::describe(was))
            } else {
                health_reason::describe(h.reason).to_string()
            };
            self.push(t, event_kind::HEALTH_REASON, h.reason, Some(id), &detail);
        }
        let before = self.rejected.insert(name, h.rejected_inputs).unwrap_or(0);
        if h.rejected_inputs > before && self.after_fault(t) {
            self.detected(t);
            let which = match id {
                ServiceId::Estimator => Some(ExpectedFallback::EstimatorRejects),
                ServiceId::Controller => Some(ExpectedFallback::ControllerRejects),
                ServiceId::Mixer => Some(ExpectedFallback::MixerRejects),
                _ => None,
            };
            if let Some(w) = which {
                self.engaged(w, t);
            }
        }
    }

    /// Heartbeats of the services in `alive` against the plant's simulated time.
    pub fn check_heartbeats(&mut self, now_ns: u64, alive: &[ServiceId]) {
        let lost: Vec<(ServiceId, u64)> = self
            .heartbeat
            .iter()
            .filter(|(name, (t, lost))| {
                alive.contains(name) && !lost && now_ns > t + HEARTBEAT_TIMEOUT_NS
            })
            .map(|(name, (t, _))| (*name, *t))
            .collect();
        for (name, t) in lost {
            self.heartbeat.insert(name, (t, true));
            let detail = format!(
                "no health/{} since t = {:.3} s",
                name.name(),
                t as f64 * 1e-9
            );
            self.push(now_ns, event_kind::HEARTBEAT_LOST, 0, Some(name), &detail);
        }
    }

    /// A kill or stall the launcher made at `actual_ns`, scheduled at `at_ns`: when it is the
    /// first fault, the response counts from when it really happened (the launcher sees
    /// simulated time pass a little after the plant makes it).
    pub fn process_fault_played(&mut self, at_ns: u64, actual_ns: u64) {
        if self.first_fault_ns == Some(at_ns) {
            self.first_fault_ns = Some(actual_ns.max(at_ns));
        }
    }

    /// Forgets a service's heartbeat (it exited; a successor starts its own).
    pub fn forget(&mut self, id: ServiceId) {
        self.heartbeat.remove(&id);
        self.states.remove(&id);
        self.rejected.remove(&id);
    }

    /// A `controller/wrench` message: mode changes.
    pub fn wrench(&mut self, w: &Wrench) {
        let t = w.header.sim_time_ns;
        if self.control_mode != Some(w.mode) {
            let was = self.control_mode.replace(w.mode);
            if was.is_some() || w.mode != control_mode::NOMINAL {
                let detail = format!("{} -> {}", was.map_or("-", mode_name), mode_name(w.mode));
                self.push(
                    t,
                    event_kind::CONTROL_MODE,
                    w.mode,
                    Some(ServiceId::Controller),
                    &detail,
                );
            }
            if w.mode != control_mode::NOMINAL {
                self.detected(t);
            }
            match w.mode {
                control_mode::DESCENT => self.engaged(ExpectedFallback::ControllerDescent, t),
                control_mode::MOTORS_OFF => self.engaged(ExpectedFallback::ControllerMotorsOff, t),
                control_mode::HOLD => self.engaged(ExpectedFallback::ControllerHold, t),
                control_mode::STALE_PLAN => self.engaged(ExpectedFallback::StalePlan, t),
                _ => {}
            }
        }
    }

    /// A `mixer/actuators` message: failsafe changes, rotors taken for failed.
    pub fn actuators(&mut self, a: &Actuators) {
        let t = a.header.sim_time_ns;
        let failed = a.saturation & saturation::ROTORS_FAILED;
        if failed & !self.rotors_failed != 0 {
            for rotor in 1..=4 {
                let bit = saturation::rotor_failed(rotor);
                if failed & bit != 0 && self.rotors_failed & bit == 0 {
                    let detail = format!(
                        "rotor {rotor} does not follow its commands: allocating on the other three"
                    );
                    self.push(
                        t,
                        event_kind::ROTOR_FAILED,
                        rotor as u32,
                        Some(ServiceId::Mixer),
                        &detail,
                    );
                }
            }
            self.rotors_failed |= failed;
            self.detected(t);
            self.engaged(ExpectedFallback::RotorReallocation, t);
        }
        if self.failsafe != Some(a.failsafe) {
            let was = self.failsafe.replace(a.failsafe);
            if was.is_some() || a.failsafe != failsafe::NONE {
                let detail = format!(
                    "{} -> {}",
                    was.map_or("-", failsafe_name),
                    failsafe_name(a.failsafe)
                );
                self.push(
                    t,
                    event_kind::MIXER_FAILSAFE,
                    a.failsafe,
                    Some(ServiceId::Mixer),
                    &detail,
                );
            }
            if a.failsafe != failsafe::NONE {
                self.detected(t);
            }
            if matches!(
                a.failsafe,
                failsafe::MOTORS_OFF | failsafe::DESCEND | failsafe::COMMANDER_LOST
            ) {
                self.engaged(ExpectedFallback::MixerFailsafe, t);
            }
        }
    }

    /// A `plant/truth` message: the envelope.
    pub fn truth(&mut self, t: &Truth) {
        self.now_ns = self.now_ns.max(t.header.sim_time_ns);
        let e = &mut self.envelope;
        for k in 0..3 {
            e.min_position_m[k] = e.min_position_m[k].min(t.pos_g_m[k]);
            e.max_position_m[k] = e.max_position_m[k].max(t.pos_g_m[k]);
        }
        // The body z axis's ground z component: 1 - 2 (x^2 + y^2) of q = (w, x, y, z).
        let q = t.quat_gb;
        let up = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);
        e.max_tilt_rad = e.max_tilt_rad.max(up.clamp(-1.0, 1.0).acos());
        let v = t.vel_g_mps;
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if t.ground_contact == 0 {
            self.airborne_speed_mps = Some(speed);
        } else if let Some(hit) = self.airborne_speed_mps.take() {
            let t_ns = t.header.sim_time_ns;
            let e = &mut self.envelope;
            e.ground_contacts += 1;
            e.first_ground_contact_s.get_or_insert(t_ns as f64 * 1e-9);
            e.max_impact_speed_mps = e.max_impact_speed_mps.max(hit);
            let p = t.pos_g_m;
            let detail = format!(
                "on the ground at [{:.3}, {:.3}] m, hit at {hit:.2} m/s",
                p[0], p[1]
            );
            let mm_s = (hit * 1e3).round().min(f64::from(u32::MAX)) as u32;
            self.push(t_ns, event_kind::GROUND_CONTACT, mm_s, None, &detail);
        }
    }

    /// The fault response for the summary, when the scenario has faults.
    pub fn response(&self) -> Option<FaultResponse> {
        let f = self.first_fault_ns?;
        let s = |t: u64| t as f64 * 1e-9;
        Some(FaultResponse {
            first_fault_s: s(f),
            detected_at_s: self.detected_ns.map(s),
            detect_after_s: self.detected_ns.map(|t| s(t - f)),
            fallback: self.expected.map(|e| e.name().to_string()),
            fallback_at_s: self.engaged_ns.map(s),
            fallback_after_s: self.engaged_ns.map(|t| s(t - f)),
        })
    }
}

/// Where a process fault is.
enum Phase {
    Pending,
    /// A stall in force since this wall instant.
    Stalled(Instant),
    Done,
}

/// The faults of the scenario as the launcher plays them: kills and stalls it makes
/// itself; the others act in the services and are only logged here when they start and
/// end.
pub struct FaultPlayer {
    items: Vec<(Fault, Phase, bool)>,
}

impl FaultPlayer {
    /// The scenario's faults, none started.
    pub fn new(faults: &[Fault]) -> Self {
        Self {
            items: faults
                .iter()
                .map(|f| (f.clone(), Phase::Pending, false))
                .collect(),
        }
    }

    /// Whether a kill fault has been played on `service`.
    pub fn killed(&self, service: ServiceId) -> bool {
        self.items.iter().any(|(f, p, _)| {
            matches!(f.kind, FaultKind::Kill { service: s, .. } if s == service)
                && matches!(p, Phase::Done)
        })
    }

    /// Plays what is due at simulated time `t_ns`. A kill or stall is logged when the
    /// launcher makes it; the faults the services and the plant make themselves act at
    /// exactly their start and end, and are logged with those times.
    /// Returns the processes it sent SIGKILL to now.
    pub fn tick(&mut self, t_ns: u64, procs: &[Proc], sup: &mut Supervision) -> Vec<ServiceId> {
        let mut killed = Vec::new();
        let ended = |f: &Fault| f.end_ns().is_some_and(|e| t_ns >= e);
        for (f, phase, logged_end) in &mut self.items {
            match (&f.kind, &*phase) {
                (_, Phase::Pending) if t_ns >= f.start_ns => {
                    let (detail, service) = describe(f);
                    match &f.kind {
                        FaultKind::Kill { service, .. } => {
                            if let Some(p) = procs.iter().find(|p| p.id == *service) {
                                p.signal(libc::SIGKILL);
                                killed.push(p.id);
                            }
                            *phase = Phase::Done;
                        }
                        FaultKind::Stall { service, .. } => {
                            if let Some(p) = procs.iter().find(|p| p.id == *service) {
                                p.signal(libc::SIGSTOP);
                            }
                            *phase = Phase::Stalled(Instant::now());
                        }
                        _ => *phase = Phase::Done,
                    }
                    let at = if f.on_process() {
                        sup.process_fault_played(f.start_ns, t_ns);
                        t_ns
                    } else {
                        f.start_ns
                    };
                    sup.push(at, event_kind::FAULT_INJECTED, 0, service, &detail);
                }
                (FaultKind::Stall { service, .. }, Phase::Stalled(since)) => {
                    let wall = f.duration_ns.map(Duration::from_nanos);
                    if ended(f) || wall.is_some_and(|d| since.elapsed() >= d) {
                        if let Some(p) = procs.iter().find(|p| p.id == *service) {
                            p.signal(libc::SIGCONT);
                        }
                        *phase = Phase::Done;
                        *logged_end = true;
                        sup.push(
                            t_ns,
                            event_kind::FAULT_CLEARED,
                            0,
                            Some(*service),
                            "stall: SIGCONT",
                        );
                    }
                }
                (_, Phase::Done) if !*logged_end && ended(f) => {
                    *logged_end = true;
                    let (detail, service) = describe(f);
                    sup.push(
                        f.end_ns().unwrap_or(t_ns),
                        event_kind::FAULT_CLEARED,
                        0,
                        service,
                        &format!("end of {detail}"),
                    );
                }
                _ => {}
            }
        }
        killed
    }

    /// Resumes every stalled process (the run is ending: a stopped process cannot hear
    /// SIGTERM).
    pub fn resume_all(&mut self, procs: &[Proc]) {
        for (f, phase, _) in &mut self.items {
            if let (FaultKind::Stall { service, .. }, Phase::Stalled(_)) = (&f.kind, &*phase) {
                if let Some(p) = procs.iter().find(|p| p.id == *service) {
                    p.signal(libc::SIGCONT);
                }
                *phase = Phase::Done;
            }
        }
    }
}

/// A fault as text, and the service it concerns (`None` for the vehicle and its sensors).
fn describe(f: &Fault) -> (String, Option<ServiceId>) {
    let name = f.name();
    match &f.kind {
        FaultKind::Kill { service, .. } => (format!("{name}: SIGKILL"), Some(*service)),
        FaultKind::Stall { service, .. } => (format!("{name}: SIGSTOP"), Some(*service)),
        FaultKind::Sensor { sensor, .. } => (format!("{name} on {}", sensor.name()), None),
        FaultKind::CommanderSilence => (format!("{name}: no connection check"), None),
        FaultKind::TopicDrop { topic }
        | FaultKind::TopicDelay { topic, .. }
        | FaultKind::TopicPause { topic, .. }
        | FaultKind::TopicCorrupt { topic, .. } => (format!("{name} on {}", topic.path()), None),
        FaultKind::Perturbation {
            force_g_n,
            torque_b_nm,
            ..
        } => (
            format!("{name}: force {force_g_n:?} N, torque {torque_b_nm:?} N m"),
            Some(ServiceId::Plant),
        ),
        FaultKind::Rotor { rotor, .. } => {
            (format!("{name}: rotor {rotor}"), Some(ServiceId::Plant))
        }
        FaultKind::LinkCut => (
            format!("{name}: the bridge's Zenoh session closed"),
            Some(ServiceId::Bridge),
        ),
        FaultKind::LinkDelay { delay } => (
            format!("{name}: {:.0} ms each way", delay.as_secs_f64() * 1e3),
            Some(ServiceId::Bridge),
        ),
    }
}

/// Republishes the whole mission (a restarted controller has none), its attitudes as the
/// wire's 1-2-3 angles.
pub fn publish_mission(setpoint: &mut Pub<ipc_types::Setpoint>, sc: &Scenario) -> Result<()> {
    let mission = &sc.mission;
    let count = mission.len() as u32;
    for (i, m) in mission.iter().enumerate() {
        let euler = sc.vehicle.wire_euler(m.euler_rad);
        setpoint.publish(0, 0, |s| {
            s.valid_from_ns = m.t_ns;
            s.pos_g_m = m.position_m;
            s.euler_rad = euler;
            s.index = i as u32;
            s.count = count;
        })?;
    }
    Ok(())
}
