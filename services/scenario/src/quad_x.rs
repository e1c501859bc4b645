//! The `quad-x` vehicle of a scenario (seed 002): `[vehicle] kind = "quad-x"` with its
//! `[vehicle.battery]`, the `[trajectory]` it tracks, and its keys of `[controller]` and
//! `[mixer]`; what serde reads and how it is validated, in one place.

use crate::ScenarioError;
use crate::check::Checker;
use crate::units;
use serde::Deserialize;
use std::path::Path;
use toml::{Table, Value};
use vehicle::Vector3;
use vehicle::quad_x::QuadXParams;
use vehicle::quad_x::control::RpgGains;
use vehicle::quad_x::flatness::reference_inputs;
use vehicle::quad_x::params::{BatteryParams, Drag};
use vehicle::quad_x::rotor::Saturation;
use vehicle::trajectory::{MinSnap, Trajectory};

/// `[vehicle] kind = "quad-x"`: the X quadrotor of seed 002.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawQuadX {
    /// m (kg).
    pub mass_kg: f64,
    /// diag(J) (kg m^2).
    pub inertia_kgm2: [f64; 3],
    /// l (m).
    pub arm_length_m: f64,
    /// g (m/s^2). Default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity_mps2: f64,
    /// [k2, k1, k0] of the thrust map f(u) (3) (N).
    pub thrust_map_n: [f64; 3],
    /// [k2, k1, k0] of the drag-torque map tau(u) (4) (N m).
    pub torque_map_nm: [f64; 3],
    /// [u_min, u_max]. Default [0, 1].
    #[serde(default = "default_input_range")]
    pub input_range: [f64; 2],
    /// alpha_mot of (6) (s).
    pub motor_time_constant_s: f64,
    /// diag(D) of (8) (1/s).
    pub rotor_drag_per_s: [f64; 3],
    /// k_h of (13) (1/m).
    pub thrust_kh_per_m: f64,
    /// [A_12, A_21] of (10), (12) (N s). Default 0.
    #[serde(default)]
    pub drag_torque_a: [f64; 2],
    /// diag(B) of (10), (12) (N m s). Default 0.
    #[serde(default)]
    pub drag_torque_b: [f64; 3],
    /// The propellers' gyroscopic torque tau_g of (10): a rotor's moment of inertia about its
    /// axis (kg m^2). Default 0 (none).
    #[serde(default)]
    pub rotor_inertia_kgm2: f64,
    /// ... and its speed at the largest thrust (rad/s), needed with a rotor inertia.
    #[serde(default)]
    pub rotor_speed_max_radps: f64,
    /// Largest reference speed a trajectory may ask for, (67) (m/s). Default 20.
    #[serde(default = "default_max_speed")]
    pub max_speed_mps: f64,
    /// Largest reference roll-pitch rate norm, (84) (rad/s). Default 20.
    #[serde(default = "default_max_rate")]
    pub max_roll_pitch_rate_radps: f64,
    /// `[vehicle.battery]`: the pack; no battery model when left out.
    pub battery: Option<RawBattery>,
}

fn default_gravity() -> f64 {
    9.81
}
fn default_input_range() -> [f64; 2] {
    [0.0, 1.0]
}
fn default_max_speed() -> f64 {
    20.0
}
fn default_max_rate() -> f64 {
    20.0
}

/// `[vehicle.battery]`; every key defaults to [`BatteryParams::default_3s`].
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBattery {
    /// Open-circuit voltage full (V).
    pub full_v: Option<f64>,
    /// Open-circuit voltage empty (V).
    pub empty_v: Option<f64>,
    /// Capacity (A h).
    pub capacity_ah: Option<f64>,
    /// Charge used at the start (A h).
    pub used_ah: Option<f64>,
    /// Internal resistance (ohm).
    pub resistance_ohm: Option<f64>,
    /// Rotor disk area (m^2).
    pub rotor_area_m2: Option<f64>,
    /// Air density (kg/m^3).
    pub air_density_kgpm3: Option<f64>,
    /// Overall efficiency, in (0, 1].
    pub efficiency: Option<f64>,
    /// k1v of the thrust ratio (1/V).
    pub k1v: Option<f64>,
    /// k0v of the thrust ratio.
    pub k0v: Option<f64>,
}

/// The validated `quad-x` of a scenario: the vehicle, its controller and its mixer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadXConfig {
    /// Its parameters.
    pub params: QuadXParams,
    /// Largest reference speed (m/s).
    pub max_speed_mps: f64,
    /// Largest reference roll-pitch rate norm (rad/s).
    pub max_roll_pitch_rate_radps: f64,
    /// The controller's options.
    pub control: RpgControl,
    /// The mixer's options.
    pub mixing: QuadXMixing,
}

