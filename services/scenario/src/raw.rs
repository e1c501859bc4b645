//! What serde reads from a scenario file.
//!
//! Every table refuses unknown keys. Defaults, where a key may be left out, are stated on
//! the field. Tables whose shape depends on a choice (`[vehicle]` by its `kind`,
//! `[[faults]]` by theirs, `[restart.<service>]` by its `policy`) are read in two steps by
//! `decode::tagged`, so that a key the choice does not take is refused with its own path.

use crate::faults::MixerFailsafe;
use crate::sensors::{SensorConfig, SensorKind};
use crate::{
    EstimatorMode, Expectations, GuidanceConfig, PlantConfig, ScenarioError, TimeMode, VehicleKind,
    units,
};
use ipc_types::{ServiceId, Topic};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::{Table, Value};
use vehicle::tilt_quad::VehicleParams;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawScenario {
    /// `[run]`.
    pub run: RawRun,
    /// `[vehicle]`: its `kind` chooses the rest ([`RawVehicle`]).
    pub vehicle: Table,
    /// `[model]`: the vehicle the services fly on, as keys of `[vehicle]`'s kind laid over
    /// it; the plant keeps `[vehicle]` (validate/model.rs).
    pub model: Option<Table>,
    /// `[initial]`.
    pub initial: RawInitial,
    /// `[wayset]`: the end condition. A trajectory flight may leave it out: it is then
    /// the trajectory's end, at rest and level, within 5 cm, 0.05 rad, 0.1 m/s and 0.1
    /// rad/s.
    pub wayset: Option<RawWayset>,
    /// `[[mission]]`: at least one item, unless `[guidance]` flies the vehicle.
    #[serde(default)]
    pub mission: Vec<RawMissionItem>,
    /// `[end]`.
    pub end: RawEnd,
    /// `[plant]`; all defaults when left out.
    #[serde(default)]
    pub plant: PlantConfig,
    /// `[estimator]`; all defaults when left out.
    #[serde(default)]
    pub estimator: RawEstimator,
    /// `[controller]`; the paper's gains when left out.
    #[serde(default)]
    pub controller: RawController,
    /// `[expect]`; nothing expected when left out.
    #[serde(default)]
    pub expect: Expectations,
    /// `[guidance]`; no guidance when left out (the mission goes to the controller).
    pub guidance: Option<GuidanceConfig>,
    /// `[sensors]`; the defaults of [`SensorConfig`] when left out.
    #[serde(default)]
    pub sensors: SensorConfig,
    /// `[[faults]]`: injected faults, each at a simulated time; its `kind` chooses the rest
    /// ([`RawFault`]).
    #[serde(default)]
    pub faults: Vec<Table>,
    /// `[realtime.<service>]`: core and SCHED_FIFO priority of a service.
    #[serde(default)]
    pub realtime: BTreeMap<String, RawRealtime>,
    /// `[external.<service>]`: a service played by another program ([`RawExternal`]).
    #[serde(default)]
    pub external: BTreeMap<String, RawExternal>,
    /// `[restart.<service>]`: restart policies ([`RawRestart`]); never restart when left out.
    #[serde(default)]
    pub restart: BTreeMap<String, Table>,
    /// `[mixer]`; all defaults when left out.
    #[serde(default)]
    pub mixer: RawMixer,
    /// `[trajectory]`: what a trajectory-tracking vehicle (`quad-x`) flies; its `kind`
    /// chooses the rest ([`crate::quad_x::RawTrajectory`]).
    pub trajectory: Option<Table>,
    /// `[bridge]`: topics carried to and from other hosts over Zenoh; no bridge when left
    /// out.
    pub bridge: Option<RawBridge>,
    /// `[mavlink]`: the run's MAVLink endpoint ([`crate::mavlink::RawMavlink`]); none when
    /// left out (unless `launcher start --mavlink`).
    pub mavlink: Option<crate::mavlink::RawMavlink>,
    /// `[commander]`: who may command the run besides its mission
    /// ([`crate::commander::RawCommander`]).
    pub commander: Option<crate::commander::RawCommander>,
    /// `[load-cell]`: a quad-x's rotor on the test stand ([`crate::load_cell::RawLoadCell`]);
    /// a flight when left out.
    pub load_cell: Option<crate::load_cell::RawLoadCell>,
}

