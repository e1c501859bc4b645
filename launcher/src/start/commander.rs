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
    Decision, EstimatedState, MAX_MISSION_ITEMS, Param, Request, Target, command_mode,
    command_source, mission_action, refusal, request_kind, target_kind,
};
use scenario::commander::FailsafeAction;
use scenario::params::{Owner, Params};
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

/// An item of the uploaded mission.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Item {
    /// [`mission_action`].
    action: u32,
    /// Where (ground frame, m; NaN where not given).
    pos: [f64; 3],
    /// Heading (rad; NaN: the one commanded).
    yaw: f64,
    /// A SPEED item's speed (m/s).
    speed: f64,
    /// How long a waypoint is held once reached, before the next item (ns).
    hold_ns: u64,
}

/// Where the flight of the current item is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Leg {
    /// Flying to the item's target.
    Fly,
    /// A waypoint from the ground: climbing to its height first.
    Climb,
    /// A landing item: flying over its position first.
    Over,
}

/// What the vehicle lets a commander do.
#[derive(Debug, Clone, Copy)]
struct Vehicle {
    /// A horizontal position loop (not the "+" quad).
    position_loop: bool,
    /// Seed 003's manual and single-axis modes (the "+" quad's PIDs and throttles).
    manual: bool,
}

/// A full stick's share of a motor's throttle in seed 003's manual mode (%): roll, pitch and
/// yaw sticks move the motors about the collective the thrust stick sets.
pub const MANUAL_SHARE_PCT: f64 = 5.0;

/// A full stick's roll or pitch reference in the single-axis mode (rad; 20 deg).
pub const MAX_TILT_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// A full yaw stick's turn from the heading held in the single-axis mode (rad; 90 deg).
pub const MAX_TURN_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// The thrust stick's dead band about its middle (500) in the single-axis mode: the
/// altitude held.
const THRUST_DEAD_BAND: f64 = 50.0;

/// Seed 003's manual throttles (0-100 %, the "+" quad's motors 1 front, 2 left, 3 back, 4
/// right) of a ground station's sticks `[pitch, roll, thrust, yaw]` (MANUAL_CONTROL's x, y,
/// z, r: -1000 to 1000, thrust 0 to 1000): the thrust stick is the collective; a roll to the
/// right raises motor 2 and lowers motor 4, a pitch forward (nose down) raises motor 3 and
/// lowers motor 1, a yaw clockwise raises motors 1 and 3 (their drag turns the body
/// clockwise) and lowers 2 and 4.
pub fn manual_throttles(sticks: [f64; 4]) -> [f64; 4] {
    let [x, y, z, r] = sticks;
    let t = z.max(0.0) / 10.0;
    let d = |s: f64| s / 1000.0 * MANUAL_SHARE_PCT;
    [
        t - d(x) + d(r),
        t + d(y) - d(r),
        t + d(x) + d(r),
        t - d(y) - d(r),
    ]
    .map(|u| u.clamp(0.0, 100.0))
}

/// An item's position `pos`, over `here` where it has no horizontal one (NaN).
fn over(pos: [f64; 3], here: [f64; 3]) -> [f64; 3] {
    match pos[0].is_nan() {
        true => [here[0], here[1], pos[2]],
        false => pos,
    }
}

/// The commander's state and what it decided since it was last drained.
#[derive(Debug)]
pub struct Commander {
    /// The parameters: the commander's own and the flight law's gains.
    params: Params,
    /// The newest gain change sent.
    param_seq: u32,
    vehicle: Vehicle,
    holder: u32,
    armed: bool,
    mode: u32,
    /// Where the vehicle was armed (the return's destination).
    launch: Option<[f64; 3]>,
    /// The newest target sent: its seq and position.
    target: Option<Target>,
    /// The newest heartbeat of each source (sim ns).
    alive_ns: [Option<u64>; 5],
    /// The holder's link is lost (its failsafe flown).
    lost: bool,
    /// Outside the geofence (its failsafe flown).
    fenced: bool,
    /// Why the newest own move was made.
    cause: &'static str,
    /// On the ground since (sim ns), while landing.
    grounded_since: Option<u64>,
    /// The uploaded mission.
    route: Vec<Item>,
    /// Its current item.
    current: u32,
    /// Its items reached since its start (the newest is `reached - 1`).
    reached: u32,
    /// The current item's leg, in [`command_mode::AUTO`].
    leg: Leg,
    /// The landing or return item whose landing is being flown.
    landing_item: Option<u32>,
    /// Since when the current waypoint has been held (its hold time).
    held_since: Option<u64>,
    /// The speed of the mission's waypoints (m/s; a SPEED item changes it).
    route_speed: f64,
    /// The heading held in the single-axis mode: the one on entering it (rad, Z-Y-X).
    held_heading: f64,
    /// Decisions and targets to publish.
    pub decisions: Vec<Decision>,
    /// Targets to publish.
    pub targets: Vec<Target>,
    /// Gain changes to publish.
    pub gains: Vec<Param>,
}