/// How the estimated torque of the body-rate law (63) is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TorqueEstimate {
    /// From the commanded torques through the motors' first-order response (6), (11).
    Model,
    /// From the rotor thrusts the speed controllers report (`plant/esc`) through (1).
    Esc,
}

/// The `rpg` flight law's options (`[controller]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpgControl {
    /// Gains.
    pub gains: RpgGains,
    /// Whether the reference inputs and the law carry the drag terms.
    pub drag_compensation: bool,
    /// The delay the state predictor looks ahead over (s); 0: no predictor.
    pub delay_compensation_s: f64,
    /// The torque estimate.
    pub torque_estimate: TorqueEstimate,
}

/// The `quad-x` allocation's options (`[mixer]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadXMixing {
    /// Algorithm 1 or clipping.
    pub saturation: Saturation,
    /// Algorithm 1's eta_z,assured (N m).
    pub eta_z_assured_nm: f64,
    /// Whether (65) scales the commands with the measured voltage.
    pub battery_compensation: bool,
}

/// The quad-x keys of `[controller]` (read with the table's other keys, [`crate::raw::RawController`]).
#[derive(Debug, Default)]
pub struct RawRpgController {
    /// diag(K_pos) (1/s^2). Default [10, 10, 15].
    pub k_pos: Option<[f64; 3]>,
    /// diag(K_vel) (1/s). Default [4, 4, 6].
    pub k_vel: Option<[f64; 3]>,
    /// k_rp (1/s). Default 12.
    pub k_rp: Option<f64>,
    /// k_y (1/s). Default 5.
    pub k_y: Option<f64>,
    /// diag(Q) of the LQR (61), R = I. Default [0.1, 0.1, 0.1, 0.01, 0.01, 0.01].
    pub lqr_q: Option<[f64; 6]>,
    /// Drag terms in the reference inputs and the law. Default true.
    pub drag_compensation: Option<bool>,
    /// Look-ahead of the state predictor (s). Default 0 (none).
    pub delay_compensation_s: Option<f64>,
    /// `"model"` (default) or `"esc"`.
    pub torque_estimate: Option<TorqueEstimate>,
}

/// The quad-x keys of `[mixer]` (read with the table's other keys, [`crate::raw::RawMixer`]).
#[derive(Debug, Default)]
pub struct RawQuadXMixer {
    /// `"priorities"` (Algorithm 1, default) or `"clip"`.
    pub saturation: Option<SaturationName>,
    /// eta_z,assured (N m). Default 0.
    pub eta_z_assured_nm: Option<f64>,
    /// Battery compensation (65). Default true.
    pub battery_compensation: Option<bool>,
}

/// `[mixer] saturation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SaturationName {
    /// Algorithm 1.
    Priorities,
    /// Clipping.
    Clip,
}