/// `[bridge]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBridge {
    /// Topics from the run to Zenoh (`["plant/truth", "estimator/state"]`), or `["all"]`.
    #[serde(default)]
    pub export: Vec<String>,
    /// Topics from Zenoh into the run.
    #[serde(default)]
    pub import: Vec<String>,
    /// Zenoh endpoints to listen on (`"tcp/0.0.0.0:7447"`).
    #[serde(default)]
    pub listen: Vec<String>,
    /// Zenoh endpoints to connect to.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Start simulated time only once every exported topic has a subscriber on Zenoh (a
    /// remote recorder, a ground station), so a lockstep run is carried from its first
    /// message. Default false.
    #[serde(default)]
    pub wait_for_subscribers: bool,
    /// `[bridge.ros2]`: the run seen and commanded from ROS 2 over rmw_zenoh.
    pub ros2: Option<RawRos2>,
}

/// `[bridge.ros2]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRos2 {
    /// The ROS domain id, 0 to 232 (`ROS_DOMAIN_ID`). Default 0.
    pub domain: Option<u32>,
    /// The namespace of the run's topics and node (`"/quad1"`). Default: `/fs_` and the
    /// run's id, each character that a ROS name cannot hold made `_`.
    pub namespace: Option<String>,
    /// Endpoints the bridge listens on as the Zenoh router of the ROS 2 graph (rmw_zenohd's
    /// role). Default `["tcp/127.0.0.1:7447"]`, rmw_zenoh's own, unless `connect` is given.
    pub listen: Option<Vec<String>>,
    /// A router to join instead (a running `rmw_zenohd`): the bridge is then a peer there.
    #[serde(default)]
    pub connect: Vec<String>,
    /// Take goals (`goal_pose`, `waypoints`) from ROS 2. Default true.
    pub goals: Option<bool>,
    /// Start simulated time only once `/clock` has a subscriber on the graph (a node that
    /// follows simulated time), so a lockstep run reaches it from its first tick. Default
    /// false.
    #[serde(default)]
    pub wait_for_subscribers: bool,
}

/// `[external.<service>]`, `<service>` one of estimator, controller, guidance, mixer: the
/// program that plays the service in place of the stack's own (a `flightstack.Service` in
/// Python). The launcher starts it with the command line every service takes (`--run-id`,
/// `--scenario`, `--mode`, ...) after these arguments, and supervises, restarts and stops
/// it like the service it replaces.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawExternal {
    /// The program and its arguments: `["python3", "../python/examples/pd_controller.py"]`.
    /// An argument that starts with `./` or `../` is relative to the scenario file; the
    /// program is looked up on `PATH`.
    pub command: Vec<String>,
}

/// `[realtime.<service>]`, `<service>` one of plant, estimator, controller, mixer, guidance,
/// recorder. The launcher applies it to every thread of the process once it is READY.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRealtime {
    /// The core to pin the process to.
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority, 1 to 99. Left out: the default policy.
    pub priority: Option<i32>,
}

/// `[vehicle]`, by `kind`.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // chosen once per process
pub enum RawVehicle {
    /// `kind = "tilt-quad"`.
    TiltQuad(RawTiltQuad),
    /// `kind = "quad-x"`.
    QuadX(crate::quad_x::RawQuadX),
    /// `kind = "quad-plus"`.
    QuadPlus(crate::quad_plus::RawQuadPlus),
}

/// `kind = "tilt-quad"`: seed 000's parameters, read straight into [`VehicleParams`] (its
/// keys are the table's), and whether the bounds are enforced.
#[derive(Debug)]
pub struct RawTiltQuad {
    /// m, J_b, l, k^f, k^tau, g, and the bounds of (3), (12), (13).
    pub params: VehicleParams,
    /// Whether the bounds are enforced: the mixer allocates inside them and the plant clamps
    /// to them. `false` reproduces the paper's scenario B, which applies the demand.
    pub actuator_limits: bool,
}

