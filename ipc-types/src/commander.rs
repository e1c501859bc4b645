//! The commander's topics: the mission's setpoints, a trajectory's reference, the connection
//! check.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// `commander/setpoint`, on change: the output command y_bar = (r_bar, alpha_bar) of seed 000
/// eq. (18), effective from a simulated time.
///
/// The launcher publishes the whole mission before the plant starts; the controller applies
/// each item from `valid_from_ns` on, so a lockstep run is deterministic.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Setpoint.v1")]
pub struct Setpoint {
    /// Common header.
    pub header: Header,
    /// Simulated time from which this setpoint holds.
    pub valid_from_ns: u64,
    /// Commanded position r_bar, ground frame.
    pub pos_g_m: [f64; 3],
    /// Commanded attitude alpha_bar, Euler 1-2-3.
    pub euler_rad: [f64; 3],
    /// Index of this item in the mission.
    pub index: u32,
    /// Number of items in the mission.
    pub count: u32,
}
const _: () = assert!(size_of::<Setpoint>() == 96);

/// `commander/reference`, 1 kHz (trajectory-tracking vehicles): the reference in force at
/// the tick and the reference inputs the controller computed from it (seed 002 section
/// 4.1.1, with or without the drag terms as the scenario says).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Reference.v1")]
pub struct Reference {
    /// Common header; `sim_time_ns` is the tick the reference is for.
    pub header: Header,
    /// Position (m).
    pub pos_g_m: [f64; 3],
    /// Velocity (m/s).
    pub vel_g_mps: [f64; 3],
    /// Acceleration (m/s^2).
    pub acc_g_mps2: [f64; 3],
    /// Jerk (m/s^3).
    pub jerk_g_mps3: [f64; 3],
    /// Snap (m/s^4).
    pub snap_g_mps4: [f64; 3],
    /// Heading psi (rad), its rate (rad/s) and acceleration (rad/s^2).
    pub heading: [f64; 3],
    /// Reference orientation, unit quaternion `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
    /// Reference body rates (rad/s).
    pub omega_b_radps: [f64; 3],
    /// Reference angular accelerations (rad/s^2).
    pub omega_dot_b_radps2: [f64; 3],
    /// Mass-normalised collective thrust c (m/s^2).
    pub thrust_mps2: f64,
    /// The thrust command the controller sent, c_cmd of (54) (m/s^2).
    pub thrust_cmd_mps2: f64,
}
const _: () = assert!(size_of::<Reference>() == 272);

/// `commander/check`, every [`crate::CHECK_PERIOD_NS`]: the commander (the launcher, as seed 003's
/// GUI) is there. A mixer with a `commander-check-timeout-s` commands every motor to 0 once
/// the newest check is older than that at the vehicle's clock.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Check.v1")]
pub struct Check {
    /// Common header; `sim_time_ns` is the check's instant, k [`crate::CHECK_PERIOD_NS`].
    pub header: Header,
    /// Checks sent before this one.
    pub count: u64,
    /// 1 for a check; 0, in lockstep only, for the commander's silence at this instant (a
    /// `commander-silence` fault): a null message that tells a lockstep consumer the instant
    /// has passed without a check, so it waits for none and counts none. In realtime a
    /// silent commander sends nothing.
    pub sent: u32,
    /// Zero.
    pub reserved: u32,
}
const _: () = assert!(size_of::<Check>() == 48);

/// Who sends a [`Request`] and may hold command ([`Decision::holder`]).
pub mod command_source {
    /// The scenario's mission, flown by the launcher.
    pub const MISSION: u32 = 0;
    /// A ground station over MAVLink (the `mavlink` service).
    pub const MAVLINK: u32 = 1;
    /// A ROS 2 peer (issue 26).
    pub const ROS2: u32 = 2;
    /// The commander itself: a failsafe it flies.
    pub const COMMANDER: u32 = 3;
    /// A Foxglove client of the live view (a pose published from its 3D panel).
    pub const FOXGLOVE: u32 = 4;
    /// Names, by value.
    pub const NAMES: [&str; 5] = ["mission", "mavlink", "ros2", "commander", "foxglove"];
}