/// Validates a quad-x with its controller and mixer keys.
pub(crate) fn validate(
    c: &Checker,
    v: &RawQuadX,
    ctl: &RawRpgController,
    mix: &RawQuadXMixer,
) -> Result<QuadXConfig, ScenarioError> {
    c.within("vehicle.mass-kg", &[v.mass_kg], 1e-3, 1e3)?;
    c.within("vehicle.inertia-kgm2", &v.inertia_kgm2, 1e-7, 1e3)?;
    c.within("vehicle.arm-length-m", &[v.arm_length_m], 1e-3, 10.0)?;
    c.within("vehicle.gravity-mps2", &[v.gravity_mps2], 1.0, 50.0)?;
    c.within("vehicle.thrust-map-n", &v.thrust_map_n, -1e4, 1e4)?;
    c.within("vehicle.torque-map-nm", &v.torque_map_nm, -1e3, 1e3)?;
    c.within("vehicle.input-range", &v.input_range, -1.0, 1.0)?;
    let [u0, u1] = v.input_range;
    if u0 >= u1 {
        return Err(c.fail(
            "vehicle.input-range",
            format!(
                "must be [low, high] with low < high, got {:?}",
                v.input_range
            ),
        ));
    }
    // The maps must be usable: thrust not negative and rising over the input range (so it
    // can be inverted), drag torque positive where the thrust is.
    let [k2, k1, k0] = v.thrust_map_n;
    let slope = |u: f64| 2.0 * k2 * u + k1;
    let f = |u: f64| (k2 * u + k1) * u + k0;
    if slope(u0) <= 0.0 || slope(u1) <= 0.0 {
        return Err(c.fail("vehicle.thrust-map-n", format!("must rise over the input range (df/du = {:.3} N at u = {u0}, {:.3} N at u = {u1}): the mixer inverts it", slope(u0), slope(u1))));
    }
    // A map fitted to measurements (`launcher identify`) crosses zero at the stopped motor
    // by the measurement's noise: a thousandth of the largest thrust is let pass.
    if f(u0) < -1e-3 * f(u1).abs() {
        return Err(c.fail(
            "vehicle.thrust-map-n",
            format!(
                "gives a negative thrust {:.3e} N at u = {u0} (at most a thousandth of the largest, {:.3e} N, below zero)",
                f(u0),
                f(u1)
            ),
        ));
    }
    let tq = |u: f64| (v.torque_map_nm[0] * u + v.torque_map_nm[1]) * u + v.torque_map_nm[2];
    if let Some(u) = (1..=10)
        .map(|k| u0 + (u1 - u0) * k as f64 / 10.0)
        .find(|&u| tq(u) <= 0.0)
    {
        return Err(c.fail(
            "vehicle.torque-map-nm",
            format!("gives a drag torque {:.4} N m <= 0 at u = {u:.2}", tq(u)),
        ));
    }
    c.within(
        "vehicle.motor-time-constant-s",
        &[v.motor_time_constant_s],
        1e-3,
        1.0,
    )?;
    c.within("vehicle.rotor-drag-per-s", &v.rotor_drag_per_s, 0.0, 10.0)?;
    c.within("vehicle.thrust-kh-per-m", &[v.thrust_kh_per_m], 0.0, 1.0)?;
    c.within("vehicle.drag-torque-a", &v.drag_torque_a, -10.0, 10.0)?;
    c.within("vehicle.drag-torque-b", &v.drag_torque_b, 0.0, 10.0)?;
    c.within(
        "vehicle.rotor-inertia-kgm2",
        &[v.rotor_inertia_kgm2],
        0.0,
        1.0,
    )?;
    c.within(
        "vehicle.rotor-speed-max-radps",
        &[v.rotor_speed_max_radps],
        0.0,
        1e5,
    )?;
    if v.rotor_inertia_kgm2 > 0.0 && v.rotor_speed_max_radps <= 0.0 {
        return Err(c.fail("vehicle.rotor-speed-max-radps", "a rotor inertia needs the rotor's speed at its largest thrust, for its angular momentum"));
    }
    c.positive("vehicle.max-speed-mps", &[v.max_speed_mps], 100.0)?;
    c.positive(
        "vehicle.max-roll-pitch-rate-radps",
        &[v.max_roll_pitch_rate_radps],
        100.0,
    )?;
    let battery = v.battery.as_ref().map(|b| battery(c, b)).transpose()?;
    let params = QuadXParams {
        mass_kg: v.mass_kg,
        inertia_kgm2: v.inertia_kgm2,
        arm_m: v.arm_length_m,
        gravity_mps2: v.gravity_mps2,
        thrust_map: v.thrust_map_n,
        torque_map: v.torque_map_nm,
        input_range: v.input_range,
        motor_time_constant_s: v.motor_time_constant_s,
        drag: Drag {
            d: v.rotor_drag_per_s,
            k_h: v.thrust_kh_per_m,
            a_xy: v.drag_torque_a,
            b: v.drag_torque_b,
            rotor_inertia_kgm2: v.rotor_inertia_kgm2,
            rotor_speed_max_radps: v.rotor_speed_max_radps,
        },
        battery,
    };
    let hover = params.weight_n() / 4.0;
    let [lo, hi] = params.thrust_range_n();
    // At the emptiest voltage the pack gives the least thrust: hover must still fit.
    let weakest = battery.map_or(1.0, |b| 1.0 / b.thrust_ratio(b.empty_v));
    if hover >= hi * weakest || hover <= lo {
        return Err(c.fail("vehicle.thrust-map-n", format!("the hover thrust m g / 4 = {hover:.3} N per rotor is outside the rotor range [{lo:.3}, {:.3}] N{}: the vehicle cannot hover", hi * weakest, if battery.is_some() { " (at the empty battery's voltage)" } else { "" })));
    }
    let d = RpgGains::rpg();
    let gains = RpgGains {
        k_pos: ctl.k_pos.unwrap_or(d.k_pos),
        k_vel: ctl.k_vel.unwrap_or(d.k_vel),
        k_rp: ctl.k_rp.unwrap_or(d.k_rp),
        k_y: ctl.k_y.unwrap_or(d.k_y),
        lqr_q: ctl.lqr_q.unwrap_or(d.lqr_q),
    };
    c.positive("controller.k-pos", &gains.k_pos, 1e4)?;
    c.positive("controller.k-vel", &gains.k_vel, 1e3)?;
    c.positive("controller.k-rp", &[gains.k_rp], 1e3)?;
    c.positive("controller.k-y", &[gains.k_y], 1e3)?;
    c.positive("controller.lqr-q", &gains.lqr_q, 1e6)?;
    if vehicle::quad_x::control::lqr_gain(&params, &gains.lqr_q).is_none() {
        return Err(c.fail(
            "controller.lqr-q",
            "the Riccati equation of (60) has no stabilising solution with this Q",
        ));
    }
    let delay = ctl.delay_compensation_s.unwrap_or(0.0);
    c.within("controller.delay-compensation-s", &[delay], 0.0, 0.2)?;
    let assured = mix.eta_z_assured_nm.unwrap_or(0.0);
    c.within("mixer.eta-z-assured-nm", &[assured], 0.0, 10.0)?;
    let battery_compensation = mix.battery_compensation.unwrap_or(true);
    if battery_compensation && mix.battery_compensation.is_some() && battery.is_none() {
        return Err(c.fail(
            "mixer.battery-compensation",
            "needs a [vehicle.battery] to measure",
        ));
    }
    Ok(QuadXConfig {
        params,
        max_speed_mps: v.max_speed_mps,
        max_roll_pitch_rate_radps: v.max_roll_pitch_rate_radps,
        control: RpgControl {
            gains,
            drag_compensation: ctl.drag_compensation.unwrap_or(true),
            delay_compensation_s: delay,
            torque_estimate: ctl.torque_estimate.unwrap_or(TorqueEstimate::Model),
        },
        mixing: QuadXMixing {
            saturation: match mix.saturation.unwrap_or(SaturationName::Priorities) {
                SaturationName::Priorities => Saturation::Priorities,
                SaturationName::Clip => Saturation::Clip,
            },
            eta_z_assured_nm: assured,
            battery_compensation: battery_compensation && battery.is_some(),
        },
    })
}