/// The kind names of `[[faults]] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultName {
    /// SIGKILL to a process.
    Kill,
    /// SIGSTOP, then SIGCONT.
    Stall,
    /// A sensor goes silent.
    SensorDropout,
    /// A sensor sends NaN.
    SensorCorrupt,
    /// A sensor repeats its last sample.
    SensorFreeze,
    /// A topic's publisher sends nothing.
    TopicDrop,
    /// A topic's publisher holds each message.
    TopicDelay,
    /// A topic's publisher pauses after each send.
    TopicPause,
    /// The commander's connection checks stop.
    CommanderSilence,
    /// A topic's publisher spoils each message.
    TopicCorrupt,
    /// A 1 - cos force and torque pulse.
    WindGust,
    /// A force and torque step.
    ForceTorque,
    /// The bridge's link to other hosts cut.
    LinkCut,
    /// The bridge's link delays every message.
    LinkDelay,
    /// A rotor stuck at its state.
    RotorStuck,
    /// A rotor without thrust.
    RotorLost,
}

/// `[[faults]]`: one injected fault, by `kind`. Each kind takes the keys of its struct;
/// any other is refused.
#[derive(Debug)]
pub enum RawFault {
    /// `kill`.
    Kill(RawKill),
    /// `stall`.
    Stall(RawStall),
    /// `sensor-dropout`, `sensor-corrupt`, `sensor-freeze`.
    Sensor(FaultName, RawSensorFault),
    /// `topic-drop`.
    TopicDrop(RawTopicDrop),
    /// `topic-delay`.
    TopicDelay(RawTopicDelay),
    /// `topic-pause`.
    TopicPause(RawTopicPause),
    /// `commander-silence`.
    CommanderSilence(RawCommanderSilence),
    /// `topic-corrupt`.
    TopicCorrupt(RawTopicCorrupt),
    /// `wind-gust`, `force-torque`.
    Perturbation(FaultName, RawPerturbation),
    /// `rotor-stuck`, `rotor-lost`.
    Rotor(FaultName, RawRotorFault),
    /// `link-cut`.
    LinkCut(RawLinkCut),
    /// `link-delay`.
    LinkDelay(RawLinkDelay),
}

/// `kind = "link-cut"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawLinkCut {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
}

/// `kind = "link-delay"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawLinkDelay {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// What each message is held, each way (`delay-s`, wall time), at most 1 s.
    pub delay_s: f64,
}

/// `kind = "kill"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawKill {
    /// Start (`at-s`, read as ns of simulated time).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// The service.
    pub service: ServiceId,
    /// Lockstep: land in the middle of a tick's work, as a real crash would, instead of at
    /// a breakpoint where the plant holds (then the run is not reproducible). Default false.
    #[serde(default)]
    pub mid_tick: bool,
}

/// `kind = "stall"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawStall {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`); to the end when left out.
    #[serde(default, rename = "duration-s", with = "units::opt_seconds")]
    pub duration_ns: Option<u64>,
    /// The service.
    pub service: ServiceId,
    /// As for `kill`.
    #[serde(default)]
    pub mid_tick: bool,
}

/// `kind = "sensor-*"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawSensorFault {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// `"imu"`, `"mocap"` or `"range"`.
    pub sensor: SensorKind,
}

/// `kind = "topic-drop"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawTopicDrop {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// One of `estimator/state`, `controller/wrench`, `mixer/actuators`, `guidance/plan`.
    pub topic: Topic,
}

/// `kind = "topic-delay"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawTopicDelay {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// As for `topic-drop`.
    pub topic: Topic,
    /// The delay (`delay-s`), a whole number of ticks, at most 1 s.
    #[serde(rename = "delay-s", with = "units::seconds")]
    pub delay_ns: u64,
}

/// `kind = "commander-silence"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawCommanderSilence {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`); default: to the end.
    #[serde(default, rename = "duration-s", with = "units::opt_seconds")]
    pub duration_ns: Option<u64>,
}

/// `kind = "topic-pause"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawTopicPause {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// As for `topic-drop`.
    pub topic: Topic,
    /// The pause after each send (`pause-s`, wall time), at most 0.1 s.
    pub pause_s: f64,
}

/// What a `topic-corrupt` fault writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CorruptValue {
    /// NaN (the default).
    #[default]
    Nan,
    /// A value far out of range.
    OutOfRange,
}

