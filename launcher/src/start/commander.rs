//! The commander: who holds command of a run, what each request of a source does, and the
//! commander's own moves (a take-off reached, a landing detected, the link lost).
//!
//! The scenario's mission holds command at the start. A source the scenario accepts
//! (`[commander] accept`, the ground link by default when the run has one) takes it with
//! its first request that commands (arm, take off, a position...); from then on its
//! accepted requests become run-time targets (`commander/target`), which supersede the
//! mission in the controller from their tick on. Every request gets a decision
//! (`commander/decision`) with the commander's state after it; a refusal says why. While a
//! source holds command its heartbeat keeps the connection check (`commander/check`) alive;
//! lost for `link-timeout-s`, the vehicle flies the scenario's `link-lost` action.
//!
//! The commander judges from what the vehicle knows, the estimate: on the ground is a
//! height under 5 cm at under 0.15 m/s.

use ipc_types::{
    Decision, EstimatedState, Request, Target, command_mode, command_source, refusal, request_kind,
    target_kind,
};
use scenario::commander::{CommanderConfig, FailsafeAction};
use scenario::{Scenario, VehicleConfig};

/// How far ahead of the newest estimate a target takes effect (ns): the controller has it
/// before its tick in a realtime run.
pub const LEAD_NS: u64 = 5 * ipc_types::TICK_NS;

/// On the ground: below this height (m) ...
const GROUND_HEIGHT_M: f64 = 0.05;
/// ... at below this speed (m/s).
const GROUND_SPEED_MPS: f64 = 0.15;
/// A landing is over once on the ground this long (ns): then the motors are stopped.
const LANDED_NS: u64 = 1_000_000_000;
/// A take-off or return has arrived within this distance (m).
const ARRIVED_M: f64 = 0.05;
/// MAVLink's magic number of a forced disarm (MAV_CMD_COMPONENT_ARM_DISARM param 2).
pub const FORCE_DISARM: f64 = 21196.0;

/// What the vehicle lets a commander do.
#[derive(Debug, Clone, Copy)]
struct Vehicle {
    /// A horizontal position loop (not the "+" quad).
    position_loop: bool,
    /// The scenario's guidance drives it (its wayset is not retargeted yet).
    driven: bool,
}

/// The commander's state and what it decided since it was last drained.
#[derive(Debug)]
pub struct Commander {
    cfg: CommanderConfig,
    vehicle: Vehicle,
    holder: u32,
    armed: bool,
    mode: u32,
    /// Where the vehicle was armed (the return's destination).
    launch: Option<[f64; 3]>,
    /// The newest target sent: its seq and position.
    target: Option<Target>,
    /// The newest heartbeat of each source (sim ns).
    alive_ns: [Option<u64>; 4],
    /// The holder's link is lost (its failsafe flown).
    lost: bool,
    /// On the ground since (sim ns), while landing.
    grounded_since: Option<u64>,
    /// Decisions and targets to publish.
    pub decisions: Vec<Decision>,
    /// Targets to publish.
    pub targets: Vec<Target>,
}