impl Commander {
    /// The commander of a run: the mission in command, armed unless on the ground.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            params: Params::of(sc),
            param_seq: 0,
            vehicle: Vehicle {
                position_loop: !matches!(sc.vehicle, VehicleConfig::QuadPlus(_)),
                manual: matches!(sc.vehicle, VehicleConfig::QuadPlus(_)),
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
            alive_ns: [None; 5],
            lost: false,
            fenced: false,
            cause: "commander",
            grounded_since: None,
            route: Vec::new(),
            current: 0,
            reached: 0,
            leg: Leg::Fly,
            landing_item: None,
            held_since: None,
            route_speed: sc.commander.speed_mps,
            held_heading: 0.0,
            decisions: Vec::new(),
            targets: Vec::new(),
            gains: Vec::new(),
        }
    }

    /// Whether any source may command the run (otherwise the commander is the mission's
    /// player only, as before it existed).
    pub fn open(&self) -> bool {
        !self.params.commander.accept.is_empty()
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
                // A gain's tick is not a target's.
                refusal::NONE if valid_from_ns > 0 && kind != request_kind::SET_PARAM => {
                    self.target.map_or(0, |t| t.seq)
                }
                _ => 0,
            },
            mission_count: self.route.len() as u32,
            mission_current: self.current,
            mission_reached: self.reached,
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
            .is_some_and(|a| t_ns <= a + self.params.commander.link_timeout_ns)
    }

    /// Whether `p` lies inside the geofence (or there is none).
    fn inside(&self, p: [f64; 3]) -> bool {
        self.params
            .commander
            .geofence
            .is_none_or(|(lo, hi, _)| (0..3).all(|i| (lo[i]..=hi[i]).contains(&p[i])))
    }

    /// A target from `t_ns + LEAD_NS` on.
    fn send(&mut self, t_ns: u64, kind: u32, pos: [f64; 3], yaw: f64, speed: f64) -> u64 {
        let t = Target {
            pos_g_m: pos,
            yaw_rad: yaw,
            speed_mps: speed,
            kind,
            ..Target::default()
        };
        self.send_target(t_ns, t)
    }

    /// Target `t` numbered and sent, from `t_ns + LEAD_NS` on.
    fn send_target(&mut self, t_ns: u64, mut t: Target) -> u64 {
        t.seq = self.target.map_or(1, |t| t.seq + 1);
        t.valid_from_ns = t_ns + LEAD_NS;
        t.header.sim_time_ns = t_ns;
        self.target = Some(t);
        self.targets.push(t);
        t.valid_from_ns
    }

    /// Gain `j` of the flight law set to `value` from `t_ns + LEAD_NS` on.
    fn send_gain(&mut self, t_ns: u64, j: usize, value: f64) -> u64 {
        self.param_seq += 1;
        let mut g = Param {
            valid_from_ns: t_ns + LEAD_NS,
            value,
            gain: j as u32,
            seq: self.param_seq,
            ..Param::default()
        };
        g.header.sim_time_ns = t_ns;
        self.gains.push(g);
        g.valid_from_ns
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
        let accepted = self
            .params
            .commander
            .accept
            .iter()
            .any(|s| s.wire() == r.source);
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
        if r.kind == K::SET_PARAM {
            // A parameter: no estimate needed, command not taken. A flight-law gain is
            // flown from a tick on, as a target is.
            let i = r.params[0];
            if !(i.is_finite() && i >= 0.0 && i.fract() == 0.0) {
                return Err(refusal::BAD_PARAMETER);
            }
            return match self.params.set(i as usize, r.params[1]) {
                Ok(Owner::Commander(_)) => Ok(0),
                Ok(Owner::Law(j)) => Ok(self.send_gain(t_ns, j, r.params[1])),
                Err(_) => Err(refusal::BAD_PARAMETER),
            };
        }
        match r.kind {
            K::MISSION_CLEAR => {
                self.route.clear();
                self.current = 0;
                self.reached = 0;
                if let (command_mode::AUTO, Some(e)) = (self.mode, e) {
                    return Ok(self.hold(e));
                }
                return Ok(0);
            }
            K::MISSION_ITEM => return self.append(r.params).map(|()| 0),
            K::MISSION_START if r.params[1] != 1.0 && self.mode != command_mode::AUTO => {
                // Only the current item set.
                self.current = self.item_index(r.params[0])?;
                return Ok(0);
            }
            K::MANUAL if !self.vehicle.manual => return Err(refusal::NO_MANUAL),
            K::ARM..=K::GOTO | K::MISSION_START | K::MANUAL => {}
            _ => return Err(refusal::UNKNOWN_REQUEST),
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
            K::TAKEOFF => {
                if !grounded {
                    return Err(refusal::IN_THE_AIR);
                }
                let alt = match p[0] {
                    a if a.is_nan() => self.params.commander.takeoff_altitude_m,
                    a if a.is_finite() && a > 0.0 && a <= 100.0 => a,
                    _ => return Err(refusal::BAD_PARAMETER),
                };
                if !self.inside([here[0], here[1], alt]) {
                    return Err(refusal::OUTSIDE_GEOFENCE);
                }
                self.mode = command_mode::TAKEOFF;
                let yaw = e.x[5];
                let speed = self.params.commander.climb_speed_mps;
                self.send(
                    t_ns,
                    target_kind::POSITION,
                    [here[0], here[1], alt],
                    yaw,
                    speed,
                )
            }
            K::LAND => self.land(t_ns, e),
            K::MANUAL => self.manual(t_ns, e, p)?,
            K::RETURN => {
                if !self.vehicle.position_loop {
                    return Err(refusal::NO_POSITION_LOOP);
                }
                self.return_home(e)
            }
            K::HOLD => self.hold(e),
            K::MISSION_START => {
                // (Every item was checked flyable by this vehicle as it came.)
                let i = self.item_index(p[0])?;
                self.current = i;
                self.reached = 0;
                self.route_speed = self.params.commander.speed_mps;
                // The speed items before the start hold from it.
                for it in &self.route[..self.current as usize] {
                    if it.action == mission_action::SPEED {
                        self.route_speed = it.speed;
                    }
                }
                self.landing_item = None;
                self.fly_item(e)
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
                if !self.inside(pos) {
                    return Err(refusal::OUTSIDE_GEOFENCE);
                }
                let yaw = if p[3].is_nan() { self.yaw(e) } else { p[3] };
                self.mode = command_mode::GOTO;
                let speed = self.params.commander.speed_mps;
                self.send(t_ns, target_kind::POSITION, pos, yaw, speed)
            }
        };
        self.holder = r.source;
        self.lost = false;
        self.grounded_since = None;
        if r.kind != K::MISSION_START {
            self.landing_item = None;
        }
        Ok(v)
    }

    /// Seed 003's manual (`p[0]` 0) or single-axis (1) mode at the sticks `p[1..5]`
    /// ([`request_kind::MANUAL`]); the tick its target holds from.
    fn manual(&mut self, t_ns: u64, e: &EstimatedState, p: [f64; 7]) -> Result<u64, u32> {
        let sticks = [p[1], p[2], p[3], p[4]];
        let in_range = |v: f64| (-1000.0..=1000.0).contains(&v);
        if !(matches!(p[0], 0.0 | 1.0) && sticks.iter().all(|&v| in_range(v))) {
            return Err(refusal::BAD_PARAMETER);
        }
        let here = [e.x[0], e.x[1], e.x[2]];
        let [x, y, z, r] = sticks;
        if p[0] == 0.0 {
            self.mode = command_mode::MANUAL;
            let t = Target {
                pos_g_m: here,
                yaw_rad: e.x[5],
                kind: target_kind::MANUAL,
                throttle_pct: manual_throttles(sticks),
                ..Target::default()
            };
            return Ok(self.send_target(t_ns, t));
        }
        // The single-axis mode. The heading held is the one on entering it.
        let previous = self
            .target
            .filter(|t| t.kind == target_kind::ATTITUDE && self.mode == command_mode::ATTITUDE);
        if previous.is_none() {
            let euler = vehicle::Vector3::new(e.x[3], e.x[4], e.x[5]);
            self.held_heading = vehicle::rotation::zyx_of_123(&euler)[2];
        }
        let climb = ((z - 500.0).abs() - THRUST_DEAD_BAND) / (500.0 - THRUST_DEAD_BAND);
        let (alt, speed) = match z - 500.0 {
            d if d > THRUST_DEAD_BAND => {
                let top = self
                    .params
                    .commander
                    .geofence
                    .map_or(100.0, |(_, hi, _)| hi[2]);
                (top, self.params.commander.climb_speed_mps * climb.min(1.0))
            }
            d if d < -THRUST_DEAD_BAND => (
                -0.2,
                self.params.commander.descent_speed_mps * climb.min(1.0),
            ),
            // In the dead band the altitude held: the one held already, else where it is.
            _ => match previous {
                Some(t) if t.speed_mps == 0.0 => (t.pos_g_m[2], 0.0),
                _ => (here[2], 0.0),
            },
        };
        self.mode = command_mode::ATTITUDE;
        let t = Target {
            pos_g_m: [here[0], here[1], alt],
            roll_rad: y / 1000.0 * MAX_TILT_RAD,
            pitch_rad: x / 1000.0 * MAX_TILT_RAD,
            yaw_rad: self.held_heading - r / 1000.0 * MAX_TURN_RAD,
            speed_mps: speed,
            kind: target_kind::ATTITUDE,
            ..Target::default()
        };
        Ok(self.send_target(t_ns, t))
    }

    /// Appends an item to the uploaded mission (MISSION_ITEM's parameters), checked.
    /// The uploaded mission's item number `i` (a request's parameter), or its refusal.
    fn item_index(&self, i: f64) -> Result<u32, u32> {
        if i >= 0.0 && i.fract() == 0.0 && (i as usize) < self.route.len() {
            Ok(i as u32)
        } else {
            Err(refusal::NO_MISSION_ITEM)
        }
    }

    fn append(&mut self, p: [f64; 7]) -> Result<(), u32> {
        use mission_action as A;
        let bad = Err(refusal::BAD_PARAMETER);
        if p[0] != self.route.len() as f64 || self.route.len() >= MAX_MISSION_ITEMS {
            return bad;
        }
        let action = p[1];
        if !(action >= 0.0 && (action as usize) < A::NAMES.len() && action.fract() == 0.0) {
            return bad;
        }
        let action = action as u32;
        let pos = [p[2], p[3], p[4]];
        let finite = |v: f64| v.is_finite() && v.abs() < 1e4;
        let nan_or_finite = |v: f64| v.is_nan() || finite(v);
        if !nan_or_finite(p[5]) {
            return bad;
        }
        let needs_position = match action {
            A::WAYPOINT => {
                // A waypoint without a horizontal position: its height where the vehicle
                // is (an altitude item, what a vehicle without a position loop flies).
                let here = p[2].is_nan() && p[3].is_nan();
                let hold = p[6].is_nan() || (0.0..=3600.0).contains(&p[6]);
                if !((here || (finite(p[2]) && finite(p[3]))) && finite(p[4]) && hold) {
                    return bad;
                }
                !here
            }
            A::TAKEOFF => {
                if !(p[4].is_finite() && p[4] > 0.0 && p[4] <= 100.0) {
                    return bad;
                }
                false
            }
            A::LAND => {
                if !(nan_or_finite(p[2]) && nan_or_finite(p[3]) && p[2].is_nan() == p[3].is_nan()) {
                    return bad;
                }
                !p[2].is_nan()
            }
            A::RETURN => true,
            _ => {
                if !(p[6].is_finite() && p[6] > 0.0 && p[6] <= 50.0) {
                    return bad;
                }
                false
            }
        };
        if needs_position && !self.vehicle.position_loop {
            return Err(refusal::NO_POSITION_LOOP);
        }
        let fenced = match action {
            A::WAYPOINT if pos[0].is_nan() => self
                .params
                .commander
                .geofence
                .is_some_and(|(lo, hi, _)| !(lo[2]..=hi[2]).contains(&pos[2])),
            A::WAYPOINT => !self.inside(pos),
            A::TAKEOFF => self
                .params
                .commander
                .geofence
                .is_some_and(|(lo, hi, _)| !(lo[2]..=hi[2]).contains(&p[4])),
            A::LAND if !p[2].is_nan() => self
                .params
                .commander
                .geofence
                .is_some_and(|(lo, hi, _)| !(0..2).all(|i| (lo[i]..=hi[i]).contains(&pos[i]))),
            _ => false,
        };
        if fenced {
            return Err(refusal::OUTSIDE_GEOFENCE);
        }
        self.route.push(Item {
            action,
            pos,
            yaw: p[5],
            speed: p[6],
            hold_ns: match action {
                A::WAYPOINT if p[6] > 0.0 => (p[6] * 1e9).round() as u64,
                _ => 0,
            },
        });
        Ok(())
    }

    /// Flies the current item of the uploaded mission from the estimate `e` (speed items
    /// passed at once; past the last item, a hold); the tick its target holds from.
    fn fly_item(&mut self, e: &EstimatedState) -> u64 {
        self.held_since = None;
        use mission_action as A;
        let t_ns = e.header.sim_time_ns;
        let here = [e.x[0], e.x[1], e.x[2]];
        while let Some(it) = self.route.get(self.current as usize) {
            if it.action != A::SPEED {
                break;
            }
            self.route_speed = it.speed;
            self.reached = self.current + 1;
            self.current += 1;
        }
        let Some(&it) = self.route.get(self.current as usize) else {
            // Past the end (a speed item last): hold at the last item.
            self.current = self.route.len().saturating_sub(1) as u32;
            return self.hold(e);
        };
        let yaw = if it.yaw.is_nan() { self.yaw(e) } else { it.yaw };
        self.mode = command_mode::AUTO;
        self.leg = Leg::Fly;
        match it.action {
            A::WAYPOINT if !on_ground(e) => {
                let speed = self.route_speed;
                let pos = over(it.pos, here);
                self.send(t_ns, target_kind::POSITION, pos, yaw, speed)
            }
            A::WAYPOINT | A::TAKEOFF => {
                // A take-off, or a waypoint from the ground: a climb where the vehicle is
                // first.
                if it.action == A::WAYPOINT {
                    self.leg = Leg::Climb;
                }
                let speed = self.params.commander.climb_speed_mps;
                self.send(
                    t_ns,
                    target_kind::POSITION,
                    [here[0], here[1], it.pos[2]],
                    yaw,
                    speed,
                )
            }
            A::LAND if !it.pos[0].is_nan() => {
                self.leg = Leg::Over;
                let speed = self.route_speed;
                self.send(
                    t_ns,
                    target_kind::POSITION,
                    [it.pos[0], it.pos[1], here[2]],
                    yaw,
                    speed,
                )
            }
            A::LAND => {
                self.landing_item = Some(self.current);
                self.land(t_ns, e)
            }
            _ => {
                // RETURN.
                self.landing_item = Some(self.current);
                self.return_home(e)
            }
        }
    }

    /// In [`command_mode::AUTO`]: the current item's leg arrived, the next one flown; the
    /// own decision to publish, if any.
    fn advance(&mut self, e: &EstimatedState) -> Option<(u32, u64)> {
        let here = [e.x[0], e.x[1], e.x[2]];
        let target = self.target?;
        if self.off(target.pos_g_m, here) >= self.params.commander.acceptance_radius_m {
            return None;
        }
        match self.leg {
            Leg::Climb => {
                let it = self.route[self.current as usize];
                self.leg = Leg::Fly;
                let yaw = self.yaw(e);
                let speed = self.route_speed;
                // An altitude item over where the climb began.
                let pos = over(it.pos, target.pos_g_m);
                let v = self.send(e.header.sim_time_ns, target_kind::POSITION, pos, yaw, speed);
                Some((request_kind::MISSION_START, v))
            }
            Leg::Over => {
                self.landing_item = Some(self.current);
                let it = self.route[self.current as usize];
                let v = self.land_at(e.header.sim_time_ns, e, [it.pos[0], it.pos[1]]);
                Some((request_kind::LAND, v))
            }
            Leg::Fly => {
                // Reached; a waypoint's hold time from then before the next item.
                let t_ns = e.header.sim_time_ns;
                let hold_ns = self.route[self.current as usize].hold_ns;
                let newly = self.reached <= self.current;
                self.reached = self.current + 1;
                if hold_ns > 0 {
                    let since = *self.held_since.get_or_insert(t_ns);
                    if newly {
                        return Some((request_kind::MISSION_START, 0));
                    }
                    if t_ns - since < hold_ns {
                        return None;
                    }
                }
                self.held_since = None;
                if (self.current as usize) + 1 < self.route.len() {
                    self.current += 1;
                    let v = self.fly_item(e);
                    let kind = match self.mode {
                        command_mode::AUTO => request_kind::MISSION_START,
                        command_mode::LAND => request_kind::LAND,
                        command_mode::RETURN => request_kind::RETURN,
                        _ => request_kind::HOLD,
                    };
                    Some((kind, v))
                } else {
                    // The last item reached: hold there.
                    Some((request_kind::HOLD, self.hold(e)))
                }
            }
        }
    }

    /// How far `here` is from target position `to` (m): the distance, or for a vehicle
    /// without a horizontal position loop (the "+" quad, which drifts) the height apart.
    fn off(&self, to: [f64; 3], here: [f64; 3]) -> f64 {
        if self.vehicle.position_loop {
            (0..3)
                .map(|i| (to[i] - here[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        } else {
            (to[2] - here[2]).abs()
        }
    }

    fn disarm(&mut self, t_ns: u64, here: [f64; 3]) -> u64 {
        self.armed = false;
        self.mode = command_mode::DISARMED;
        self.send(t_ns, target_kind::IDLE, here, 0.0, 0.0)
    }

    /// Holds where the estimate `e` is, at the heading commanded.
    fn hold(&mut self, e: &EstimatedState) -> u64 {
        self.mode = command_mode::HOLD;
        let yaw = self.yaw(e);
        let here = [e.x[0], e.x[1], e.x[2]];
        self.send(e.header.sim_time_ns, target_kind::POSITION, here, yaw, 0.0)
    }

    /// Flies back over the launch position at the current altitude (a landing follows on
    /// arrival, [`Commander::tick`]).
    fn return_home(&mut self, e: &EstimatedState) -> u64 {
        let home = self.launch.unwrap_or([0.0; 3]);
        self.mode = command_mode::RETURN;
        let yaw = self.yaw(e);
        let speed = self.params.commander.speed_mps;
        let to = [home[0], home[1], e.x[2]];
        self.send(e.header.sim_time_ns, target_kind::POSITION, to, yaw, speed)
    }

    fn land(&mut self, t_ns: u64, e: &EstimatedState) -> u64 {
        self.land_at(t_ns, e, [e.x[0], e.x[1]])
    }

    /// A landing at `xy` (ground frame, m), straight down from about there.
    fn land_at(&mut self, t_ns: u64, e: &EstimatedState, xy: [f64; 2]) -> u64 {
        self.mode = command_mode::LAND;
        self.grounded_since = None;
        let yaw = self.yaw(e);
        let speed = self.params.commander.descent_speed_mps;
        // Below the ground: the descent goes on at its speed until the vehicle sits on it.
        self.send(
            t_ns,
            target_kind::POSITION,
            [xy[0], xy[1], -0.2],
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
        let arrived = self
            .target
            .is_some_and(|t| self.off(t.pos_g_m, here) < ARRIVED_M);
        let own = |c: &Self, kind: u32, v: u64| {
            c.decision(t_ns, command_source::COMMANDER, 0, kind, refusal::NONE, v)
        };
        self.cause = "commander";
        match self.mode {
            command_mode::TAKEOFF if arrived => {
                self.mode = command_mode::HOLD;
                self.decisions.push(own(self, request_kind::HOLD, 0));
            }
            command_mode::RETURN if arrived => {
                let v = self.land(t_ns, e);
                self.decisions.push(own(self, request_kind::LAND, v));
            }
            command_mode::AUTO => {
                if let Some((kind, v)) = self.advance(e) {
                    self.decisions.push(own(self, kind, v));
                }
            }
            command_mode::LAND => {
                if on_ground(e) {
                    let since = *self.grounded_since.get_or_insert(t_ns);
                    if t_ns >= since + LANDED_NS {
                        if let Some(i) = self.landing_item.take() {
                            self.reached = i + 1;
                        }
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
            self.cause = "link lost";
            let action = self.params.commander.link_lost;
            self.fail_safe(action, e);
        }
        if let Some((lo, hi, action)) = self.params.commander.geofence {
            let outside = (0..3).any(|i| here[i] < lo[i] || here[i] > hi[i]);
            if outside && self.armed && !self.fenced && !on_ground(e) {
                self.fenced = true;
                self.cause = "geofence";
                self.fail_safe(action, e);
            }
            self.fenced &= outside;
        }
    }

    /// A failsafe's `action` at estimate `e`, as the commander's own decision (on the ground
    /// every action disarms).
    fn fail_safe(&mut self, action: FailsafeAction, e: &EstimatedState) {
        let t_ns = e.header.sim_time_ns;
        self.landing_item = None;
        let here = [e.x[0], e.x[1], e.x[2]];
        let (kind, v) = match action {
            _ if on_ground(e) && self.mode != command_mode::LAND => {
                (request_kind::DISARM, self.disarm(t_ns, here))
            }
            FailsafeAction::Land => (request_kind::LAND, self.land(t_ns, e)),
            FailsafeAction::Hold => (request_kind::HOLD, self.hold(e)),
            FailsafeAction::Return if self.vehicle.position_loop => {
                (request_kind::RETURN, self.return_home(e))
            }
            FailsafeAction::Return => (request_kind::LAND, self.land(t_ns, e)),
            FailsafeAction::MotorsOff => (request_kind::DISARM, self.disarm(t_ns, here)),
        };
        let d = self.decision(t_ns, command_source::COMMANDER, 0, kind, refusal::NONE, v);
        self.decisions.push(d);
    }

    /// Why the commander made its newest own move: "link lost", "geofence", "commander".
    pub fn cause(&self) -> &'static str {
        self.cause
    }
}

/// On the ground, as the estimate says.
pub fn on_ground(e: &EstimatedState) -> bool {
    let v = (e.x[6].powi(2) + e.x[7].powi(2) + e.x[8].powi(2)).sqrt();
    e.x[2] < GROUND_HEIGHT_M && v < GROUND_SPEED_MPS
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Request;
    use std::path::Path;

    fn scenario() -> Scenario {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        Scenario::load(&dir.join("mavlink-tilt-quad.toml")).expect("a shipped scenario")
    }

    fn estimate(t_s: f64, pos: [f64; 3]) -> EstimatedState {
        let mut e = EstimatedState::default();
        e.header.sim_time_ns = (t_s * 1e9).round() as u64;
        e.x[..3].copy_from_slice(&pos);
        e
    }

    /// Request `kind` of the ground link with `params`, decided at `e`: its refusal.
    fn request(
        c: &mut Commander,
        seq: u32,
        kind: u32,
        params: [f64; 7],
        e: &EstimatedState,
    ) -> u32 {
        let r = Request {
            source: command_source::MAVLINK,
            seq,
            kind,
            params,
            ..Request::default()
        };
        c.request(&r, Some(e), true);
        let d = c.decisions.pop().expect("a decision");
        assert_eq!((d.seq, d.kind), (seq, kind));
        d.refusal
    }

    /// A request whose first four parameters are `p0` (the rest NaN).
    fn ask(c: &mut Commander, seq: u32, kind: u32, p0: [f64; 4], e: &EstimatedState) -> u32 {
        let mut params = [f64::NAN; 7];
        params[..4].copy_from_slice(&p0);
        request(c, seq, kind, params, e)
    }

    fn beat(c: &mut Commander, e: &EstimatedState) {
        let r = Request {
            source: command_source::MAVLINK,
            kind: request_kind::LINK_ALIVE,
            ..Request::default()
        };
        c.request(&r, Some(e), true);
    }

    const NAN4: [f64; 4] = [f64::NAN; 4];

    /// Arm on the ground only, once; take off only armed and from the ground; disarm only
    /// on the ground unless forced; a refused request changes nothing.
    #[test]
    fn requests_are_refused_in_the_wrong_state_with_their_reason() {
        let mut c = Commander::new(&scenario());
        let ground = estimate(1.0, [0.0; 3]);
        let air = estimate(5.0, [0.0, 0.0, 1.0]);
        beat(&mut c, &ground);
        assert_eq!(
            ask(&mut c, 1, request_kind::TAKEOFF, NAN4, &ground),
            refusal::NOT_ARMED
        );
        assert_eq!(
            ask(&mut c, 2, request_kind::ARM, NAN4, &air),
            refusal::NOT_ON_GROUND
        );
        let r = Request {
            source: command_source::MAVLINK,
            seq: 3,
            kind: request_kind::ARM,
            ..Request::default()
        };
        c.request(&r, Some(&ground), false);
        assert_eq!(
            c.decisions.pop().map(|d| d.refusal),
            Some(refusal::ESTIMATOR_UNHEALTHY)
        );
        assert!(c.targets.is_empty(), "nothing sent for refusals");
        assert_eq!(
            ask(&mut c, 4, request_kind::ARM, NAN4, &ground),
            refusal::NONE
        );
        assert_eq!(
            ask(&mut c, 5, request_kind::ARM, NAN4, &ground),
            refusal::ALREADY_ARMED
        );
        let bad = [0.0, f64::NAN, f64::NAN, f64::NAN];
        assert_eq!(
            ask(&mut c, 6, request_kind::TAKEOFF, bad, &ground),
            refusal::BAD_PARAMETER
        );
        assert_eq!(
            ask(&mut c, 7, request_kind::TAKEOFF, NAN4, &ground),
            refusal::NONE
        );
        let t = c.targets.last().expect("the take-off's target");
        // The scenario's 1 m at 0.5 m/s, from the tick 5 ms after the estimate.
        assert_eq!((t.pos_g_m[2], t.speed_mps), (1.0, 0.5));
        assert_eq!(t.valid_from_ns, 1_000_000_000 + LEAD_NS);
        assert_eq!(
            ask(&mut c, 8, request_kind::TAKEOFF, NAN4, &air),
            refusal::IN_THE_AIR
        );
        assert_eq!(
            ask(&mut c, 9, request_kind::DISARM, NAN4, &air),
            refusal::NOT_ON_GROUND
        );
        let force = [FORCE_DISARM, f64::NAN, f64::NAN, f64::NAN];
        assert_eq!(
            ask(&mut c, 10, request_kind::DISARM, force, &air),
            refusal::NONE
        );
        assert_eq!(c.targets.last().map(|t| t.kind), Some(target_kind::IDLE));
        // A source the scenario does not accept.
        let mut closed = Commander::new(&Scenario {
            commander: scenario::commander::CommanderConfig::default(),
            ..scenario()
        });
        assert_eq!(
            ask(&mut closed, 1, request_kind::ARM, NAN4, &ground),
            refusal::SOURCE_NOT_ACCEPTED
        );
    }

    /// The take-off reached becomes a hold; a landing on the ground for 1 s disarms.
    #[test]
    fn the_commander_holds_after_the_take_off_and_disarms_after_the_landing() {
        let mut c = Commander::new(&scenario());
        let mut t = 1.0;
        let mut tick = |c: &mut Commander, pos: [f64; 3]| {
            let e = estimate(t, pos);
            beat(c, &e);
            c.tick(&e);
            t += 0.1;
            e
        };
        let e = tick(&mut c, [0.0; 3]);
        ask(&mut c, 1, request_kind::ARM, NAN4, &e);
        ask(&mut c, 2, request_kind::TAKEOFF, NAN4, &e);
        tick(&mut c, [0.0, 0.0, 0.5]);
        assert_eq!(c.mode, command_mode::TAKEOFF);
        tick(&mut c, [0.0, 0.0, 0.97]);
        assert_eq!(c.mode, command_mode::HOLD);
        let e = tick(&mut c, [0.0, 0.0, 1.0]);
        assert_eq!(ask(&mut c, 3, request_kind::LAND, NAN4, &e), refusal::NONE);
        for _ in 0..10 {
            tick(&mut c, [0.0, 0.0, 0.01]);
        }
        assert!(c.armed, "on the ground 0.9 s: still armed");
        tick(&mut c, [0.0, 0.0, 0.01]);
        tick(&mut c, [0.0, 0.0, 0.01]);
        assert!(!c.armed, "disarmed after 1 s on the ground");
        assert_eq!(c.mode, command_mode::DISARMED);
        assert_eq!(c.targets.last().map(|t| t.kind), Some(target_kind::IDLE));
    }

    /// The link lost for longer than its timeout (3 s) in the air: the scenario's action
    /// (land) once, not before; the connection check stops with it.
    #[test]
    fn a_lost_link_lands_the_vehicle_after_its_timeout() {
        let mut c = Commander::new(&scenario());
        let ground = estimate(1.0, [0.0; 3]);
        beat(&mut c, &ground);
        ask(&mut c, 1, request_kind::ARM, NAN4, &ground);
        ask(&mut c, 2, request_kind::TAKEOFF, NAN4, &ground);
        assert!(c.checks_alive(1_000_000_000));
        c.tick(&estimate(4.0, [0.0, 0.0, 0.5]));
        assert_eq!(
            c.mode,
            command_mode::TAKEOFF,
            "3 s after the last beat: not yet"
        );
        c.tick(&estimate(4.001, [0.0, 0.0, 0.5]));
        assert_eq!(c.mode, command_mode::LAND);
        assert!(!c.checks_alive(4_001_000_000));
        let d = c.decisions.last().expect("the failsafe's decision");
        assert_eq!(
            (d.source, d.kind),
            (command_source::COMMANDER, request_kind::LAND)
        );
        assert_eq!(c.cause(), "link lost");
        let n = c.decisions.len();
        c.tick(&estimate(4.1, [0.0, 0.0, 0.9]));
        assert_eq!(c.decisions.len(), n, "once");
    }

    /// A parameter set takes effect on the next request that uses it: a take-off after
    /// MIS_TAKEOFF_ALT = 1.5 climbs to 1.5 m; a value out of range is refused.
    #[test]
    fn a_parameter_set_takes_effect_on_the_next_take_off() {
        let mut c = Commander::new(&scenario());
        let ground = estimate(1.0, [0.0; 3]);
        beat(&mut c, &ground);
        let set = |v: f64| [0.0, v, f64::NAN, f64::NAN];
        assert_eq!(
            ask(&mut c, 1, request_kind::SET_PARAM, set(1.5), &ground),
            refusal::NONE
        );
        assert_eq!(
            ask(&mut c, 2, request_kind::SET_PARAM, set(-1.0), &ground),
            refusal::BAD_PARAMETER
        );
        ask(&mut c, 3, request_kind::ARM, NAN4, &ground);
        ask(&mut c, 4, request_kind::TAKEOFF, NAN4, &ground);
        assert_eq!(c.targets.last().map(|t| t.pos_g_m[2]), Some(1.5));
    }

    /// A flight-law gain (the tilt-quad's k3, after the commander's parameters) is sent to
    /// the controller from its tick, numbered, and the decision carries that tick and no
    /// target; out of range it is refused and nothing is sent.
    #[test]
    fn a_gain_set_is_sent_from_its_tick() {
        let mut c = Commander::new(&scenario());
        let e = estimate(2.0, [0.0; 3]);
        beat(&mut c, &e);
        let k3 = (scenario::commander::PARAMS.len() + 2) as f64;
        let set = |v: f64| [k3, v, f64::NAN, f64::NAN];
        assert_eq!(
            ask(&mut c, 1, request_kind::SET_PARAM, set(-4.0), &e),
            refusal::BAD_PARAMETER
        );
        assert!(c.gains.is_empty());
        let r = Request {
            source: command_source::MAVLINK,
            seq: 2,
            kind: request_kind::SET_PARAM,
            params: [k3, 4.0, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN],
            ..Request::default()
        };
        c.request(&r, Some(&e), true);
        let d = c.decisions.pop().expect("decided");
        assert_eq!(
            ask(
                &mut c,
                3,
                request_kind::SET_PARAM,
                [k3 + 2.0, 1.0, f64::NAN, f64::NAN],
                &e
            ),
            refusal::BAD_PARAMETER,
            "no fifth gain"
        );
        let g = c.gains[0];
        assert_eq!((g.gain, g.value, g.seq, c.gains.len()), (2, 4.0, 1, 1));
        assert_eq!(g.valid_from_ns, 2_000_000_000 + LEAD_NS);
        assert_eq!(
            (d.refusal, d.valid_from_ns, d.target_seq),
            (0, g.valid_from_ns, 0)
        );
        assert!(c.targets.is_empty());
    }

    /// A target outside the geofence is refused; leaving the box flies its action once.
    #[test]
    fn the_geofence_refuses_targets_outside_it_and_holds_a_vehicle_that_leaves_it() {
        let mut sc = scenario();
        sc.commander.geofence = Some(([-1.0, -1.0, -1.0], [1.0, 1.0, 2.0], FailsafeAction::Hold));
        let mut c = Commander::new(&sc);
        let ground = estimate(1.0, [0.0; 3]);
        beat(&mut c, &ground);
        ask(&mut c, 1, request_kind::ARM, NAN4, &ground);
        ask(&mut c, 2, request_kind::TAKEOFF, NAN4, &ground);
        let air = estimate(2.0, [0.0, 0.0, 1.0]);
        beat(&mut c, &air);
        let out = [3.0, 0.0, 1.0, f64::NAN];
        assert_eq!(
            ask(&mut c, 3, request_kind::GOTO, out, &air),
            refusal::OUTSIDE_GEOFENCE
        );
        assert_eq!(
            ask(&mut c, 4, request_kind::GOTO, [0.9, 0.0, 1.0, 0.0], &air),
            refusal::NONE
        );
        c.tick(&estimate(2.5, [1.05, 0.0, 1.0]));
        assert_eq!(c.mode, command_mode::HOLD);
        assert_eq!(c.cause(), "geofence");
        let hold = c.targets.last().expect("the hold");
        assert_eq!(hold.pos_g_m, [1.05, 0.0, 1.0]);
        let n = c.decisions.len();
        c.tick(&estimate(2.6, [1.06, 0.0, 1.0]));
        assert_eq!(c.decisions.len(), n, "once while outside");
    }

    fn item(c: &mut Commander, seq: u32, p: [f64; 7], e: &EstimatedState) -> u32 {
        request(c, seq, request_kind::MISSION_ITEM, p, e)
    }

    const N: f64 = f64::NAN;

    /// An uploaded mission flown from the ground: a take-off, a speed, two waypoints, a
    /// landing elsewhere; each item reached in turn (the speed at once), the landing
    /// reached once disarmed, and each target where its item says.
    #[test]
    fn an_uploaded_mission_flies_its_items_in_turn_and_lands() {
        use mission_action as A;
        let mut c = Commander::new(&scenario());
        let ground = estimate(1.0, [0.0; 3]);
        beat(&mut c, &ground);
        let items = [
            [0.0, A::TAKEOFF as f64, N, N, 1.0, N, N],
            [1.0, A::SPEED as f64, N, N, N, N, 0.5],
            [2.0, A::WAYPOINT as f64, 1.0, 0.0, 1.0, N, N],
            [3.0, A::WAYPOINT as f64, 1.0, 1.0, 1.5, 0.3, N],
            [4.0, A::LAND as f64, 0.0, 1.0, N, N, N],
        ];
        assert_eq!(
            ask(&mut c, 1, request_kind::MISSION_CLEAR, NAN4, &ground),
            refusal::NONE
        );
        for (i, p) in items.iter().enumerate() {
            assert_eq!(
                item(&mut c, 2 + i as u32, *p, &ground),
                refusal::NONE,
                "item {i}"
            );
        }
        assert_eq!(
            c.holder,
            command_source::MISSION,
            "an upload takes no command"
        );
        let start = [0.0, 1.0, N, N];
        assert_eq!(
            ask(&mut c, 10, request_kind::MISSION_START, start, &ground),
            refusal::NOT_ARMED
        );
        ask(&mut c, 11, request_kind::ARM, NAN4, &ground);
        assert_eq!(
            ask(&mut c, 12, request_kind::MISSION_START, start, &ground),
            refusal::NONE
        );
        assert_eq!(c.mode, command_mode::AUTO);
        let target = |c: &Commander| {
            let t = c.targets.last().expect("a target");
            (t.pos_g_m, t.speed_mps)
        };
        assert_eq!(target(&c), ([0.0, 0.0, 1.0], 0.5), "the climb");
        // The vehicle sits where the newest target is, each tick.
        let mut t = 2.0;
        let mut fly = |c: &mut Commander, pos: [f64; 3]| {
            let e = estimate(t, pos);
            beat(c, &e);
            c.tick(&e);
            t += 0.1;
            c.decisions.last().copied()
        };
        fly(&mut c, [0.0, 0.0, 0.5]);
        assert_eq!((c.current, c.reached), (0, 0));
        let d = fly(&mut c, [0.0, 0.0, 0.9]).expect("the take-off reached");
        // Reached within 0.15 m; the speed item passed at once.
        assert_eq!(
            (d.mission_current, d.mission_reached, d.mission_count),
            (2, 2, 5)
        );
        assert_eq!(target(&c), ([1.0, 0.0, 1.0], 0.5));
        fly(&mut c, [0.5, 0.0, 1.0]);
        assert_eq!(c.current, 2);
        fly(&mut c, [0.9, 0.0, 1.0]);
        assert_eq!((c.current, c.reached), (3, 3));
        assert_eq!(target(&c), ([1.0, 1.0, 1.5], 0.5));
        assert_eq!(c.targets.last().map(|t| t.yaw_rad), Some(0.3));
        fly(&mut c, [1.0, 1.0, 1.5]);
        // Over the landing's position at the height flown, then down.
        assert_eq!((c.current, c.reached), (4, 4));
        assert_eq!(target(&c), ([0.0, 1.0, 1.5], 0.5));
        fly(&mut c, [0.1, 1.0, 1.5]);
        assert_eq!(c.mode, command_mode::LAND);
        assert_eq!(
            target(&c).0,
            [0.0, 1.0, -0.2],
            "down onto the item's position, not where it arrived"
        );
        assert_eq!(c.reached, 4, "a landing is reached once landed");
        for _ in 0..12 {
            fly(&mut c, [0.0, 1.0, 0.0]);
        }
        assert!(!c.armed);
        assert_eq!((c.current, c.reached), (4, 5));
        assert_eq!(c.decisions.last().map(|d| d.mission_reached), Some(5));
    }

    /// A waypoint with a hold time (MAVLink's param 1): reached, it says so (a decision
    /// with the item counted and still current, its target kept) and holds there for its
    /// time, then flies on; a bad hold time is refused.
    #[test]
    fn a_waypoint_is_held_for_its_hold_time_before_the_next_item() {
        use mission_action as A;
        let mut c = Commander::new(&scenario());
        let ground = estimate(1.0, [0.0; 3]);
        beat(&mut c, &ground);
        ask(&mut c, 1, request_kind::MISSION_CLEAR, NAN4, &ground);
        let bad = [0.0, A::WAYPOINT as f64, 1.0, 0.0, 1.0, N, -1.0];
        assert_eq!(item(&mut c, 2, bad, &ground), refusal::BAD_PARAMETER);
        let items = [
            [0.0, A::WAYPOINT as f64, 1.0, 0.0, 1.0, N, 1.0],
            [1.0, A::WAYPOINT as f64, 1.0, 1.0, 1.0, N, N],
        ];
        for (i, p) in items.iter().enumerate() {
            assert_eq!(item(&mut c, 3 + i as u32, *p, &ground), refusal::NONE);
        }
        ask(&mut c, 5, request_kind::ARM, NAN4, &ground);
        let start = [0.0, 1.0, N, N];
        assert_eq!(
            ask(&mut c, 6, request_kind::MISSION_START, start, &ground),
            refusal::NONE
        );
        let mut t = 2.0;
        let mut fly = |c: &mut Commander, pos: [f64; 3]| {
            let e = estimate(t, pos);
            beat(c, &e);
            c.tick(&e);
            t += 0.1;
        };
        // The climb from the ground, then the waypoint.
        fly(&mut c, [0.0, 0.0, 1.0]);
        assert_eq!(c.targets.last().map(|t| t.pos_g_m), Some([1.0, 0.0, 1.0]));
        let n = c.decisions.len();
        fly(&mut c, [1.0, 0.0, 1.0]);
        let d = c.decisions.last().copied().expect("a decision");
        assert_eq!(c.decisions.len(), n + 1, "reached, once");
        assert_eq!((d.mission_current, d.mission_reached), (0, 1), "{d:?}");
        assert_eq!(c.targets.last().map(|t| t.pos_g_m), Some([1.0, 0.0, 1.0]));
        // Held for 1 s (0.1 s a tick): nine more ticks there, then the next item.
        for _ in 0..9 {
            fly(&mut c, [1.0, 0.0, 1.0]);
            assert_eq!(c.current, 0);
        }
        assert_eq!(c.decisions.len(), n + 1, "nothing while held");
        fly(&mut c, [1.0, 0.0, 1.0]);
        assert_eq!(c.current, 1, "flying on after the hold");
        assert_eq!(c.targets.last().map(|t| t.pos_g_m), Some([1.0, 1.0, 1.0]));
    }

    /// Items out of order, not finite, outside the geofence, or with a position for a
    /// vehicle without a position loop are refused; a start past the end too; a waypoint
    /// first from the ground climbs first; the last waypoint reached holds there.
    #[test]
    fn bad_mission_items_are_refused_and_the_last_waypoint_holds() {
        use mission_action as A;
        let mut sc = scenario();
        sc.commander.geofence = Some(([-5.0; 3], [5.0; 3], FailsafeAction::Hold));
        let mut c = Commander::new(&sc);
        let g = estimate(1.0, [0.0; 3]);
        beat(&mut c, &g);
        let wp = |i: f64, x: f64| [i, A::WAYPOINT as f64, x, 0.0, 1.0, N, N];
        assert_eq!(item(&mut c, 1, wp(1.0, 1.0), &g), refusal::BAD_PARAMETER);
        assert_eq!(item(&mut c, 2, wp(0.0, N), &g), refusal::BAD_PARAMETER);
        assert_eq!(item(&mut c, 3, wp(0.0, 6.0), &g), refusal::OUTSIDE_GEOFENCE);
        assert_eq!(
            item(&mut c, 4, [0.0, 9.0, N, N, N, N, N], &g),
            refusal::BAD_PARAMETER
        );
        assert_eq!(
            item(&mut c, 5, [0.0, A::SPEED as f64, N, N, N, N, 0.0], &g),
            refusal::BAD_PARAMETER
        );
        assert_eq!(item(&mut c, 6, wp(0.0, 2.0), &g), refusal::NONE);
        ask(&mut c, 7, request_kind::ARM, NAN4, &g);
        assert_eq!(
            ask(&mut c, 8, request_kind::MISSION_START, [1.0, 1.0, N, N], &g),
            refusal::NO_MISSION_ITEM
        );
        assert_eq!(
            ask(&mut c, 9, request_kind::MISSION_START, [0.0, 1.0, N, N], &g),
            refusal::NONE
        );
        assert_eq!(
            c.targets.last().map(|t| t.pos_g_m),
            Some([0.0, 0.0, 1.0]),
            "up first"
        );
        c.tick(&estimate(2.0, [0.0, 0.0, 0.95]));
        assert_eq!(
            c.targets.last().map(|t| t.pos_g_m),
            Some([2.0, 0.0, 1.0]),
            "then across"
        );
        c.tick(&estimate(3.0, [1.95, 0.0, 1.0]));
        assert_eq!((c.mode, c.reached), (command_mode::HOLD, 1));
        assert_eq!(c.targets.last().map(|t| t.pos_g_m), Some([1.95, 0.0, 1.0]));
        // The "+" quad: no waypoints.
        let plus = Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quad-plus-roll-step.toml"),
        )
        .expect("a shipped scenario");
        let mut p = Commander::new(&Scenario {
            commander: sc.commander.clone(),
            ..plus
        });
        assert_eq!(item(&mut p, 1, wp(0.0, 1.0), &g), refusal::NO_POSITION_LOOP);
        // An altitude item it takes (no horizontal position), and flies where it is,
        // reached by its height alone however far it drifted.
        let up = [0.0, 0.0, f64::NAN, f64::NAN, 1.0, f64::NAN, 0.0];
        assert_eq!(item(&mut p, 1, up, &g), refusal::NONE);
        // (Armed: this scenario starts in the air.)
        let air = estimate(2.0, [0.3, -0.2, 0.5]);
        beat(&mut p, &air);
        assert_eq!(
            ask(
                &mut p,
                3,
                request_kind::MISSION_START,
                [0.0, 1.0, f64::NAN, f64::NAN],
                &air
            ),
            refusal::NONE
        );
        assert_eq!(p.targets.last().map(|t| t.pos_g_m), Some([0.3, -0.2, 1.0]));
        p.tick(&estimate(3.0, [0.9, 0.4, 0.95]));
        assert_eq!(p.reached, 1, "reached by its height");
    }

    /// Seed 003's manual throttles from the sticks, checked on the "+" model's wrench (an
    /// independent computation): the thrust stick the collective, each other stick a torque
    /// about its own axis, of the sign MAVLink's sticks mean (FLU: a roll to the right
    /// is about +x, a nose down about +y, a clockwise yaw about -z).
    #[test]
    fn manual_sticks_make_the_torques_they_mean_on_the_plus_model() {
        use vehicle::quad_plus::model::wrench_of_speeds;
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let sc = Scenario::load(&dir.join("mavlink-quad-plus.toml")).expect("a shipped scenario");
        let VehicleConfig::QuadPlus(q) = &sc.vehicle else {
            panic!("a quad-plus")
        };
        let p = &q.params;
        let wrench =
            |sticks| wrench_of_speeds(p, &manual_throttles(sticks).map(|u| p.speed_of_throttle(u)));
        assert_eq!(manual_throttles([0.0, 0.0, 442.0, 0.0]), [44.2; 4]);
        assert_eq!(
            manual_throttles([0.0, 1000.0, 460.0, 0.0]),
            [46.0, 51.0, 46.0, 41.0]
        );
        let (t0, tau0) = wrench([0.0, 0.0, 460.0, 0.0]);
        assert!(tau0.norm() < 1e-12 && t0 > 0.0);
        for (sticks, axis, sign) in [
            ([0.0, 500.0, 460.0, 0.0], 0, 1.0),
            ([500.0, 0.0, 460.0, 0.0], 1, 1.0),
            ([0.0, 0.0, 460.0, 500.0], 2, -1.0),
        ] {
            let (_, tau) = wrench(sticks);
            // The throttle map and the square are not linear: a pair's change leaves a
            // drag torque of under 1 % of the torque meant (the seed's raw throttles).
            assert!(tau[axis] * sign > 0.01, "{sticks:?}: {tau}");
            for k in (0..3).filter(|&k| k != axis) {
                assert!(tau[k].abs() < 0.01 * tau[axis].abs(), "{sticks:?}: {tau}");
            }
        }
        assert_eq!(
            manual_throttles([-1000.0, 0.0, 20.0, -1000.0]),
            [2.0 + 5.0 - 5.0, 7.0, 0.0, 7.0]
        );
    }

    fn manual(c: &mut Commander, seq: u32, mode: f64, sticks: [f64; 4], e: &EstimatedState) -> u32 {
        let mut params = [f64::NAN; 7];
        params[0] = mode;
        params[1..5].copy_from_slice(&sticks);
        request(c, seq, request_kind::MANUAL, params, e)
    }

    /// The manual modes: refused on a vehicle without them and disarmed; on the "+" quad a
    /// manual target of the sticks' throttles, then the single-axis mode's attitude
    /// references (a half roll stick is 10 deg, seed 003's Fig. 8 step), its altitude held
    /// in the dead band, climbing at the climb speed at full thrust stick.
    #[test]
    fn the_manual_modes_fly_the_sticks_on_the_plus_quad_only() {
        let mut tilt = Commander::new(&scenario());
        let g = estimate(1.0, [0.0; 3]);
        beat(&mut tilt, &g);
        ask(&mut tilt, 1, request_kind::ARM, NAN4, &g);
        assert_eq!(
            manual(&mut tilt, 2, 0.0, [0.0, 0.0, 500.0, 0.0], &g),
            refusal::NO_MANUAL
        );
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let sc = Scenario::load(&dir.join("mavlink-quad-plus.toml")).expect("a shipped scenario");
        let mut c = Commander::new(&sc);
        beat(&mut c, &g);
        assert_eq!(
            manual(&mut c, 1, 0.0, [0.0, 0.0, 500.0, 0.0], &g),
            refusal::NOT_ARMED
        );
        ask(&mut c, 2, request_kind::ARM, NAN4, &g);
        assert_eq!(
            manual(&mut c, 3, 0.0, [0.0, 0.0, 1001.0, 0.0], &g),
            refusal::BAD_PARAMETER
        );
        assert_eq!(manual(&mut c, 4, 2.0, [0.0; 4], &g), refusal::BAD_PARAMETER);
        assert_eq!(
            manual(&mut c, 5, 0.0, [0.0, 200.0, 460.0, 0.0], &g),
            refusal::NONE
        );
        assert_eq!(c.mode, command_mode::MANUAL);
        let t = *c.targets.last().expect("a target");
        assert_eq!(
            (t.kind, t.throttle_pct),
            (target_kind::MANUAL, [46.0, 47.0, 46.0, 45.0])
        );
        let air = estimate(3.0, [0.0, 0.0, 0.8]);
        beat(&mut c, &air);
        assert_eq!(
            manual(&mut c, 6, 1.0, [0.0, 500.0, 500.0, 0.0], &air),
            refusal::NONE
        );
        assert_eq!(c.mode, command_mode::ATTITUDE);
        let t = *c.targets.last().expect("a target");
        assert_eq!(t.kind, target_kind::ATTITUDE);
        assert!((t.roll_rad - 10f64.to_radians()).abs() < 1e-12, "{t:?}");
        assert_eq!((t.pitch_rad, t.pos_g_m[2], t.speed_mps), (0.0, 0.8, 0.0));
        // The altitude held stays where it was held, wherever the vehicle drifts.
        let lower = estimate(3.5, [0.0, 0.0, 0.7]);
        beat(&mut c, &lower);
        manual(&mut c, 7, 1.0, [0.0, 0.0, 520.0, 0.0], &lower);
        assert_eq!(
            c.targets.last().map(|t| (t.pos_g_m[2], t.roll_rad)),
            Some((0.8, 0.0))
        );
        manual(&mut c, 8, 1.0, [0.0, 0.0, 1000.0, -1000.0], &lower);
        let t = *c.targets.last().expect("a target");
        assert_eq!(
            (t.speed_mps, t.yaw_rad),
            (sc.commander.climb_speed_mps, std::f64::consts::FRAC_PI_2)
        );
    }
}