/// `kind = "topic-corrupt"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawTopicCorrupt {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// As for `topic-drop`.
    pub topic: Topic,
    /// `"nan"` (default) or `"out-of-range"`.
    #[serde(default)]
    pub value: CorruptValue,
}

/// `kind = "wind-gust"` or `"force-torque"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawPerturbation {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`).
    #[serde(rename = "duration-s", with = "units::seconds")]
    pub duration_ns: u64,
    /// Peak force, ground frame (N). Default zero.
    #[serde(default)]
    pub force_n: [f64; 3],
    /// Peak torque, body frame (N m). Default zero.
    #[serde(default)]
    pub torque_nm: [f64; 3],
}

/// `kind = "rotor-stuck"` or `"rotor-lost"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRotorFault {
    /// Start (`at-s`).
    #[serde(rename = "at-s", with = "units::seconds")]
    pub at_ns: u64,
    /// Length (`duration-s`); to the end when left out.
    #[serde(default, rename = "duration-s", with = "units::opt_seconds")]
    pub duration_ns: Option<u64>,
    /// The rotor, 1 to 4.
    pub rotor: usize,
}

/// The names of `[restart.<service>] policy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyName {
    /// Never restart (the default for every service: the run fails).
    Never,
    /// Restart when the process exits.
    OnFailure,
}

/// `[restart.<service>]`: what the launcher does when the service's process exits during a
/// run, by `policy`.
#[derive(Debug)]
pub enum RawRestart {
    /// `policy = "never"`: takes no other key.
    Never,
    /// `policy = "on-failure"`.
    OnFailure(RawOnFailure),
}

/// `policy = "on-failure"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawOnFailure {
    /// At most this many restarts in the run, 1 to 100. Default 3.
    #[serde(default = "default_restarts")]
    pub max_restarts: u32,
}

fn default_restarts() -> u32 {
    3
}

/// `policy = "never"`: no keys.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNever {}

/// `[mixer]`: the link-loss failsafe and rotor fault detection.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMixer {
    /// `"motors-off"` (default, seed 003) or `"descend"`.
    #[serde(default)]
    pub failsafe: MixerFailsafe,
    /// Wrench age beyond which the link is lost (`link-timeout-s`). Default 0.03 s.
    #[serde(default, rename = "link-timeout-s", with = "units::opt_seconds")]
    pub link_timeout_ns: Option<u64>,
    /// `descend`: collective thrust as a share of the weight, in (0, 1). Default 0.9.
    pub descend_thrust_ratio: Option<f64>,
    /// Rotor fault detection: a spin (rad/s) and a tilt (rad) disagreement between a
    /// rotor's telemetry and its command that counts, and how long it must last (s, whole
    /// ticks). Defaults 30 rad/s, 0.05 rad, 0.02 s. Raise them for a plant with slow rotor
    /// dynamics (`[plant] spin-time-constant-s`, `tilt-rate-max-radps`).
    pub rotor_fault_spin_radps: Option<f64>,
    /// See `rotor-fault-spin-radps`.
    pub rotor_fault_tilt_rad: Option<f64>,
    /// See `rotor-fault-spin-radps` (`rotor-fault-s`).
    #[serde(default, rename = "rotor-fault-s", with = "units::opt_seconds")]
    pub rotor_fault_ns: Option<u64>,
    /// `quad-x`: `"priorities"` (seed 002 Algorithm 1, default) or `"clip"`.
    pub saturation: Option<crate::quad_x::SaturationName>,
    /// `quad-x`: Algorithm 1's assured yaw torque eta_z,assured (N m). Default 0.
    pub eta_z_assured_nm: Option<f64>,
    /// `quad-x`: battery-voltage compensation (65). Default true (with a battery).
    pub battery_compensation: Option<bool>,
    /// Seed 003's connection check: the age of the commander's newest check
    /// (`commander/check`) beyond which every motor is commanded to 0 for the rest of the
    /// run (`commander-check-timeout-s`). Default: no check.
    #[serde(
        default,
        rename = "commander-check-timeout-s",
        with = "units::opt_seconds"
    )]
    pub commander_check_timeout_ns: Option<u64>,
}