fn battery(c: &Checker, b: &RawBattery) -> Result<BatteryParams, ScenarioError> {
    let d = BatteryParams::default_3s();
    let p = BatteryParams {
        full_v: b.full_v.unwrap_or(d.full_v),
        empty_v: b.empty_v.unwrap_or(d.empty_v),
        capacity_ah: b.capacity_ah.unwrap_or(d.capacity_ah),
        used_ah: b.used_ah.unwrap_or(d.used_ah),
        resistance_ohm: b.resistance_ohm.unwrap_or(d.resistance_ohm),
        rotor_area_m2: b.rotor_area_m2.unwrap_or(d.rotor_area_m2),
        air_density_kgpm3: b.air_density_kgpm3.unwrap_or(d.air_density_kgpm3),
        efficiency: b.efficiency.unwrap_or(d.efficiency),
        k1v: b.k1v.unwrap_or(d.k1v),
        k0v: b.k0v.unwrap_or(d.k0v),
    };
    c.positive("vehicle.battery.full-v", &[p.full_v], 100.0)?;
    c.positive("vehicle.battery.empty-v", &[p.empty_v], p.full_v)?;
    if p.empty_v >= p.full_v {
        return Err(c.fail(
            "vehicle.battery.empty-v",
            format!("must be below full-v ({}), got {}", p.full_v, p.empty_v),
        ));
    }
    c.positive("vehicle.battery.capacity-ah", &[p.capacity_ah], 100.0)?;
    c.within("vehicle.battery.used-ah", &[p.used_ah], 0.0, p.capacity_ah)?;
    c.within(
        "vehicle.battery.resistance-ohm",
        &[p.resistance_ohm],
        0.0,
        10.0,
    )?;
    c.positive("vehicle.battery.rotor-area-m2", &[p.rotor_area_m2], 10.0)?;
    c.positive(
        "vehicle.battery.air-density-kgpm3",
        &[p.air_density_kgpm3],
        10.0,
    )?;
    c.positive("vehicle.battery.efficiency", &[p.efficiency], 1.0)?;
    c.within("vehicle.battery.k1v", &[p.k1v], -10.0, 10.0)?;
    c.within("vehicle.battery.k0v", &[p.k0v], -100.0, 100.0)?;
    for v in [p.empty_v, p.full_v] {
        if p.thrust_ratio(v) <= 0.0 {
            return Err(c.fail("vehicle.battery.k1v", format!("the thrust ratio k1v v + k0v is {:.3} at {v} V: it must stay positive over the pack's range", p.thrust_ratio(v))));
        }
    }
    Ok(p)
}