/// What a [`Request`] asks of the commander.
pub mod request_kind {
    /// The source is there (a ground station's heartbeat): keeps the connection check
    /// alive while the source holds command. Not answered.
    pub const LINK_ALIVE: u32 = 0;
    /// Arm: the motors may spin (pre-arm checks: the estimator healthy, on the ground).
    pub const ARM: u32 = 1;
    /// Disarm: every motor stopped (on the ground only, unless `params[0]` is 21196, as
    /// MAVLink's forced disarm).
    pub const DISARM: u32 = 2;
    /// Take off to `params[0]` m above the ground (NaN: the scenario's take-off altitude).
    pub const TAKEOFF: u32 = 3;
    /// Land where the vehicle is.
    pub const LAND: u32 = 4;
    /// Return to the launch position at the current altitude, then land.
    pub const RETURN: u32 = 5;
    /// Hold the current position.
    pub const HOLD: u32 = 6;
    /// Fly to the position `params[0..3]` (ground frame, m) with the heading `params[3]`
    /// (rad; NaN keeps the current one).
    pub const GOTO: u32 = 7;
    /// Set the commander's parameter number `params[0]` (of `scenario::commander::PARAMS`)
    /// to `params[1]`.
    pub const SET_PARAM: u32 = 8;
    /// Clear the uploaded mission (not the scenario's). Command is not taken.
    pub const MISSION_CLEAR: u32 = 9;
    /// Append item number `params[0]` (the mission's length so far) to the uploaded
    /// mission: [`super::mission_action`] `params[1]`, the position `params[2..5]`
    /// (ground frame, m; NaN where the action needs none or takes the vehicle's), the
    /// heading `params[5]` (rad; NaN keeps the one commanded), the speed `params[6]`
    /// (m/s, of [`super::mission_action::SPEED`]) or a waypoint's hold time there (s, NaN
    /// none). Command is not taken.
    pub const MISSION_ITEM: u32 = 10;
    /// Make item `params[0]` the current one and, when `params[1]` is 1 or the uploaded
    /// mission is being flown, fly the mission from it.
    pub const MISSION_START: u32 = 11;
    /// Seed 003's manual modes, flown by a ground station's sticks (MAVLink's
    /// MANUAL_CONTROL, each -1000 to 1000): `params[0]` 0 for its manual throttles (the
    /// thrust stick `params[3]` the collective 0-100 %, pitch `params[1]`, roll `params[2]`
    /// and yaw `params[4]` a motor's share about it) or 1 for its attitude references with
    /// the altitude held (the single-axis mode: pitch and roll the angles, thrust the climb
    /// rate, yaw the heading). Only on a vehicle with the modes (the "+" quad).
    pub const MANUAL: u32 = 12;
    /// Names, by value.
    pub const NAMES: [&str; 13] = [
        "link-alive",
        "arm",
        "disarm",
        "takeoff",
        "land",
        "return",
        "hold",
        "goto",
        "set-param",
        "mission-clear",
        "mission-item",
        "mission-start",
        "manual",
    ];
}

/// Why a [`Decision`] refused its request.
pub mod refusal {
    /// Not refused.
    pub const NONE: u32 = 0;
    /// Another source holds command.
    pub const HELD_BY_OTHER: u32 = 1;
    /// This source may not command this run (the scenario's `[commander] accept`).
    pub const SOURCE_NOT_ACCEPTED: u32 = 2;
    /// Pre-arm check: the estimator is not healthy.
    pub const ESTIMATOR_UNHEALTHY: u32 = 3;
    /// Pre-arm check, or a disarm: the vehicle is not on the ground.
    pub const NOT_ON_GROUND: u32 = 4;
    /// The vehicle is not armed.
    pub const NOT_ARMED: u32 = 5;
    /// The vehicle is armed already.
    pub const ALREADY_ARMED: u32 = 6;
    /// A parameter is not finite or out of range.
    pub const BAD_PARAMETER: u32 = 7;
    /// The target is outside the geofence.
    pub const OUTSIDE_GEOFENCE: u32 = 8;
    /// The vehicle has no position loop (the "+" quad flies altitude and attitude).
    pub const NO_POSITION_LOOP: u32 = 9;
    /// The scenario's guidance drives this vehicle: no run-time target. No longer given
    /// (the guidance flies run-time targets); its number stays, so older recordings read.
    pub const DRIVEN_BY_SCENARIO: u32 = 10;
    /// No estimate yet.
    pub const NO_ESTIMATE: u32 = 11;
    /// Not a request this commander knows.
    pub const UNKNOWN_REQUEST: u32 = 12;
    /// In the air: take off only from the ground.
    pub const IN_THE_AIR: u32 = 13;
    /// No uploaded mission, or no such item in it.
    pub const NO_MISSION_ITEM: u32 = 14;
    /// The vehicle has no manual modes (only the "+" quad, seed 003's, has).
    pub const NO_MANUAL: u32 = 15;
    /// What each refusal says, by value.
    pub const TEXTS: [&str; 16] = [
        "accepted",
        "another source holds command",
        "this source may not command the run",
        "pre-arm check: the estimator is not healthy",
        "the vehicle is not on the ground",
        "the vehicle is not armed",
        "the vehicle is armed already",
        "a parameter is not finite or out of range",
        "the target is outside the geofence",
        "the vehicle has no position loop",
        "the scenario's guidance drives the vehicle",
        "no estimate yet",
        "not a request the commander knows",
        "the vehicle is in the air",
        "no such item in the uploaded mission",
        "the vehicle has no manual mode",
    ];
}