/// `[run]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRun {
    /// Short name, `[a-z0-9-]`.
    pub name: String,
    /// `"lockstep"` or `"realtime"`. Default `"lockstep"`.
    #[serde(default)]
    pub mode: TimeMode,
    /// Seed of the run's random generators. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Lockstep: wall seconds a consumer waits for a tick's input before it serves the
    /// tick from its fallback. Default 1, at most 60.
    pub lockstep_grace_s: Option<f64>,
}

/// `[initial]`: x(t_0).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawInitial {
    /// r_g (m).
    pub position_m: [f64; 3],
    /// Euler 1-2-3 (rad). Default level.
    #[serde(default)]
    pub euler_rad: [f64; 3],
    /// v_g (m/s). Default at rest.
    #[serde(default)]
    pub velocity_mps: [f64; 3],
    /// omega_b (rad/s). Default at rest.
    #[serde(default)]
    pub body_rates_radps: [f64; 3],
    /// A ground start: the vehicle at rest on the ground (z = 0, level, still) with its
    /// motors stopped, the mission beginning with `idle` items. Default false (in the air).
    #[serde(default)]
    pub on_ground: bool,
}

/// `[wayset]`: the box W centred on w. The centre's velocity and body rates are zero.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawWayset {
    /// Centre position (m).
    pub center_position_m: [f64; 3],
    /// Centre attitude (rad). Default level.
    #[serde(default)]
    pub center_euler_rad: [f64; 3],
    /// Half-widths of the position (m).
    pub half_width_position_m: [f64; 3],
    /// Half-widths of the attitude (rad).
    pub half_width_euler_rad: [f64; 3],
    /// Half-widths of the velocity (m/s).
    pub half_width_velocity_mps: [f64; 3],
    /// Half-widths of the body rates (rad/s).
    pub half_width_body_rates_radps: [f64; 3],
}

/// `[[mission]]`: one output command.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMissionItem {
    /// From this simulated time on (`t-s`).
    #[serde(rename = "t-s", with = "units::seconds")]
    pub t_ns: u64,
    /// r_bar (m).
    pub position_m: [f64; 3],
    /// alpha_bar (rad). Default level.
    #[serde(default)]
    pub euler_rad: [f64; 3],
    /// Seed 003's square signal for identification (a `quad-plus`): a roll torque of
    /// +- this (N m), 1 s period, added to the controller's from the item's time on.
    pub identify_roll_torque_nm: Option<f64>,
    /// Seed 003's manual mode (a `quad-plus`): each motor's 0-100 throttle, from the item's
    /// time on, instead of the PIDs.
    pub manual_throttle: Option<[f64; 4]>,
    /// Motors idle from the item's time on (no thrust, the flight law at rest): a vehicle on
    /// the ground before its take-off, the next item. Default false.
    #[serde(default)]
    pub idle: bool,
}

/// `[end]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawEnd {
    /// Time the true state must stay in the wayset (`hold-s`).
    #[serde(rename = "hold-s", with = "units::seconds")]
    pub hold_ns: u64,
    /// Largest simulated time (`time-limit-s`), at most an hour.
    #[serde(rename = "time-limit-s", with = "units::seconds")]
    pub time_limit_ns: u64,
}

/// `[estimator]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawEstimator {
    /// `"filter"` (default): the complementary and Kalman filters on the simulated sensors;
    /// `"truth"`: the state from `plant/truth`, for the exact reproduction of the paper.
    #[serde(default)]
    pub mode: EstimatorMode,
    /// Attitude correction gain k_P (1/s). Default 10.
    pub attitude_gain_per_s: Option<f64>,
    /// Gyro-bias gain k_I (1/s^2). Default 9: with k_P = 10 the error poles are at 1 and 9
    /// 1/s (the bias settles in ~1 s; a larger k_I passes more motion-capture noise into
    /// the bias, and the attitude drifts faster when motion capture is lost).
    pub bias_gain_per_s2: Option<f64>,
    /// Innovation gate (chi-square). Default 16.3.
    pub gate_chi2: Option<f64>,
    /// Mode `complementary`: the time constant of the gyro-accelerometer blend (s). Default
    /// 0.5.
    pub complementary_time_constant_s: Option<f64>,
    /// Mode `complementary`, a ground start: seed 003's calibration before the flight, the
    /// IMU averaged at rest over this long (s) for the gyro's and the accelerometer's
    /// offsets. Default 0 (none).
    pub calibration_s: Option<f64>,
}