/// `[trajectory]`, by `kind`.
#[derive(Debug)]
pub enum RawTrajectory {
    /// `kind = "hover"`.
    Hover(RawHover),
    /// `kind = "move"`.
    Move(RawMove),
    /// `kind = "circle"`.
    Circle(RawCircle),
    /// `kind = "lemniscate"`.
    Lemniscate(RawLemniscate),
    /// `kind = "waypoints"`.
    Waypoints(RawWaypoints),
}

/// The kinds of `[trajectory] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryKind {
    /// Hold a position.
    Hover,
    /// Minimum-snap move from the initial position.
    Move,
    /// Horizontal circle.
    Circle,
    /// Lemniscate of Gerono.
    Lemniscate,
    /// Minimum snap through timed waypoints.
    Waypoints,
}

/// Keys every trajectory takes.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawHover {
    /// When the trajectory starts (`start-s`); before it the vehicle holds its initial
    /// position. Default 1 s.
    #[serde(default = "one_second", rename = "start-s", with = "units::seconds")]
    pub start_ns: u64,
    /// Position (m). Default the initial position.
    pub position_m: Option<[f64; 3]>,
    /// Heading (rad). Default 0.
    #[serde(default)]
    pub heading_rad: f64,
    /// The window the summary scores tracking over, [from, to] (s of the run). Default the
    /// whole trajectory.
    pub scoring_window_s: Option<[f64; 2]>,
}

/// `kind = "move"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMove {
    /// See [`RawHover::start_ns`].
    #[serde(default = "one_second", rename = "start-s", with = "units::seconds")]
    pub start_ns: u64,
    /// Where to (m).
    pub to_m: [f64; 3],
    /// How long (s).
    pub duration_s: f64,
    /// Heading at the start (rad). Default 0.
    #[serde(default)]
    pub heading_rad: f64,
    /// Heading at the end (rad). Default the start's.
    pub heading_to_rad: Option<f64>,
    /// See [`RawHover::scoring_window_s`].
    pub scoring_window_s: Option<[f64; 2]>,
}

/// `kind = "circle"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawCircle {
    /// See [`RawHover::start_ns`].
    #[serde(default = "one_second", rename = "start-s", with = "units::seconds")]
    pub start_ns: u64,
    /// Centre (m); the circle starts at centre + (radius, 0, 0).
    pub center_m: [f64; 3],
    /// Radius (m).
    pub radius_m: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// Loops at full speed.
    pub loops: f64,
    /// Ramp from rest to full speed, and back (s). Default 2.
    #[serde(default = "two")]
    pub ramp_s: f64,
    /// Heading (rad). Default 0.
    #[serde(default)]
    pub heading_rad: f64,
    /// The loops the summary scores, [first, last] (1-based, of the full-speed loops).
    /// Default [2, loops].
    pub scoring_loops: Option<[f64; 2]>,
    /// Or a window of the run (s); not with `scoring-loops`.
    pub scoring_window_s: Option<[f64; 2]>,
}

/// `kind = "lemniscate"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawLemniscate {
    /// See [`RawHover::start_ns`].
    #[serde(default = "one_second", rename = "start-s", with = "units::seconds")]
    pub start_ns: u64,
    /// Centre (m), where it starts.
    pub center_m: [f64; 3],
    /// Half-width a (m): x = a sin theta, y = (a / 2) sin 2 theta.
    pub size_m: f64,
    /// Speed at its fastest point, the centre (m/s).
    pub peak_speed_mps: f64,
    /// Figures at full speed.
    pub loops: f64,
    /// See [`RawCircle::ramp_s`].
    #[serde(default = "two")]
    pub ramp_s: f64,
    /// Heading (rad). Default 0.
    #[serde(default)]
    pub heading_rad: f64,
    /// See [`RawCircle::scoring_loops`].
    pub scoring_loops: Option<[f64; 2]>,
    /// See [`RawCircle::scoring_window_s`].
    pub scoring_window_s: Option<[f64; 2]>,
}

/// `kind = "waypoints"`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawWaypoints {
    /// See [`RawHover::start_ns`].
    #[serde(default = "one_second", rename = "start-s", with = "units::seconds")]
    pub start_ns: u64,
    /// Heading at the initial position (rad). Default 0.
    #[serde(default)]
    pub heading_rad: f64,
    /// `[[trajectory.points]]`: after the initial position, in time order.
    pub points: Vec<RawPoint>,
    /// See [`RawHover::scoring_window_s`].
    pub scoring_window_s: Option<[f64; 2]>,
}