/// The commander's flight mode ([`Decision::mode`]).
pub mod command_mode {
    /// The scenario's mission (or, on the ground, disarmed).
    pub const MISSION: u32 = 0;
    /// Disarmed on the ground.
    pub const DISARMED: u32 = 1;
    /// Armed on the ground, waiting for a take-off.
    pub const ARMED: u32 = 2;
    /// Climbing to the take-off altitude.
    pub const TAKEOFF: u32 = 3;
    /// Holding a position.
    pub const HOLD: u32 = 4;
    /// Flying to a commanded position.
    pub const GOTO: u32 = 5;
    /// Descending to the ground.
    pub const LAND: u32 = 6;
    /// Returning to the launch position.
    pub const RETURN: u32 = 7;
    /// Flying the uploaded mission ([`super::request_kind::MISSION_ITEM`]).
    pub const AUTO: u32 = 8;
    /// Seed 003's manual mode: each motor's throttle from the sticks.
    pub const MANUAL: u32 = 9;
    /// Seed 003's single-axis mode: attitude references from the sticks, the altitude held.
    pub const ATTITUDE: u32 = 10;
    /// Names, by value.
    pub const NAMES: [&str; 11] = [
        "mission", "disarmed", "armed", "takeoff", "hold", "goto", "land", "return", "auto",
        "manual", "attitude",
    ];
}

/// The most items an uploaded mission holds (the commander's limit, and the MAVLink
/// endpoint's: a larger MISSION_COUNT is refused before its upload).
pub const MAX_MISSION_ITEMS: usize = 1000;

/// What an item of the uploaded mission does ([`super::request_kind::MISSION_ITEM`]).
pub mod mission_action {
    /// Fly to the item's position (from the ground: climb to its height first), reached
    /// within the acceptance radius; NaN x and y: its height where the vehicle is (an
    /// altitude item, reached by height alone on a vehicle without a position loop).
    pub const WAYPOINT: u32 = 0;
    /// Take off to the item's height over where the vehicle is (in the air: a waypoint
    /// over where the vehicle is).
    pub const TAKEOFF: u32 = 1;
    /// Fly over the item's position (NaN: where the vehicle is) and land there; reached
    /// once landed and disarmed.
    pub const LAND: u32 = 2;
    /// Return to the launch position and land; reached once landed and disarmed.
    pub const RETURN: u32 = 3;
    /// Fly the items after this one at the item's speed; reached at once.
    pub const SPEED: u32 = 4;
    /// Names, by value.
    pub const NAMES: [&str; 5] = ["waypoint", "takeoff", "land", "return", "speed"];
}

/// `commander/request`, on demand: a source (a ground station, a ROS 2 peer) asks the
/// commander for something; each but [`request_kind::LINK_ALIVE`] gets a [`Decision`].
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Request.v1")]
pub struct Request {
    /// Common header; `sim_time_ns` is the newest simulated time the source had seen.
    pub header: Header,
    /// The source, [`command_source`].
    pub source: u32,
    /// The source's number of this request (its decision carries it back).
    pub seq: u32,
    /// What is asked, [`request_kind`].
    pub kind: u32,
    /// Zero.
    pub reserved: u32,
    /// The request's parameters (see each [`request_kind`]).
    pub params: [f64; 7],
}
const _: () = assert!(size_of::<Request>() == 104);

/// `commander/decision`, one for each request and each change the commander makes on its
/// own (a failsafe, a landing detected): what was decided and the commander's state after.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Decision.v2")]
pub struct Decision {
    /// Common header; `sim_time_ns` is the simulated time of the decision.
    pub header: Header,
    /// The request's source ([`command_source::COMMANDER`] for the commander's own).
    pub source: u32,
    /// The request's `seq`.
    pub seq: u32,
    /// The request's kind.
    pub kind: u32,
    /// [`refusal::NONE`] when accepted, else why not.
    pub refusal: u32,
    /// The tick from which an accepted request's target holds (0 for none).
    pub valid_from_ns: u64,
    /// The source holding command after the decision.
    pub holder: u32,
    /// 1 when armed after the decision.
    pub armed: u32,
    /// The mode after the decision, [`command_mode`].
    pub mode: u32,
    /// The [`Target::seq`] the decision published (0 for none).
    pub target_seq: u32,
    /// The uploaded mission's length.
    pub mission_count: u32,
    /// Its current item (flown in [`command_mode::AUTO`], else the one it will start
    /// from).
    pub mission_current: u32,
    /// Its items reached since it was uploaded or started, the newest last: the newest is
    /// `mission_reached - 1` (0: none).
    pub mission_reached: u32,
    /// Zero.
    pub reserved: u32,
}
const _: () = assert!(size_of::<Decision>() == 88);