/// `[controller]`: gains of (29)-(30) and the state-loss descent.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawController {
    /// k1 (s^-2). Default 225.
    pub k1: Option<f64>,
    /// k2 (s^-1). Default 30.
    pub k2: Option<f64>,
    /// k3 (s^-2). Default 225.
    pub k3: Option<f64>,
    /// k4 (s^-1). Default 30.
    pub k4: Option<f64>,
    /// State-estimate age beyond which the controller dead-reckons and descends
    /// (`state-timeout-s`). Default 0.02 s.
    #[serde(default, rename = "state-timeout-s", with = "units::opt_seconds")]
    pub state_timeout_ns: Option<u64>,
    /// Descent rate of that fallback (m/s). Default 0.5.
    pub descent_rate_mps: Option<f64>,
    /// What the controller does past the state timeout: `"descend"` (default) or
    /// `"motors-off"` (seed 003's).
    pub state_loss: Option<crate::faults::StateLoss>,
    /// `quad-x`: diag(K_pos) of seed 002 (48) (1/s^2). Default [10, 10, 15].
    pub k_pos: Option<[f64; 3]>,
    /// `quad-x`: diag(K_vel) (1/s). Default [4, 4, 6].
    pub k_vel: Option<[f64; 3]>,
    /// `quad-x`: k_rp of (59) (1/s). Default 12.
    pub k_rp: Option<f64>,
    /// `quad-x`: k_y of (59) (1/s). Default 5.
    pub k_y: Option<f64>,
    /// `quad-x`: diag(Q) of the body-rate LQR (61), R = I. Default
    /// [0.1, 0.1, 0.1, 0.01, 0.01, 0.01].
    pub lqr_q: Option<[f64; 6]>,
    /// `quad-x`: the drag terms in the reference inputs and the law. Default true.
    pub drag_compensation: Option<bool>,
    /// `quad-x`: look-ahead of the state predictor over the actuation and computation
    /// delay (s). Default 0 (no predictor).
    pub delay_compensation_s: Option<f64>,
    /// `quad-x`: the torque estimate of (63), `"model"` (default) or `"esc"`.
    pub torque_estimate: Option<crate::quad_x::TorqueEstimate>,
    /// `quad-plus`: how the PIDs' gains are found: `"tune"` (default; seed 003's Tune
    /// function: a loop-shaping design for a phase margin) or `"poles"` (pole placement).
    pub design: Option<crate::quad_plus::PidDesign>,
    /// `quad-plus`, design `"tune"`: the target phase margin of every loop (degrees).
    /// Default 60 (the Tune function's).
    pub phase_margin_deg: Option<f64>,
    /// `quad-plus`, design `"poles"`: natural frequency of the roll and pitch loops' placed
    /// pair (rad/s). Default 6.
    pub attitude_omega_radps: Option<f64>,
    /// `quad-plus`: of the yaw and altitude loops (rad/s). Default 3.
    pub slow_omega_radps: Option<f64>,
    /// `quad-plus`: damping of every placed pair. Default 0.7.
    pub damping: Option<f64>,
    /// `quad-plus`: derivative filter coefficient N (rad/s). Default 100.
    pub derivative_filter_radps: Option<f64>,
    /// `quad-plus`: the control rate (Hz), 100 (the paper's Task2, default) or 1000.
    pub rate_hz: Option<u32>,
}