/// `[[trajectory.points]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawPoint {
    /// Time from the trajectory's start (s).
    pub t_s: f64,
    /// Position (m).
    pub position_m: [f64; 3],
    /// Heading (rad). Default the previous point's.
    pub heading_rad: Option<f64>,
}

fn one_second() -> u64 {
    1_000_000_000
}
fn two() -> f64 {
    2.0
}

/// `[trajectory]` by its kind.
pub fn raw(file: &Path, table: Table) -> Result<RawTrajectory, ScenarioError> {
    let (kind, rest): (TrajectoryKind, Value) =
        crate::decode::tagged(file, "trajectory", "kind", table)?;
    use crate::decode::decode;
    let p = "trajectory";
    Ok(match kind {
        TrajectoryKind::Hover => RawTrajectory::Hover(decode(file, p, rest)?),
        TrajectoryKind::Move => RawTrajectory::Move(decode(file, p, rest)?),
        TrajectoryKind::Circle => RawTrajectory::Circle(decode(file, p, rest)?),
        TrajectoryKind::Lemniscate => RawTrajectory::Lemniscate(decode(file, p, rest)?),
        TrajectoryKind::Waypoints => RawTrajectory::Waypoints(decode(file, p, rest)?),
    })
}

/// The validated `[trajectory]`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryConfig {
    /// The trajectory, in time from its start.
    pub trajectory: Trajectory,
    /// When it starts (ns of the run).
    pub start_ns: u64,
    /// The scoring window, [from, to] (ns of the run).
    pub scoring_ns: (u64, u64),
}

impl TrajectoryConfig {
    /// The reference at run time `t_ns` (the trajectory's start at rest before it starts,
    /// its end at rest after it ends).
    pub fn sample(&self, t_ns: u64) -> vehicle::trajectory::FlatOutput {
        let t = (t_ns as f64 - self.start_ns as f64) * 1e-9;
        self.trajectory.sample(t)
    }

    /// When it ends (ns of the run).
    pub fn end_ns(&self) -> u64 {
        self.start_ns + (self.trajectory.duration_s() * 1e9).round() as u64
    }
}

const FAR_M: f64 = 1e4;
/// Largest heading (rad): ten turns either way.
const TURNS_RAD: f64 = 20.0 * std::f64::consts::PI;

fn window(
    c: &Checker,
    key: &str,
    w: [f64; 2],
    start_ns: u64,
    end_ns: u64,
) -> Result<(u64, u64), ScenarioError> {
    c.within(key, &w, 0.0, 3600.0)?;
    let (a, b) = ((w[0] * 1e9).round() as u64, (w[1] * 1e9).round() as u64);
    if a >= b {
        return Err(c.fail(key, format!("must be [from, to] with from < to, got {w:?}")));
    }
    let _ = (start_ns, end_ns);
    Ok((a, b))
}