/// What a [`Target`] commands.
pub mod target_kind {
    /// Every motor stopped (disarmed, or armed on the ground before a take-off).
    pub const IDLE: u32 = 0;
    /// Hold `pos_g_m` and `yaw_rad`, reached at `speed_mps` at most along the straight
    /// line from the position commanded when the target took effect.
    pub const POSITION: u32 = 1;
    /// Hold the altitude `pos_g_m[2]` (reached as a position is) and the attitude
    /// `roll_rad`, `pitch_rad`, `yaw_rad`: seed 003's single-axis references.
    pub const ATTITUDE: u32 = 2;
    /// Each motor's throttle `throttle_pct`: seed 003's manual mode.
    pub const MANUAL: u32 = 3;
}

/// `commander/target`, on change: a run-time target from the commander, which from
/// `valid_from_ns` on supersedes the scenario's mission and every earlier target. Recorded
/// like every input; a re-flight (`launcher start --from`) publishes the recorded ones
/// before its start.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Target.v2")]
pub struct Target {
    /// Common header; `sim_time_ns` is the decision's simulated time.
    pub header: Header,
    /// The tick from which the target holds.
    pub valid_from_ns: u64,
    /// The position to reach (ground frame, m).
    pub pos_g_m: [f64; 3],
    /// The heading (rad): the Z-Y-X yaw.
    pub yaw_rad: f64,
    /// The largest speed toward the position (m/s); 0 steps to it.
    pub speed_mps: f64,
    /// [`target_kind`].
    pub kind: u32,
    /// The target's number, from 1.
    pub seq: u32,
    /// An attitude target's roll and pitch (rad): Z-Y-X angles with `yaw_rad`, seed 003's
    /// (1); 0 for the others.
    pub roll_rad: f64,
    /// See `roll_rad`.
    pub pitch_rad: f64,
    /// A manual target's throttle of each motor (0-100 %, the "+" quad's numbering).
    pub throttle_pct: [f64; 4],
}
const _: () = assert!(size_of::<Target>() == 136);

impl Target {
    /// Largest |position| (m) and speed (m/s) of a target.
    pub const LIMITS: [f64; 2] = [1e4, 100.0];
    /// Targets are numbered below this (a wrench's `setpoint_index` numbers them above it).
    pub const SEQ_LIMIT: u32 = 1 << 31;

    /// Whether a target can be flown: finite and in range, of a known kind, numbered. What
    /// the controller and the guidance both check, so they never disagree on a target.
    pub fn valid(&self) -> bool {
        self.pos_g_m
            .iter()
            .all(|v| v.is_finite() && v.abs() < Self::LIMITS[0])
            && self.yaw_rad.is_finite()
            && self.yaw_rad.abs() < 1e3
            && self.speed_mps.is_finite()
            && (0.0..Self::LIMITS[1]).contains(&self.speed_mps)
            && [self.roll_rad, self.pitch_rad]
                .iter()
                .all(|a| a.is_finite() && a.abs() < std::f64::consts::FRAC_PI_2)
            && self.throttle_pct.iter().all(|u| (0.0..=100.0).contains(u))
            && matches!(
                self.kind,
                target_kind::IDLE
                    | target_kind::POSITION
                    | target_kind::ATTITUDE
                    | target_kind::MANUAL
            )
            && self.seq > 0
            && self.seq < Self::SEQ_LIMIT
    }
}

/// `commander/param`, on change: a flight-law gain a source set (a ground station's
/// PARAM_SET), which the controller flies from `valid_from_ns` on. Recorded like every
/// input; a re-flight publishes the recorded ones before its start, a restarted controller
/// gets them again.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Param.v1")]
pub struct Param {
    /// Common header; `sim_time_ns` is the decision's simulated time.
    pub header: Header,
    /// The tick from which the gain holds.
    pub valid_from_ns: u64,
    /// The gain's new value.
    pub value: f64,
    /// The gain's number in its vehicle's flight law (`scenario::params`' table of the
    /// kind, after the commander's own parameters).
    pub gain: u32,
    /// The change's number, from 1.
    pub seq: u32,
}
const _: () = assert!(size_of::<Param>() == 56);