/// The `[controller]` keys of each vehicle kind, for the refusal of another kind's.
pub(crate) fn controller_keys(
    c: &RawController,
) -> (Vec<&'static str>, Vec<&'static str>, Vec<&'static str>) {
    let tilt = [
        ("k1", c.k1.is_some()),
        ("k2", c.k2.is_some()),
        ("k3", c.k3.is_some()),
        ("k4", c.k4.is_some()),
    ];
    let quad = [
        ("k-pos", c.k_pos.is_some()),
        ("k-vel", c.k_vel.is_some()),
        ("k-rp", c.k_rp.is_some()),
        ("k-y", c.k_y.is_some()),
        ("lqr-q", c.lqr_q.is_some()),
        ("drag-compensation", c.drag_compensation.is_some()),
        ("delay-compensation-s", c.delay_compensation_s.is_some()),
        ("torque-estimate", c.torque_estimate.is_some()),
    ];
    let plus = [
        ("design", c.design.is_some()),
        ("phase-margin-deg", c.phase_margin_deg.is_some()),
        ("attitude-omega-radps", c.attitude_omega_radps.is_some()),
        ("slow-omega-radps", c.slow_omega_radps.is_some()),
        ("damping", c.damping.is_some()),
        (
            "derivative-filter-radps",
            c.derivative_filter_radps.is_some(),
        ),
        ("rate-hz", c.rate_hz.is_some()),
    ];
    let given = |v: &[(&'static str, bool)]| v.iter().filter(|k| k.1).map(|k| k.0).collect();
    (given(&tilt), given(&quad), given(&plus))
}

use crate::decode::{decode, tagged};

/// Parses the resolved table of a file, naming the dotted key of any error.
pub fn parse(path: &Path, table: Table) -> Result<RawScenario, ScenarioError> {
    decode(path, "", Value::Table(table))
}

/// `[vehicle]` by its kind.
pub fn vehicle(file: &Path, table: Table) -> Result<RawVehicle, ScenarioError> {
    let (kind, rest) = tagged(file, "vehicle", "kind", table)?;
    Ok(match kind {
        VehicleKind::TiltQuad => {
            let mut table = match rest {
                Value::Table(t) => t,
                _ => Table::new(),
            };
            let limits = table
                .remove("actuator-limits")
                .ok_or_else(|| ScenarioError::Parse {
                    file: file.into(),
                    key: "vehicle.actuator-limits".into(),
                    reason: "missing field `actuator-limits`".into(),
                })?;
            RawVehicle::TiltQuad(RawTiltQuad {
                params: decode(file, "vehicle", Value::Table(table))?,
                actuator_limits: decode(file, "vehicle.actuator-limits", limits)?,
            })
        }
        VehicleKind::QuadX => RawVehicle::QuadX(decode(file, "vehicle", rest)?),
        VehicleKind::QuadPlus => RawVehicle::QuadPlus(decode(file, "vehicle", rest)?),
    })
}

/// `[[faults]]` item `i` by its kind.
pub fn fault(file: &Path, i: usize, table: Table) -> Result<RawFault, ScenarioError> {
    let path = format!("faults[{i}]");
    let (kind, rest): (FaultName, _) = tagged(file, &path, "kind", table)?;
    let p = path.as_str();
    Ok(match kind {
        FaultName::Kill => RawFault::Kill(decode(file, p, rest)?),
        FaultName::Stall => RawFault::Stall(decode(file, p, rest)?),
        FaultName::SensorDropout | FaultName::SensorCorrupt | FaultName::SensorFreeze => {
            RawFault::Sensor(kind, decode(file, p, rest)?)
        }
        FaultName::TopicDrop => RawFault::TopicDrop(decode(file, p, rest)?),
        FaultName::TopicDelay => RawFault::TopicDelay(decode(file, p, rest)?),
        FaultName::TopicPause => RawFault::TopicPause(decode(file, p, rest)?),
        FaultName::CommanderSilence => RawFault::CommanderSilence(decode(file, p, rest)?),
        FaultName::TopicCorrupt => RawFault::TopicCorrupt(decode(file, p, rest)?),
        FaultName::WindGust | FaultName::ForceTorque => {
            RawFault::Perturbation(kind, decode(file, p, rest)?)
        }
        FaultName::RotorStuck | FaultName::RotorLost => {
            RawFault::Rotor(kind, decode(file, p, rest)?)
        }
        FaultName::LinkCut => RawFault::LinkCut(decode(file, p, rest)?),
        FaultName::LinkDelay => RawFault::LinkDelay(decode(file, p, rest)?),
    })
}

/// `[restart.<name>]` by its policy.
pub fn restart(file: &Path, name: &str, table: Table) -> Result<RawRestart, ScenarioError> {
    let path = format!("restart.{name}");
    let (policy, rest) = tagged(file, &path, "policy", table)?;
    Ok(match policy {
        PolicyName::Never => {
            let _: RawNever = decode(file, &path, rest)?;
            RawRestart::Never
        }
        PolicyName::OnFailure => RawRestart::OnFailure(decode(file, &path, rest)?),
    })
}