/// Validates the trajectory from the initial position `initial` and checks it against the
/// vehicle by seed 002 section 5.1: speed (67), collective thrust (68) against the rotors'
/// range, roll-pitch rate norm (84).
pub(crate) fn trajectory(
    c: &Checker,
    t: &RawTrajectory,
    initial: [f64; 3],
    q: &QuadXConfig,
    time_limit_ns: u64,
) -> Result<TrajectoryConfig, ScenarioError> {
    let init = Vector3::from(initial);
    let near = |key: &str, start: Vector3<f64>, what: &str| -> Result<(), ScenarioError> {
        if (start - init).norm() > 1e-3 {
            return Err(c.fail(key, format!("puts the start of the {what} at [{:.3}, {:.3}, {:.3}] m, which must be initial.position-m {initial:?} (the vehicle starts at rest on its reference)", start[0], start[1], start[2])));
        }
        Ok(())
    };
    let (traj, start_ns, scoring) = match t {
        RawTrajectory::Hover(h) => {
            let pos = h.position_m.unwrap_or(initial);
            c.within("trajectory.position-m", &pos, -FAR_M, FAR_M)?;
            c.within(
                "trajectory.heading-rad",
                &[h.heading_rad],
                -TURNS_RAD,
                TURNS_RAD,
            )?;
            (
                Trajectory::Hover {
                    pos: Vector3::from(pos),
                    heading: h.heading_rad,
                },
                h.start_ns,
                h.scoring_window_s,
            )
        }
        RawTrajectory::Move(m) => {
            c.within("trajectory.to-m", &m.to_m, -FAR_M, FAR_M)?;
            c.within(
                "trajectory.heading-rad",
                &[m.heading_rad],
                -TURNS_RAD,
                TURNS_RAD,
            )?;
            if let Some(h) = m.heading_to_rad {
                c.within("trajectory.heading-to-rad", &[h], -TURNS_RAD, TURNS_RAD)?;
            }
            c.within("trajectory.duration-s", &[m.duration_s], 0.1, 3600.0)?;
            let h1 = m.heading_to_rad.unwrap_or(m.heading_rad);
            let pts = [
                [initial[0], initial[1], initial[2], m.heading_rad],
                [m.to_m[0], m.to_m[1], m.to_m[2], h1],
            ];
            let ms =
                MinSnap::new(&pts, &[0.0, m.duration_s]).map_err(|e| c.fail("trajectory", e))?;
            (Trajectory::MinSnap(ms), m.start_ns, m.scoring_window_s)
        }
        RawTrajectory::Circle(k) => {
            c.within("trajectory.center-m", &k.center_m, -FAR_M, FAR_M)?;
            c.within("trajectory.radius-m", &[k.radius_m], 0.05, 1e3)?;
            c.within(
                "trajectory.heading-rad",
                &[k.heading_rad],
                -TURNS_RAD,
                TURNS_RAD,
            )?;
            c.within("trajectory.speed-mps", &[k.speed_mps], 0.01, 100.0)?;
            c.within("trajectory.loops", &[k.loops], 0.0, 1e4)?;
            c.within("trajectory.ramp-s", &[k.ramp_s], 0.1, 60.0)?;
            let tr = Trajectory::circle(
                Vector3::from(k.center_m),
                k.radius_m,
                k.speed_mps,
                k.loops,
                k.ramp_s,
                k.heading_rad,
            );
            near("trajectory.center-m", tr.sample(0.0).pos, "circle")?;
            let scoring = loops_window(
                c,
                &tr,
                k.scoring_loops,
                k.scoring_window_s,
                k.loops,
                k.start_ns,
            )?;
            (tr, k.start_ns, scoring)
        }
        RawTrajectory::Lemniscate(k) => {
            c.within("trajectory.center-m", &k.center_m, -FAR_M, FAR_M)?;
            c.within("trajectory.size-m", &[k.size_m], 0.05, 1e3)?;
            c.within(
                "trajectory.heading-rad",
                &[k.heading_rad],
                -TURNS_RAD,
                TURNS_RAD,
            )?;
            c.within(
                "trajectory.peak-speed-mps",
                &[k.peak_speed_mps],
                0.01,
                100.0,
            )?;
            c.within("trajectory.loops", &[k.loops], 0.0, 1e4)?;
            c.within("trajectory.ramp-s", &[k.ramp_s], 0.1, 60.0)?;
            let tr = Trajectory::lemniscate(
                Vector3::from(k.center_m),
                k.size_m,
                k.peak_speed_mps,
                k.loops,
                k.ramp_s,
                k.heading_rad,
            );
            near("trajectory.center-m", tr.sample(0.0).pos, "lemniscate")?;
            let scoring = loops_window(
                c,
                &tr,
                k.scoring_loops,
                k.scoring_window_s,
                k.loops,
                k.start_ns,
            )?;
            (tr, k.start_ns, scoring)
        }
        RawTrajectory::Waypoints(w) => {
            if w.points.is_empty() {
                return Err(c.fail(
                    "trajectory.points",
                    "needs at least one [[trajectory.points]] item",
                ));
            }
            c.within(
                "trajectory.heading-rad",
                &[w.heading_rad],
                -TURNS_RAD,
                TURNS_RAD,
            )?;
            let mut pts = vec![[initial[0], initial[1], initial[2], w.heading_rad]];
            let mut times = vec![0.0];
            for (i, p) in w.points.iter().enumerate() {
                let key = format!("trajectory.points[{i}]");
                c.within(&format!("{key}.position-m"), &p.position_m, -FAR_M, FAR_M)?;
                c.within(&format!("{key}.t-s"), &[p.t_s], 0.0, 3600.0)?;
                if let Some(h) = p.heading_rad {
                    c.within(&format!("{key}.heading-rad"), &[h], -TURNS_RAD, TURNS_RAD)?;
                }
                let before = *times.last().unwrap_or(&0.0);
                if p.t_s < before + 0.1 {
                    return Err(c.fail(
                        &format!("{key}.t-s"),
                        format!(
                            "must be at least 0.1 s after the point before ({before} s), got {}",
                            p.t_s
                        ),
                    ));
                }
                let heading = p.heading_rad.unwrap_or(pts.last().map_or(0.0, |l| l[3]));
                pts.push([p.position_m[0], p.position_m[1], p.position_m[2], heading]);
                times.push(p.t_s);
            }
            let ms = MinSnap::new(&pts, &times).map_err(|e| c.fail("trajectory.points", e))?;
            (Trajectory::MinSnap(ms), w.start_ns, w.scoring_window_s)
        }
    };
    c.ticks("trajectory.start-s", start_ns, 0, 3_600_000_000_000, "")?;
    let end_ns = start_ns + (traj.duration_s() * 1e9).round() as u64;
    let scoring_ns = match scoring {
        Some(w) => window(c, "trajectory.scoring-window-s", w, start_ns, end_ns)?,
        // A hover (no duration) is scored to the time limit.
        None if end_ns == start_ns => (start_ns, time_limit_ns.max(start_ns + 1)),
        None => (start_ns, end_ns),
    };
    let tc = TrajectoryConfig {
        trajectory: traj,
        start_ns,
        scoring_ns,
    };
    feasible(c, &tc, q)?;
    Ok(tc)
}