impl Commander {
    /// The commander of a run: the mission in command, armed unless on the ground.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            cfg: sc.commander.clone(),
            vehicle: Vehicle {
                position_loop: !matches!(sc.vehicle, VehicleConfig::QuadPlus(_)),
                driven: sc.guidance.is_some(),
            },
            holder: command_source::MISSION,
            armed: !sc.on_ground,
            mode: if sc.on_ground {
                command_mode::DISARMED
            } else {
                command_mode::MISSION
            },
            launch: None,
            target: None,
            alive_ns: [None; 4],
            lost: false,
            grounded_since: None,
            decisions: Vec::new(),
            targets: Vec::new(),
        }
    }

    /// Whether any source may command the run (otherwise the commander is the mission's
    /// player only, as before it existed).
    pub fn open(&self) -> bool {
        !self.cfg.accept.is_empty()
    }

    /// The state as a decision of nobody's request (published before the start, so a
    /// source learns it).
    pub fn state(&self, t_ns: u64) -> Decision {
        self.decision(t_ns, command_source::COMMANDER, 0, 0, refusal::NONE, 0)
    }

    fn decision(
        &self,
        t_ns: u64,
        source: u32,
        seq: u32,
        kind: u32,
        why: u32,
        valid_from_ns: u64,
    ) -> Decision {
        let mut d = Decision {
            source,
            seq,
            kind,
            refusal: why,
            valid_from_ns,
            holder: self.holder,
            armed: u32::from(self.armed),
            mode: self.mode,
            target_seq: match why {
                refusal::NONE if valid_from_ns > 0 => self.target.map_or(0, |t| t.seq),
                _ => 0,
            },
            ..Decision::default()
        };
        d.header.sim_time_ns = t_ns;
        d
    }

    /// Whether the connection check is due: always while the mission holds command (seed
    /// 003's GUI is the launcher), else while the holder's link is alive.
    pub fn checks_alive(&self, t_ns: u64) -> bool {
        match self.holder {
            command_source::MISSION | command_source::COMMANDER => true,
            s => self.link_alive(s, t_ns),
        }
    }

    fn link_alive(&self, source: u32, t_ns: u64) -> bool {
        self.alive_ns
            .get(source as usize)
            .copied()
            .flatten()
            .is_some_and(|a| t_ns <= a + self.cfg.link_timeout_ns)
    }

    /// A target from `t_ns + LEAD_NS` on.
    fn send(&mut self, t_ns: u64, kind: u32, pos: [f64; 3], yaw: f64, speed: f64) -> u64 {
        let seq = self.target.map_or(1, |t| t.seq + 1);
        let mut t = Target {
            valid_from_ns: t_ns + LEAD_NS,
            pos_g_m: pos,
            yaw_rad: yaw,
            speed_mps: speed,
            kind,
            seq,
            ..Target::default()
        };
        t.header.sim_time_ns = t_ns;
        self.target = Some(t);
        self.targets.push(t);
        t.valid_from_ns
    }

    /// The heading commanded now: the newest target's, else the estimate's.
    fn yaw(&self, e: &EstimatedState) -> f64 {
        match self.target {
            Some(t) if t.kind == target_kind::POSITION => t.yaw_rad,
            _ => e.x[5],
        }
    }

    /// A request, decided at the newest estimate `e` (none yet: refused), with whether the
    /// estimator is healthy.
    pub fn request(&mut self, r: &Request, e: Option<&EstimatedState>, healthy: bool) {
        let t_ns = e.map_or(r.header.sim_time_ns, |e| e.header.sim_time_ns);
        if r.kind == request_kind::LINK_ALIVE {
            if let Some(a) = self.alive_ns.get_mut(r.source as usize) {
                *a = Some(a.map_or(t_ns, |a| a.max(t_ns)));
            }
            if r.source == self.holder {
                self.lost = false;
            }
            return;
        }
        let outcome = self.decide(r, e, healthy, t_ns);
        let (why, valid_from) = match outcome {
            Ok(v) => (refusal::NONE, v),
            Err(w) => (w, 0),
        };
        let d = self.decision(t_ns, r.source, r.seq, r.kind, why, valid_from);
        self.decisions.push(d);
    }

    fn decide(
        &mut self,
        r: &Request,
        e: Option<&EstimatedState>,
        healthy: bool,
        t_ns: u64,
    ) -> Result<u64, u32> {
        use request_kind as K;
        let accepted = self.cfg.accept.iter().any(|s| s.wire() == r.source);
        if !accepted {
            return Err(refusal::SOURCE_NOT_ACCEPTED);
        }
        if !matches!(
            self.holder,
            command_source::MISSION | command_source::COMMANDER
        ) && self.holder != r.source
            && self.link_alive(self.holder, t_ns)
        {
            return Err(refusal::HELD_BY_OTHER);
        }
        if !(K::ARM..=K::GOTO).contains(&r.kind) {
            return Err(refusal::UNKNOWN_REQUEST);
        }
        let e = e.ok_or(refusal::NO_ESTIMATE)?;
        let here = [e.x[0], e.x[1], e.x[2]];
        let grounded = on_ground(e);
        let p = r.params;
        let v = match r.kind {
            K::ARM => {
                if self.armed {
                    return Err(refusal::ALREADY_ARMED);
                }
                if !healthy {
                    return Err(refusal::ESTIMATOR_UNHEALTHY);
                }
                if !grounded {
                    return Err(refusal::NOT_ON_GROUND);
                }
                self.armed = true;
                self.mode = command_mode::ARMED;
                self.launch = Some(here);
                self.send(t_ns, target_kind::IDLE, here, e.x[5], 0.0)
            }
            K::DISARM => {
                if !self.armed {
                    return Err(refusal::NOT_ARMED);
                }
                if !grounded && p[0] != FORCE_DISARM {
                    return Err(refusal::NOT_ON_GROUND);
                }
                self.disarm(t_ns, here)
            }
            _ if !self.armed => return Err(refusal::NOT_ARMED),
            _ if self.vehicle.driven => return Err(refusal::DRIVEN_BY_SCENARIO),
            K::TAKEOFF => {
                if !grounded {
                    return Err(refusal::IN_THE_AIR);
                }
                let alt = match p[0] {
                    a if a.is_nan() => self.cfg.takeoff_altitude_m,
                    a if a.is_finite() && a > 0.0 && a <= 100.0 => a,
                    _ => return Err(refusal::BAD_PARAMETER),
                };
                self.mode = command_mode::TAKEOFF;
                let yaw = e.x[5];
                let speed = self.cfg.climb_speed_mps;
                self.send(
                    t_ns,
                    target_kind::POSITION,
                    [here[0], here[1], alt],
                    yaw,
                    speed,
                )
            }
            K::LAND => self.land(t_ns, e),
            K::RETURN => {
                if !self.vehicle.position_loop {
                    return Err(refusal::NO_POSITION_LOOP);
                }
                let home = self.launch.unwrap_or([0.0; 3]);
                self.mode = command_mode::RETURN;
                let yaw = self.yaw(e);
                let speed = self.cfg.speed_mps;
                self.send(
                    t_ns,
                    target_kind::POSITION,
                    [home[0], home[1], here[2]],
                    yaw,
                    speed,
                )
            }
            K::HOLD => {
                self.mode = command_mode::HOLD;
                let yaw = self.yaw(e);
                self.send(t_ns, target_kind::POSITION, here, yaw, 0.0)
            }
            _ => {
                // GOTO.
                if !self.vehicle.position_loop {
                    return Err(refusal::NO_POSITION_LOOP);
                }
                let pos = [p[0], p[1], p[2]];
                if !pos.iter().all(|v| v.is_finite() && v.abs() < 1e4)
                    || !(p[3].is_nan() || p[3].is_finite())
                {
                    return Err(refusal::BAD_PARAMETER);
                }
                let yaw = if p[3].is_nan() { self.yaw(e) } else { p[3] };
                self.mode = command_mode::GOTO;
                let speed = self.cfg.speed_mps;
                self.send(t_ns, target_kind::POSITION, pos, yaw, speed)
            }
        };
        self.holder = r.source;
        self.lost = false;
        self.grounded_since = None;
        Ok(v)
    }

    fn disarm(&mut self, t_ns: u64, here: [f64; 3]) -> u64 {
        self.armed = false;
        self.mode = command_mode::DISARMED;
        self.send(t_ns, target_kind::IDLE, here, 0.0, 0.0)
    }

    fn land(&mut self, t_ns: u64, e: &EstimatedState) -> u64 {
        self.mode = command_mode::LAND;
        self.grounded_since = None;
        let yaw = self.yaw(e);
        let speed = self.cfg.descent_speed_mps;
        // Below the ground: the descent goes on at its speed until the vehicle sits on it.
        self.send(
            t_ns,
            target_kind::POSITION,
            [e.x[0], e.x[1], -0.2],
            yaw,
            speed,
        )
    }

    /// The commander's own moves at the newest estimate: a take-off or a return arrived,
    /// a landing over (the motors stopped), the holder's link lost.
    pub fn tick(&mut self, e: &EstimatedState) {
        let t_ns = e.header.sim_time_ns;
        if self.holder == command_source::MISSION {
            return;
        }
        let here = [e.x[0], e.x[1], e.x[2]];
        let arrived = self.target.is_some_and(|t| {
            let d: f64 = (0..3).map(|i| (t.pos_g_m[i] - here[i]).powi(2)).sum();
            d.sqrt() < ARRIVED_M
        });
        let own = |c: &Self, kind: u32, v: u64| {
            c.decision(t_ns, command_source::COMMANDER, 0, kind, refusal::NONE, v)
        };
        match self.mode {
            command_mode::TAKEOFF if arrived => {
                self.mode = command_mode::HOLD;
                self.decisions.push(own(self, request_kind::HOLD, 0));
            }
            command_mode::RETURN if arrived => {
                let v = self.land(t_ns, e);
                self.decisions.push(own(self, request_kind::LAND, v));
            }
            command_mode::LAND => {
                if on_ground(e) {
                    let since = *self.grounded_since.get_or_insert(t_ns);
                    if t_ns >= since + LANDED_NS {
                        let v = self.disarm(t_ns, here);
                        self.decisions.push(own(self, request_kind::DISARM, v));
                    }
                } else {
                    self.grounded_since = None;
                }
            }
            _ => {}
        }
        if self.armed && !self.lost && !self.link_alive(self.holder, t_ns) {
            self.lost = true;
            let (kind, v) = match self.cfg.link_lost {
                _ if on_ground(e) && self.mode != command_mode::LAND => {
                    (request_kind::DISARM, self.disarm(t_ns, here))
                }
                FailsafeAction::Land => (request_kind::LAND, self.land(t_ns, e)),
                FailsafeAction::Hold => {
                    self.mode = command_mode::HOLD;
                    let yaw = self.yaw(e);
                    (
                        request_kind::HOLD,
                        self.send(t_ns, target_kind::POSITION, here, yaw, 0.0),
                    )
                }
                FailsafeAction::Return if self.vehicle.position_loop => {
                    let home = self.launch.unwrap_or([0.0; 3]);
                    self.mode = command_mode::RETURN;
                    let yaw = self.yaw(e);
                    let speed = self.cfg.speed_mps;
                    (
                        request_kind::RETURN,
                        self.send(
                            t_ns,
                            target_kind::POSITION,
                            [home[0], home[1], here[2]],
                            yaw,
                            speed,
                        ),
                    )
                }
                FailsafeAction::Return => (request_kind::LAND, self.land(t_ns, e)),
                FailsafeAction::MotorsOff => (request_kind::DISARM, self.disarm(t_ns, here)),
            };
            let mut d = own(self, kind, v);
            d.refusal = refusal::NONE;
            self.decisions.push(d);
        }
    }

    /// Whether the holder's link is lost (its failsafe flown).
    pub fn link_lost(&self) -> bool {
        self.lost
    }
}

/// On the ground, as the estimate says.
pub fn on_ground(e: &EstimatedState) -> bool {
    let v = (e.x[6].powi(2) + e.x[7].powi(2) + e.x[8].powi(2)).sqrt();
    e.x[2] < GROUND_HEIGHT_M && v < GROUND_SPEED_MPS
}