fn loops_window(
    c: &Checker,
    tr: &Trajectory,
    loops: Option<[f64; 2]>,
    window_s: Option<[f64; 2]>,
    n: f64,
    start_ns: u64,
) -> Result<Option<[f64; 2]>, ScenarioError> {
    if loops.is_some() && window_s.is_some() {
        return Err(c.fail(
            "trajectory.scoring-loops",
            "give scoring-loops or scoring-window-s, not both",
        ));
    }
    if let Some(w) = window_s {
        return Ok(Some(w));
    }
    let [a, b] = loops.unwrap_or([2.0_f64.min(n.max(1.0)), n.max(1.0)]);
    if loops.is_some() && !(1.0 <= a && a <= b && b <= n) {
        return Err(c.fail(
            "trajectory.scoring-loops",
            format!("must be [first, last] with 1 <= first <= last <= loops ({n}), got [{a}, {b}]"),
        ));
    }
    let (from, to) = tr.loops_window(a, b).unwrap_or((0.0, tr.duration_s()));
    let s = start_ns as f64 * 1e-9;
    Ok(Some([s + from, s + to.max(from + 1e-3)]))
}

/// Section 5.1's check of the reference against the vehicle, every 5 ms.
fn feasible(c: &Checker, tc: &TrajectoryConfig, q: &QuadXConfig) -> Result<(), ScenarioError> {
    let p = &q.params;
    let [lo, hi] = p.thrust_range_n();
    let weakest = p.battery.map_or(1.0, |b| 1.0 / b.thrust_ratio(b.empty_v));
    let c_max = 4.0 * hi * weakest / p.mass_kg;
    let c_min = 4.0 * lo / p.mass_kg;
    let dur = tc.trajectory.duration_s();
    let n = (dur / 0.005).ceil() as usize;
    let g = Vector3::new(0.0, 0.0, -p.gravity_mps2);
    for k in 0..=n {
        let t = (k as f64 * 0.005).min(dur);
        let s = tc.trajectory.sample(t);
        let at = (tc.start_ns as f64 * 1e-9) + t;
        let speed = s.vel.norm();
        if speed > q.max_speed_mps {
            return Err(c.fail("trajectory", format!("asks for {speed:.2} m/s at t = {at:.3} s, above vehicle.max-speed-mps = {} (seed 002 eq. 67)", q.max_speed_mps)));
        }
        // (68), with the drag the vehicle flies with.
        let r = reference_inputs(&s, p.drag.d, p.drag.k_h, p.gravity_mps2, None);
        let thrust = r.thrust_cmd;
        if thrust > c_max || thrust < c_min {
            return Err(c.fail("trajectory", format!("asks for a collective thrust of {thrust:.2} m/s^2 at t = {at:.3} s, outside what the rotors give, [{c_min:.2}, {c_max:.2}] m/s^2{} (seed 002 eq. 68 with the rotor drag)", if p.battery.is_some() { " at the empty battery's voltage" } else { "" })));
        }
        // (84).
        let f = s.acc - g;
        let fj = s.jerk / f.norm();
        let ez = f / f.norm();
        let rate = (fj.norm_squared() - ez.dot(&fj).powi(2)).max(0.0).sqrt();
        if rate > q.max_roll_pitch_rate_radps {
            return Err(c.fail("trajectory", format!("asks for a roll-pitch rate of {rate:.2} rad/s at t = {at:.3} s, above vehicle.max-roll-pitch-rate-radps = {} (seed 002 eq. 84)", q.max_roll_pitch_rate_radps)));
        }
        if t >= dur {
            break;
        }
    }
    Ok(())
}
