//! Wire types, topic names and quality of service of the flight stack.
//!
//! This crate is the contract between the processes: every payload is a fixed-size
//! `#[repr(C)]` struct with an explicit, versioned iceoryx2 type name, pinned in size
//! by a compile-time assertion. It holds no logic.
//!
//! # Conventions (fixed once, for every process)
//!
//! - Ground frame `g`: z up, gravity `-g e3` (seed 000 eq. 16). Body frame `b`: at the
//!   centre of mass, x forward, y left, z up.
//! - Attitude: Euler angles 1-2-3 `(phi, theta, psi)` of seed 000, with the
//!   ground-to-body attitude matrix `D^{b/g} = R3(psi) R2(theta) R1(phi)` (elementary
//!   *attitude* rotations, `v_b = D^{b/g} v_g`). Quaternions are Hamilton, `[w, x, y, z]`,
//!   and rotate body vectors into the ground frame: `v_g = q (x) v_b (x) q*`, so their
//!   rotation matrix is `(D^{b/g})^T`.
//! - Rotors of the x-shaped vehicle are numbered counter-clockwise seen from above,
//!   rotor 1 at +45 deg (front left), rotor 2 at +135 deg, 3 at -135 deg, 4 at -45 deg;
//!   rotor `i` spins with sign `(-1)^(i+1)` (seed 000 eq. 2). Arrays over rotors are
//!   indexed `i - 1`.
//! - Units are SI and appear in field names: `_m`, `_mps`, `_rad`, `_radps`, `_n`, `_nm`.
//! - Times: simulated time in integer nanoseconds (`_ns`), so 1 kHz ticks never drift.

use bytemuck::{Pod, Zeroable};

// The wire types' bytes are their little-endian CDR (`Payload::wire_bytes`).
#[cfg(not(target_endian = "little"))]
compile_error!(
    "the wire types' bytes are their little-endian CDR: a big-endian target needs a byte swap in the recorder"
);
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Nanoseconds of simulated time per plant tick (1 kHz).
pub const TICK_NS: u64 = 1_000_000;

/// The commander's connection check, `commander/check`: one every 5 data sets of its 10 ms
/// telemetry (seed 003: the GUI checks the link every 5 data sets), 50 ms of simulated time.
pub const CHECK_PERIOD_NS: u64 = 50_000_000;

/// The common header of every message.
///
/// End-to-end latency is `wall_publish_ns` of a consumer's output minus that of the
/// sensor sample named by `source_sim_time_ns`.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.Header.v1")]
pub struct Header {
    /// Per-publisher sequence number, starting at 0, increasing by one per message.
    pub seq: u64,
    /// Simulated time of the sample this message describes.
    pub sim_time_ns: u64,
    /// Simulated time of the sensor sample (the plant tick) this message was computed from.
    pub source_sim_time_ns: u64,
    /// `CLOCK_MONOTONIC` at publish, in nanoseconds.
    pub wall_publish_ns: u64,
}
const _: () = assert!(size_of::<Header>() == 32);

/// Access to the common header of a message, for the transport layer.
pub trait Stamped {
    /// The header.
    fn header(&self) -> &Header;
    /// The header, to stamp.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )*};
}
stamped!(
    Truth,
    Imu,
    Mocap,
    Range,
    Hops,
    EstimatedState,
    Setpoint,
    Wrench,
    Actuators,
    Health,
    RunControl,
    Plan,
    Event,
    Esc,
    Battery,
    Reference,
    Check
);

/// `plant/truth`, 1 kHz: the true rigid-body state and the actuator state applied.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.Truth.v2")]
pub struct Truth {
    /// Common header; `sim_time_ns` is the time of this state.
    pub header: Header,
    /// Position of the centre of mass in the ground frame.
    pub pos_g_m: [f64; 3],
    /// Euler angles 1-2-3 `(phi, theta, psi)` of seed 000.
    pub euler_rad: [f64; 3],
    /// Velocity in the ground frame.
    pub vel_g_mps: [f64; 3],
    /// Angular velocity of the body w.r.t. ground, in the body frame.
    pub omega_b_radps: [f64; 3],
    /// Unit quaternion `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
    /// Rotor spin rates applied over the step that ended at this state (at tick 0: the
    /// initial actuator state, hover).
    pub spin_radps: [f64; 4],
    /// Rotor tilt angles epsilon (axis 1) applied.
    pub tilt_eps_rad: [f64; 4],
    /// Rotor tilt angles eta (axis 2) applied.
    pub tilt_eta_rad: [f64; 4],
    /// Force of the rotors in the body frame over that step, from the applied actuator
    /// state (seed 000 eq. 4). For a `quad-x`: every non-gravitational force at the state,
    /// the rotors' thrust with the k_h term and the rotor drag (seed 002 eq. 8, 13), which is
    /// what its accelerometer measures.
    pub force_b_n: [f64; 3],
    /// Torque of the rotors in the body frame over that step (seed 000 eq. 5).
    pub torque_b_nm: [f64; 3],
    /// Cumulative count of actuator values the plant had to clamp to physical limits.
    pub clamp_count: u64,
    /// Cumulative count of ticks whose actuator command had not arrived in time
    /// (realtime mode only; lockstep waits).
    pub late_commands: u64,
    /// Bit `3 (i-1) + k` set when, on that step, value `k` (0 spin, 1 eps, 2 eta) of rotor `i`
    /// was clamped.
    pub clamped_mask: u32,
    /// 1 when the body is on the ground plane z = 0 at this state (held there by it), else
    /// 0. (It was `reserved`, always 0, before the plant had a ground: a JSON recording of
    /// then has no `ground_contact`, read as 0.)
    #[serde(default)]
    pub ground_contact: u32,
    /// Thrust of each rotor at this state (N): for a `quad-x` its first-order rotor state
    /// (seed 002 eq. 6); for a `tilt-quad` k^f omega^2.
    pub rotor_thrust_n: [f64; 4],
}
const _: () = assert!(size_of::<Truth>() == 360);

impl Truth {
    /// The state as x of seed 000 eq. (14): `(r_g, alpha, v_g, omega_b)`, the layout of
    /// [`EstimatedState::x`].
    pub fn x(&self) -> [f64; 12] {
        let (r, a, v, w) = (
            self.pos_g_m,
            self.euler_rad,
            self.vel_g_mps,
            self.omega_b_radps,
        );
        [
            r[0], r[1], r[2], a[0], a[1], a[2], v[0], v[1], v[2], w[0], w[1], w[2],
        ]
    }
}

/// `plant/imu`, 1 kHz: gyro and accelerometer at the tick's state.
///
/// The accelerometer measures the specific force, the non-gravitational force per unit
/// mass in the body frame (seed 002 App. C): at hover it reads +g along body z, in free fall
/// zero; it never measures gravity.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.Imu.v1")]
pub struct Imu {
    /// Common header; `sim_time_ns` is the sample time.
    pub header: Header,
    /// Angular rate, body frame (rad/s): truth plus bias plus noise.
    pub gyro_radps: [f64; 3],
    /// Specific force, body frame (m/s^2): truth plus bias plus noise.
    pub accel_mps2: [f64; 3],
}
const _: () = assert!(size_of::<Imu>() == 80);

/// `plant/mocap`, 100 Hz: motion-capture position and attitude, delayed.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.Mocap.v1")]
pub struct Mocap {
    /// Common header; `sim_time_ns` is the arrival time, `source_sim_time_ns` the sample
    /// time (their difference is the latency).
    pub header: Header,
    /// Position, ground frame (m).
    pub pos_g_m: [f64; 3],
    /// Attitude, unit quaternion `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
}
const _: () = assert!(size_of::<Mocap>() == 88);

/// `plant/range`, 50 Hz: distance to the ground along the body's -z axis.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.Range.v1")]
pub struct Range {
    /// Common header; `sim_time_ns` is the sample time.
    pub header: Header,
    /// Distance (m); meaningful only when `valid` is 1.
    pub distance_m: f64,
    /// 1: an echo; 0: none (out of range or lost).
    pub valid: u32,
    /// Reserved, zero.
    pub reserved: u32,
}
const _: () = assert!(size_of::<Range>() == 48);

/// Latency samples per [`Hops`] message.
pub const HOPS_PER_MESSAGE: usize = 32;

/// `estimator/hops`, in timing runs only (`launcher timing`): the plant-to-estimator hop
/// measured over iceoryx2 and, side by side in the same two processes, over a Unix domain
/// datagram socket (the baseline). Each latency is from the sender's `CLOCK_MONOTONIC`
/// stamp before sending to the receiver's after waking with the message.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.estimator.Hops.v1")]
pub struct Hops {
    /// Common header.
    pub header: Header,
    /// Valid entries of `iceoryx2_ns`.
    pub iceoryx2_count: u32,
    /// Valid entries of `uds_ns`.
    pub uds_count: u32,
    /// iceoryx2 hop latencies (ns).
    pub iceoryx2_ns: [u32; HOPS_PER_MESSAGE],
    /// Unix-socket hop latencies (ns).
    pub uds_ns: [u32; HOPS_PER_MESSAGE],
}
const _: () = assert!(size_of::<Hops>() == 296);

pub mod corrupt;

/// Health of an estimate, bit flags of [`EstimatedState::health`].
pub mod estimate_health {
    /// Every input fresh and valid.
    pub const OK: u32 = 0;
    /// An input was rejected on this step; the last valid one is held.
    pub const INPUT_REJECTED: u32 = 1;
    /// No motion-capture sample accepted for more than 50 ms: position and attitude run on
    /// the IMU alone (and the range sensor for altitude).
    pub const MOCAP_STALE: u32 = 2;
    /// No range sample accepted for more than 100 ms.
    pub const RANGE_STALE: u32 = 4;
    /// An IMU sample was missing: the estimate was propagated without it.
    pub const IMU_GAP: u32 = 8;
}

/// Estimator modes, [`EstimatedState::mode`].
pub mod estimator_mode {
    /// Passed through from `plant/truth`.
    pub const TRUTH: u32 = 0;
    /// Filtered from the simulated sensors.
    pub const FILTER: u32 = 1;
    /// Seed 003's complementary filter: attitude and altitude only.
    pub const COMPLEMENTARY: u32 = 2;
}

/// `estimator/state`, 1 kHz: the state estimate x of seed 000 eq. (14).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.estimator.State.v2")]
pub struct EstimatedState {
    /// Common header.
    pub header: Header,
    /// `x = (r_g, alpha, v_g, omega_b)`, seed 000 eq. (14): position (m), Euler 1-2-3 (rad),
    /// velocity (m/s), body rates (rad/s).
    pub x: [f64; 12],
    /// Unit quaternion `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
    /// Variance of each component of `x` (the covariance's diagonal; its units squared).
    /// The attitude's three entries are the variances of the attitude error as a small
    /// rotation about the body axes. Zero in mode `truth`.
    pub variance: [f64; 12],
    /// Bit flags of [`estimate_health`].
    pub health: u32,
    /// One of [`estimator_mode`].
    pub mode: u32,
}
const _: () = assert!(size_of::<EstimatedState>() == 264);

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

/// Controller modes, [`Wrench::mode`].
pub mod control_mode {
    /// Following the commanded setpoint, or a fresh plan.
    pub const NOMINAL: u32 = 0;
    /// No setpoint or plan yet, or the plan's horizon ran out: holding a position.
    pub const HOLD: u32 = 1;
    /// Plans stopped coming: following the last one, shifted by time.
    pub const STALE_PLAN: u32 = 2;
    /// No fresh state estimate: dead reckoning from the last one on the IMU, level attitude,
    /// descending at the scenario's rate (ARCHITECTURE.md's estimator fallback).
    pub const DESCENT: u32 = 3;
}

/// `controller/wrench`, 1 kHz: u = (f_b, tau_b) of seed 000 eq. (6).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.controller.Wrench.v1")]
pub struct Wrench {
    /// Common header.
    pub header: Header,
    /// Control force in the body frame.
    pub force_b_n: [f64; 3],
    /// Control torque in the body frame.
    pub torque_b_nm: [f64; 3],
    /// Index of the mission item in force, or `u32::MAX` when none.
    pub setpoint_index: u32,
    /// One of [`control_mode`].
    pub mode: u32,
}
const _: () = assert!(size_of::<Wrench>() == 88);

/// Saturation flags, [`Actuators::saturation`].
pub mod saturation {
    /// Bit of rotor `i` (1-based) and value `k` (0 spin, 1 eps, 2 eta): `1 << (3 (i-1) + k)`,
    /// set when the unsaturated demand of that value lies outside its bound.
    pub const fn rotor_bit(rotor: usize, value: usize) -> u32 {
        1 << (3 * (rotor - 1) + value)
    }
    /// The commanded wrench was not achievable: the published one is the prioritised nearest.
    pub const WRENCH_NOT_ACHIEVED: u32 = 1 << 12;
    /// Limits are off for this run: the demand is applied as it is.
    pub const LIMITS_OFF: u32 = 1 << 13;
    /// The allocation solver failed; the previous command is held.
    pub const SOLVER_FAILED: u32 = 1 << 14;
    /// Rotor `rotor` (1-based) is taken for failed (its telemetry does not follow its
    /// commands): the allocation runs on the other three, counting its measured thrust.
    pub const fn rotor_failed(rotor: usize) -> u32 {
        1 << (16 + rotor - 1)
    }
    /// Every bit of [`rotor_failed`].
    pub const ROTORS_FAILED: u32 = 0xf << 16;
}

/// How the mixer allocated, [`Actuators::alloc_method`].
pub mod alloc_method {
    /// Closed form: the minimum-norm solution lies inside the admissible set.
    pub const CLOSED_FORM: u32 = 0;
    /// One QP: achievable, but some limit is active.
    pub const QP: u32 = 1;
    /// Not achievable: the prioritised cascade of QPs.
    pub const PRIORITISED: u32 = 2;
    /// Limits off: the unconstrained solution.
    pub const UNCONSTRAINED: u32 = 3;
    /// Solver failure: previous command held.
    pub const HELD: u32 = 4;
    /// `quad-x`: the iterative mixing (seed 002 section 4.2.3), every rotor in range.
    pub const MIXED: u32 = 5;
    /// `quad-x`: Algorithm 1 met the demand's roll and pitch (and perhaps the collective
    /// thrust) by giving up yaw torque, then collective thrust.
    pub const SATURATION_PRIORITIES: u32 = 6;
    /// `quad-x`: rotors clipped to their range (plain clipping, or Algorithm 1's last
    /// resort).
    pub const CLIPPED: u32 = 7;
}

/// `mixer/actuators`, 1 kHz: per rotor spin rate and tilt angles, beside the unsaturated
/// demand, with saturation flags.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.mixer.Actuators.v3")]
pub struct Actuators {
    /// Common header.
    pub header: Header,
    /// Commanded spin rates omega_i.
    pub spin_radps: [f64; 4],
    /// Commanded tilt angles epsilon_i (axis 1).
    pub tilt_eps_rad: [f64; 4],
    /// Commanded tilt angles eta_i (axis 2).
    pub tilt_eta_rad: [f64; 4],
    /// Spin rates of the unconstrained allocation (what the wrench demands).
    pub demand_spin_radps: [f64; 4],
    /// Tilt epsilon of the unconstrained allocation.
    pub demand_eps_rad: [f64; 4],
    /// Tilt eta of the unconstrained allocation.
    pub demand_eta_rad: [f64; 4],
    /// Force the command achieves, body frame (Gamma z).
    pub force_b_n: [f64; 3],
    /// Torque the command achieves, body frame (Gamma z).
    pub torque_b_nm: [f64; 3],
    /// Force demanded by the controller.
    pub demand_force_b_n: [f64; 3],
    /// Torque demanded by the controller.
    pub demand_torque_b_nm: [f64; 3],
    /// Flags of [`saturation`].
    pub saturation: u32,
    /// One of [`alloc_method`].
    pub alloc_method: u32,
    /// QPs solved for this command.
    pub qp_solves: u32,
    /// One of [`failsafe`]: why this command is not the allocation of a fresh wrench.
    pub failsafe: u32,
    /// `quad-x`: the motor inputs u_i sent to the speed controllers (seed 002 eq. 3), in the
    /// vehicle's input range; zero for a `tilt-quad`, whose command is `spin_radps`.
    pub motor_input: [f64; 4],
    /// `quad-x`: the rotor thrusts the inputs command, after saturation (N).
    pub thrust_n: [f64; 4],
    /// `quad-x`: the rotor thrusts of the unsaturated iterative mixing (N).
    pub demand_thrust_n: [f64; 4],
}
const _: () = assert!(size_of::<Actuators>() == 432);

/// The mixer's link states, [`Actuators::failsafe`].
pub mod failsafe {
    /// The allocation of a fresh wrench command.
    pub const NONE: u32 = 0;
    /// The wrench is late but within its timeout: the last valid allocation, held.
    pub const HOLD_LAST: u32 = 1;
    /// Link lost (seed 003): every motor off.
    pub const MOTORS_OFF: u32 = 2;
    /// Link lost, the scenario asks for a controlled descent: level, below-hover thrust.
    pub const DESCEND: u32 = 3;
    /// The commander's connection checks stopped for longer than the mixer's
    /// `commander-check-timeout-s` (seed 003): every motor at 0, for the rest of the run.
    pub const COMMANDER_LOST: u32 = 4;
}

/// Service states, [`Health::state`].
pub mod service_state {
    /// Setting up ports.
    pub const STARTING: u32 = 0;
    /// Every port created: ready for the first input.
    pub const READY: u32 = 1;
    /// Processing inputs.
    pub const RUNNING: u32 = 2;
    /// Running on a fallback.
    pub const DEGRADED: u32 = 3;
    /// Stopping on request; the counters are final.
    pub const STOPPING: u32 = 4;
    /// The plant, lockstep: held before the tick `header.sim_time_ns` (every other service
    /// done with the tick before) until the launcher has played a fault on a process and
    /// says [`super::run_command::RESUME`].
    pub const PAUSED: u32 = 5;
}

/// `health/<service>`, 10 Hz of simulated time and on change.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.health.Health.v2")]
pub struct Health {
    /// Common header; `sim_time_ns` is the time of the last input processed.
    pub header: Header,
    /// One of [`service_state`].
    pub state: u32,
    /// Process id of the service.
    pub pid: u32,
    /// Steps (outputs) computed.
    pub steps: u64,
    /// Inputs rejected (non-finite, out of bounds, stale, out of order).
    pub rejected_inputs: u64,
    /// Deadlines missed (late inputs in realtime mode).
    pub deadline_misses: u64,
    /// Steps on which a limit was active (mixer: saturation; plant: clamping).
    pub limit_events: u64,
    /// Sum over steps of the wall time from input to published output.
    pub step_wall_ns_total: u64,
    /// Largest wall time of one step.
    pub step_wall_ns_max: u64,
    /// Service-specific counter (mixer: QPs solved; guidance: SQP iterations; recorder:
    /// sequence gaps).
    pub extra: u64,
    /// Inputs connected to at least one publisher (the recorder: topics it records).
    pub inputs_connected: u32,
    /// Inputs the service expects.
    pub inputs_expected: u32,
    /// Why the service is not doing its job, one of [`health_reason`] (0: nothing wrong).
    pub reason: u32,
    /// Zero.
    pub reserved: u32,
    /// Service name, NUL-padded ASCII.
    pub service: [u8; 16],
}
const _: () = assert!(size_of::<Health>() == 128);

/// [`Health::reason`]: why a service is not doing its job.
pub mod health_reason {
    /// Nothing wrong.
    pub const NONE: u32 = 0;
    /// Guidance: no plan accepted for the stated time, the solves ran out of their budget
    /// (wall clock or iterations) before an acceptable iterate.
    pub const NO_PLAN_BUDGET: u32 = 1;
    /// Guidance: no plan accepted, the line search could not decrease the merit function.
    pub const NO_PLAN_STALLED: u32 = 2;
    /// Guidance: no plan accepted, a subproblem could not be solved.
    pub const NO_PLAN_SUBPROBLEM: u32 = 3;
    /// Guidance: no plan accepted, the iterates broke the dynamics or the rotor sets by more
    /// than the acceptance tolerance.
    pub const NO_PLAN_INFEASIBLE: u32 = 4;
    /// No input accepted for the stated time: every state received was rejected.
    pub const REJECTED_STATE: u32 = 5;
    /// Bridge: its link to the other hosts is cut (a `link-cut` fault): its Zenoh session
    /// is closed, nothing is carried either way.
    pub const LINK_CUT: u32 = 6;
    /// Bridge: the session is open again, and no message has come back over it yet.
    pub const LINK_RECONNECTING: u32 = 7;

    /// A readable name of a reason.
    pub const fn describe(reason: u32) -> &'static str {
        match reason {
            NONE => "ok",
            NO_PLAN_BUDGET => "no plan accepted: the solves ran out of their budget",
            NO_PLAN_STALLED => "no plan accepted: the SQP line search stalled",
            NO_PLAN_SUBPROBLEM => "no plan accepted: a QP subproblem failed",
            NO_PLAN_INFEASIBLE => {
                "no plan accepted: the iterates violate the dynamics or the rotor sets"
            }
            REJECTED_STATE => "no input accepted: every state received was rejected",
            LINK_CUT => "the link to the other hosts is cut",
            LINK_RECONNECTING => "the link is open again, nothing has come back over it yet",
            _ => "unknown reason",
        }
    }
}

/// Largest horizon a [`Plan`] carries.
pub const MAX_HORIZON: usize = 32;

/// Solve outcomes, [`Plan::status`].
pub mod plan_status {
    /// The SQP converged to its KKT tolerance.
    pub const CONVERGED: u32 = 0;
    /// Stopped early (budget or iterations) at an iterate that passed its checks.
    pub const DEGRADED: u32 = 1;
    /// No acceptable iterate in time: the previous plan, shifted by one sample.
    pub const PREVIOUS_SHIFTED: u32 = 2;
    /// No plan accepted for the stated time: the controller must not fly this one (it goes
    /// down its ladder: the last plan it flew, shifted by time, then hold). The message
    /// still carries the previous plan shifted, for inspection.
    pub const NO_PLAN: u32 = 3;
}

/// `guidance/plan`, once per sampling instant t_k: the output commands y_bar_0..N-1 of
/// seed 000 (23), y_bar_j holding over [start + j t_s, start + (j+1) t_s), with the
/// predicted states and rotor states and the solve report.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.guidance.Plan.v2")]
pub struct Plan {
    /// Common header: `sim_time_ns` = `source_sim_time_ns` = t_k, the state it was solved from.
    pub header: Header,
    /// Simulated time from which y_bar_0 holds: t_k + d.
    pub start_ns: u64,
    /// Sampling time t_s.
    pub sample_ns: u64,
    /// Wall time of the solve.
    pub solve_ns: u64,
    /// The objective (23) as written, SI units, radians.
    pub cost: f64,
    /// KKT residual (max-norm) at the returned iterate.
    pub kkt: f64,
    /// Largest violation of (25)-(28) by the plan.
    pub violation: f64,
    /// The largest spin the flight law demands between the plan's samples (rad/s), flown on
    /// the prediction model (`Nlp::intersample_peak_spin`).
    pub intersample_spin_radps: f64,
    /// Horizon N (entries used of the arrays below).
    pub horizon: u32,
    /// One of [`plan_status`].
    pub status: u32,
    /// SQP iterations.
    pub iterations: u32,
    /// 1 when the solve hit its wall-clock budget.
    pub deadline_missed: u32,
    /// The waypoint of the route flown to (0-based; the route's last is `[wayset]`).
    pub target: u32,
    /// Why no plan has been accepted, one of [`health_reason`] (0 while plans are).
    pub reason: u32,
    /// y_bar_j = (r_bar, alpha_bar).
    pub y_bar: [[f64; 6]; MAX_HORIZON],
    /// Predicted x_{j+1}.
    pub x_pred: [[f64; 12]; MAX_HORIZON],
    /// Predicted spin rates of z_j.
    pub spin_radps: [[f64; 4]; MAX_HORIZON],
    /// Predicted tilts epsilon of z_j.
    pub eps_rad: [[f64; 4]; MAX_HORIZON],
    /// Predicted tilts eta of z_j.
    pub eta_rad: [[f64; 4]; MAX_HORIZON],
}
const _: () = assert!(size_of::<Plan>() == 7792);

/// Commands of [`RunControl::command`].
pub mod run_command {
    /// Start simulated time: every consumer is connected.
    pub const START: u32 = 1;
    /// Lockstep: go on from the breakpoint at `header.sim_time_ns` (the plant is
    /// [`super::service_state::PAUSED`] there).
    pub const RESUME: u32 = 2;
}

/// `launcher/control`, on change: the launcher's commands to the plant.
///
/// The plant creates its ports, reports READY, and ticks only after START: by then the
/// launcher has connected every subscriber of the run to the plant's publisher, so no
/// message is sent into a connection nobody has attached yet (iceoryx2 drops what does not
/// fit there).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.launcher.RunControl.v1")]
pub struct RunControl {
    /// Common header.
    pub header: Header,
    /// One of [`run_command`].
    pub command: u32,
    /// Reserved, zero.
    pub reserved: u32,
}
const _: () = assert!(size_of::<RunControl>() == 40);

/// `plant/esc`, 1 kHz: what each rotor's speed controller and tilt servos measure, the
/// applied state over the step that ended at `sim_time_ns` (for the mixer's rotor fault
/// detection; a real ESC reports its RPM, a servo its angle).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.Esc.v2")]
pub struct Esc {
    /// Common header.
    pub header: Header,
    /// Spin rate per rotor (rad/s).
    pub spin_radps: [f64; 4],
    /// Tilt epsilon per rotor (rad).
    pub tilt_eps_rad: [f64; 4],
    /// Tilt eta per rotor (rad).
    pub tilt_eta_rad: [f64; 4],
    /// Thrust per rotor (N), as a speed controller that knows its propeller reports it from
    /// the measured speed.
    pub thrust_n: [f64; 4],
}
const _: () = assert!(size_of::<Esc>() == 160);

/// `plant/battery`, 100 Hz (vehicles with a battery model): the pack's measured state.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.Battery.v1")]
pub struct Battery {
    /// Common header; `sim_time_ns` is the sample time.
    pub header: Header,
    /// Terminal voltage (V): truth plus noise.
    pub voltage_v: f64,
    /// Current drawn (A).
    pub current_a: f64,
    /// Charge used since full (A h).
    pub used_ah: f64,
    /// Open-circuit voltage at that charge (V), the model's truth.
    pub open_circuit_v: f64,
}
const _: () = assert!(size_of::<Battery>() == 64);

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

/// `commander/check`, every [`CHECK_PERIOD_NS`]: the commander (the launcher, as seed 003's
/// GUI) is there. A mixer with a `commander-check-timeout-s` commands every motor to 0 once
/// the newest check is older than that at the vehicle's clock.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Check.v1")]
pub struct Check {
    /// Common header; `sim_time_ns` is the check's instant, k [`CHECK_PERIOD_NS`].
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

/// Kinds of [`Event`].
pub mod event_kind {
    /// A fault of the scenario was injected.
    pub const FAULT_INJECTED: u32 = 1;
    /// A fault's window ended (a stalled process resumed, a topic flows again).
    pub const FAULT_CLEARED: u32 = 2;
    /// A process exited (reaped by the launcher).
    pub const PROCESS_EXITED: u32 = 3;
    /// A process was restarted by the scenario's policy.
    pub const PROCESS_RESTARTED: u32 = 4;
    /// A service's heartbeat (`health/<service>`) stopped.
    pub const HEARTBEAT_LOST: u32 = 5;
    /// A service's heartbeat came back.
    pub const HEARTBEAT_BACK: u32 = 6;
    /// A service changed state (`Event::value` = the new [`crate::service_state`]).
    pub const STATE_CHANGED: u32 = 7;
    /// The controller's mode changed (`Event::value` = the new [`crate::control_mode`]).
    pub const CONTROL_MODE: u32 = 8;
    /// The mixer's link state changed (`Event::value` = the new [`crate::failsafe`]).
    pub const MIXER_FAILSAFE: u32 = 9;
    /// The mixer took a rotor for failed and reallocates (`Event::value` = the rotor).
    pub const ROTOR_FAILED: u32 = 10;
    /// A guidance solve hit its budget (`Event::value` = the plan's [`crate::plan_status`]).
    pub const DEADLINE_MISSED: u32 = 11;
    /// A service's [`crate::Health::reason`] changed (`Event::value` = the new
    /// [`crate::health_reason`]).
    pub const HEALTH_REASON: u32 = 12;
    /// The guidance's route reached a waypoint (`Event::value` = its index).
    pub const WAYPOINT_REACHED: u32 = 13;
    /// The vehicle came down on the ground plane z = 0 (`Event::value` = the speed it hit
    /// it with, mm/s).
    pub const GROUND_CONTACT: u32 = 14;

    /// The name of a kind, as the summary lists it ("unknown" for a number of no kind).
    pub fn name(kind: u32) -> &'static str {
        match kind {
            FAULT_INJECTED => "fault-injected",
            FAULT_CLEARED => "fault-cleared",
            PROCESS_EXITED => "process-exited",
            PROCESS_RESTARTED => "process-restarted",
            HEARTBEAT_LOST => "heartbeat-lost",
            HEARTBEAT_BACK => "heartbeat-back",
            STATE_CHANGED => "state-changed",
            CONTROL_MODE => "control-mode",
            MIXER_FAILSAFE => "mixer-failsafe",
            ROTOR_FAILED => "rotor-failed",
            DEADLINE_MISSED => "deadline-missed",
            HEALTH_REASON => "health-reason",
            WAYPOINT_REACHED => "waypoint-reached",
            GROUND_CONTACT => "ground-contact",
            _ => "unknown",
        }
    }
}

/// `launcher/events`: what the supervisor saw or did, so the recording holds it beside the
/// data (the summary lists the same events).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable)]
#[repr(C)]
#[type_name("fs.launcher.Event.v1")]
pub struct Event {
    /// Common header: `sim_time_ns` = the simulated time the event was seen at.
    pub header: Header,
    /// One of [`event_kind`].
    pub kind: u32,
    /// Kind-specific value (a state, a mode, an exit code).
    pub value: u32,
    /// The service concerned, NUL-padded ASCII (empty: the run).
    #[serde(with = "nul_str")]
    pub service: [u8; 16],
    /// A readable description, NUL-padded UTF-8.
    #[serde(with = "nul_str")]
    pub detail: [u8; 96],
}
const _: () = assert!(size_of::<Event>() == 152);

impl Default for Event {
    fn default() -> Self {
        Self {
            header: Header::default(),
            kind: 0,
            value: 0,
            service: [0; 16],
            detail: [0; 96],
        }
    }
}

impl Event {
    /// Writes `text` into `detail`, cut at a character boundary to fit.
    pub fn set_detail(&mut self, text: &str) {
        self.detail = [0; 96];
        let mut n = text.len().min(96);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        self.detail[..n].copy_from_slice(&text.as_bytes()[..n]);
    }
}

fn nul_padded(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// Serde of a NUL-padded text field: a string for a human-readable format (a recording's
/// JSON), else its bytes as a fixed array (the layout in memory, and so in CDR).
mod nul_str {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer, const N: usize>(b: &[u8; N], s: S) -> Result<S::Ok, S::Error> {
        if s.is_human_readable() {
            return s.serialize_str(&super::nul_padded(b));
        }
        let mut t = s.serialize_tuple(N)?;
        for x in b {
            t.serialize_element(x)?;
        }
        t.end()
    }

    struct Bytes<const N: usize>;

    impl<'de, const N: usize> Visitor<'de> for Bytes<N> {
        type Value = [u8; N];

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "{N} bytes")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[u8; N], A::Error> {
            let mut out = [0u8; N];
            for (k, x) in out.iter_mut().enumerate() {
                *x = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(k, &self))?;
            }
            Ok(out)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[u8; N], D::Error> {
        if !d.is_human_readable() {
            return d.deserialize_tuple(N, Bytes::<N>);
        }
        let text = String::deserialize(d)?;
        if text.len() > N {
            return Err(D::Error::invalid_length(text.len(), &"a shorter text"));
        }
        let mut out = [0u8; N];
        out[..text.len()].copy_from_slice(text.as_bytes());
        Ok(out)
    }
}

/// Every topic of the system. Names live here only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`Truth`] from the plant.
    PlantTruth,
    /// [`Imu`] from the plant.
    PlantImu,
    /// [`Mocap`] from the plant.
    PlantMocap,
    /// [`Range`] from the plant.
    PlantRange,
    /// [`Esc`] from the plant.
    PlantEsc,
    /// [`Hops`] from the estimator (timing runs).
    EstimatorHops,
    /// [`EstimatedState`] from the estimator.
    EstimatorState,
    /// [`Setpoint`] from the launcher (commander).
    CommanderSetpoint,
    /// [`Wrench`] from the controller.
    ControllerWrench,
    /// [`Actuators`] from the mixer.
    MixerActuators,
    /// [`Health`] of one service.
    Health(ServiceId),
    /// [`RunControl`] from the launcher.
    LauncherControl,
    /// [`Plan`] from the guidance.
    GuidancePlan,
    /// [`Event`] from the launcher.
    LauncherEvents,
    /// [`Battery`] from the plant (vehicles with a battery).
    PlantBattery,
    /// [`Reference`] from the controller (trajectory-tracking vehicles).
    CommanderReference,
    /// [`Check`] from the launcher (commander).
    CommanderCheck,
}

/// The processes of the stack, as named on `health/<service>` and in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServiceId {
    /// The rigid-body simulation.
    Plant,
    /// The state estimator.
    Estimator,
    /// The flight controller.
    Controller,
    /// The control allocation.
    Mixer,
    /// The NMPC guidance.
    Guidance,
    /// The Zenoh bridge: chosen topics to and from other hosts.
    Bridge,
    /// The MCAP recorder.
    Recorder,
}

impl ServiceId {
    /// Every service, in the order the launcher stops them (upstream first).
    pub const ALL: [ServiceId; 7] = [
        Self::Plant,
        Self::Estimator,
        Self::Guidance,
        Self::Controller,
        Self::Mixer,
        Self::Bridge,
        Self::Recorder,
    ];

    /// The name of the service: its binary and its health topic.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Estimator => "estimator",
            Self::Controller => "controller",
            Self::Mixer => "mixer",
            Self::Guidance => "guidance",
            Self::Bridge => "bridge",
            Self::Recorder => "recorder",
        }
    }

    /// The service of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The name as the NUL-padded field of [`Health::service`].
    pub fn name_bytes(self) -> [u8; 16] {
        let mut out = [0u8; 16];
        let n = self.name().as_bytes();
        out[..n.len()].copy_from_slice(n);
        out
    }
}

impl Topic {
    /// Every topic but the per-service `health/<service>` ones.
    pub const ALL: [Topic; 16] = [
        Self::PlantTruth,
        Self::PlantImu,
        Self::PlantMocap,
        Self::PlantRange,
        Self::PlantEsc,
        Self::EstimatorHops,
        Self::EstimatorState,
        Self::CommanderSetpoint,
        Self::ControllerWrench,
        Self::MixerActuators,
        Self::LauncherControl,
        Self::GuidancePlan,
        Self::LauncherEvents,
        Self::PlantBattery,
        Self::CommanderReference,
        Self::CommanderCheck,
    ];

    /// The topic's path under the run's namespace, e.g. `plant/truth`.
    pub fn path(self) -> String {
        match self {
            Self::PlantTruth => "plant/truth".into(),
            Self::PlantImu => "plant/imu".into(),
            Self::PlantMocap => "plant/mocap".into(),
            Self::PlantRange => "plant/range".into(),
            Self::PlantEsc => "plant/esc".into(),
            Self::EstimatorHops => "estimator/hops".into(),
            Self::EstimatorState => "estimator/state".into(),
            Self::CommanderSetpoint => "commander/setpoint".into(),
            Self::ControllerWrench => "controller/wrench".into(),
            Self::MixerActuators => "mixer/actuators".into(),
            Self::Health(s) => format!("health/{}", s.name()),
            Self::LauncherControl => "launcher/control".into(),
            Self::GuidancePlan => "guidance/plan".into(),
            Self::LauncherEvents => "launcher/events".into(),
            Self::PlantBattery => "plant/battery".into(),
            Self::CommanderReference => "commander/reference".into(),
            Self::CommanderCheck => "commander/check".into(),
        }
    }

    /// The topic of a path (`plant/truth`, `health/mixer`, ...).
    pub fn from_path(path: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .chain(ServiceId::ALL.map(Self::Health))
            .find(|t| t.path() == path)
    }

    /// The paths [`Topic::from_path`] takes, for an error naming them:
    /// `plant/truth, ..., health/<service>`.
    pub fn paths_list() -> String {
        let mut paths: Vec<String> = Self::ALL.iter().map(|t| t.path()).collect();
        paths.push("health/<service>".into());
        paths.join(", ")
    }

    /// The iceoryx2 service name of this topic in run `run_id`. The publish-subscribe
    /// service and its event service share the name (iceoryx2 tells them apart by
    /// messaging pattern).
    pub fn service_name(self, run_id: &str) -> String {
        format!("flightstack/{run_id}/{}", self.path())
    }

    /// Messages the publisher keeps for a subscriber that connects late. Health keeps its
    /// last message, so a recorder that connects after a service's first report (READY is
    /// sent the moment the publisher exists) still gets it, on the service's next report.
    pub const fn history(self) -> usize {
        match self {
            Self::Health(_) => 1,
            // The IMU is the vehicle's clock: a consumer started while the plant waits in
            // lockstep (a restarted mixer) learns the tick to serve from it.
            Self::PlantImu => 1,
            // A restarted controller flies on at once on the current plan: the newest, and
            // the one before it (with a delay, the plan in force may not be the newest). The
            // guidance hands them over when it next wakes.
            Self::GuidancePlan => 2,
            _ => 0,
        }
    }

    /// Queue depth a subscriber of this topic keeps: deep enough that a consumer of a 1 kHz
    /// topic may fall a second behind without loss.
    pub const fn subscriber_buffer(self) -> usize {
        match self {
            Self::CommanderSetpoint
            | Self::CommanderCheck
            | Self::LauncherControl
            | Self::GuidancePlan
            | Self::LauncherEvents => 64,
            Self::Health(_) => 64,
            _ => 1024,
        }
    }
}

impl<'de> Deserialize<'de> for Topic {
    /// A topic by its path (`controller/wrench`), as scenario files name it.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let path = String::deserialize(d)?;
        Self::from_path(&path)
            .ok_or_else(|| serde::de::Error::custom(format!("no topic \"{path}\"")))
    }
}

/// A wire type: what a topic carries (every type of [`visit_topics`]).
pub trait Payload:
    std::fmt::Debug
    + corrupt::Corruptible
    + Pod
    + Copy
    + Default
    + ZeroCopySend
    + Stamped
    + Serialize
    + serde::de::DeserializeOwned
    + 'static
{
    /// The iceoryx2 type name (`#[type_name]`), the same in every process.
    fn wire_name() -> &'static str {
        // SAFETY: `type_name` only returns the `#[type_name]` string of the type.
        unsafe { <Self as ZeroCopySend>::type_name() }
    }

    /// The message as it lies in shared memory. Every wire type is `#[repr(C)]` with no
    /// padding (`derive(Pod)` checks at compile time that its fields' sizes add up to its
    /// size) and every field aligned to its size, so these bytes are also the message's
    /// little-endian CDR (XCDR1, as ROS 2 writes it) after the 4-byte encapsulation header
    /// [`CDR_LE_HEADER`].
    fn wire_bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }

    /// The message of `bytes`, as [`Payload::wire_bytes`] gives them (any alignment); `None`
    /// when their length is not the type's size.
    fn from_wire_bytes(bytes: &[u8]) -> Option<Self> {
        (bytes.len() == size_of::<Self>()).then(|| bytemuck::pod_read_unaligned(bytes))
    }
}

/// The encapsulation header of a little-endian plain CDR message (`CDR_LE`, representation
/// identifier 0x0001, options 0).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
impl<T> Payload for T where
    T: std::fmt::Debug
        + corrupt::Corruptible
        + Pod
        + Copy
        + Default
        + ZeroCopySend
        + Stamped
        + Serialize
        + serde::de::DeserializeOwned
        + 'static
{
}

/// Something done once for each topic with its payload type ([`visit_topics`]).
pub trait TopicVisitor {
    /// What stops the visit.
    type Error;
    /// Called for `topic`, whose payload is `T`.
    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), Self::Error>;
}

/// The one table of the topics and their payload types, `plant/truth` first, then in the
/// order of the data flow, the health topics last. The launcher creates every topic from
/// it, the recorder records from it, and the runtime checks each port's type against it.
pub fn visit_topics<V: TopicVisitor>(v: &mut V) -> Result<(), V::Error> {
    v.visit::<Truth>(Topic::PlantTruth)?;
    v.visit::<Imu>(Topic::PlantImu)?;
    v.visit::<Mocap>(Topic::PlantMocap)?;
    v.visit::<Range>(Topic::PlantRange)?;
    v.visit::<Esc>(Topic::PlantEsc)?;
    v.visit::<Hops>(Topic::EstimatorHops)?;
    v.visit::<EstimatedState>(Topic::EstimatorState)?;
    v.visit::<Setpoint>(Topic::CommanderSetpoint)?;
    v.visit::<Wrench>(Topic::ControllerWrench)?;
    v.visit::<Actuators>(Topic::MixerActuators)?;
    v.visit::<RunControl>(Topic::LauncherControl)?;
    v.visit::<Plan>(Topic::GuidancePlan)?;
    v.visit::<Event>(Topic::LauncherEvents)?;
    v.visit::<Battery>(Topic::PlantBattery)?;
    v.visit::<Reference>(Topic::CommanderReference)?;
    v.visit::<Check>(Topic::CommanderCheck)?;
    for s in ServiceId::ALL {
        v.visit::<Health>(Topic::Health(s))?;
    }
    Ok(())
}

impl Topic {
    /// The wire type name of the topic's payload, from [`visit_topics`].
    pub fn payload_name(self) -> &'static str {
        struct Find(Topic, &'static str);
        impl TopicVisitor for Find {
            type Error = std::convert::Infallible;
            fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), Self::Error> {
                if topic == self.0 {
                    self.1 = T::wire_name();
                }
                Ok(())
            }
        }
        let mut f = Find(self, "");
        let Ok(()) = visit_topics(&mut f);
        f.1
    }
}

/// Largest number of subscribers of one topic (consumers, launcher, recorders, tests).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Largest number of listeners of one topic's event service.
pub const MAX_LISTENERS: usize = 8;

/// Checks that a run id is a valid namespace: 1 to 40 characters of `[a-z0-9-]`.
pub fn validate_run_id(run_id: &str) -> Result<(), String> {
    if run_id.is_empty() || run_id.len() > 40 {
        return Err(format!("run id '{run_id}' must have 1 to 40 characters"));
    }
    if !run_id
        .bytes()
        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
    {
        return Err(format!("run id '{run_id}' may hold only a-z, 0-9 and '-'"));
    }
    Ok(())
}

/// The iceoryx2 file prefix of a run: every shared-memory file of the run starts with it,
/// so a run's resources are found and removed by prefix. Run ids hold no `_`, so no run's
/// prefix is a prefix of another's.
pub fn config_prefix(run_id: &str) -> String {
    format!("fs_{run_id}_")
}

/// The run id of an iceoryx2 file of the stack, from its name (the inverse of
/// [`config_prefix`]).
pub fn run_id_of_file(name: &str) -> Option<&str> {
    let rest = name.strip_prefix("fs_")?;
    let id = &rest[..rest.find('_')?];
    validate_run_id(id).is_ok().then_some(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_are_namespaced() {
        assert_eq!(
            Topic::PlantTruth.service_name("r1"),
            "flightstack/r1/plant/truth"
        );
        assert_eq!(
            Topic::Health(ServiceId::Mixer).service_name("a-b"),
            "flightstack/a-b/health/mixer"
        );
        assert_ne!(
            Topic::PlantTruth.service_name("r1"),
            Topic::PlantTruth.service_name("r2")
        );
    }

    #[test]
    fn run_ids_are_checked() {
        assert!(validate_run_id("paper-b-0001").is_ok());
        assert!(validate_run_id("").is_err());
        assert!(validate_run_id("A").is_err());
        assert!(validate_run_id("a/b").is_err());
        assert_eq!(config_prefix("a-b"), "fs_a-b_");
        assert!(
            !config_prefix("a-b").starts_with(&config_prefix("a"))
                && !config_prefix("a").starts_with(&config_prefix("a-b"))
        );
        assert_eq!(
            run_id_of_file("fs_paper-b-12_3fa9.service"),
            Some("paper-b-12")
        );
        assert_eq!(run_id_of_file("iox2_3fa9.service"), None);
    }

    #[test]
    fn type_names_are_explicit_and_versioned() {
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                <Truth as ZeroCopySend>::type_name(),
                <Imu as ZeroCopySend>::type_name(),
                <Mocap as ZeroCopySend>::type_name(),
                <Range as ZeroCopySend>::type_name(),
                <Hops as ZeroCopySend>::type_name(),
                <EstimatedState as ZeroCopySend>::type_name(),
                <Setpoint as ZeroCopySend>::type_name(),
                <Wrench as ZeroCopySend>::type_name(),
                <Actuators as ZeroCopySend>::type_name(),
                <Health as ZeroCopySend>::type_name(),
                <RunControl as ZeroCopySend>::type_name(),
                <Plan as ZeroCopySend>::type_name(),
                <Event as ZeroCopySend>::type_name(),
                <Esc as ZeroCopySend>::type_name(),
                <Battery as ZeroCopySend>::type_name(),
                <Reference as ZeroCopySend>::type_name(),
                <Check as ZeroCopySend>::type_name(),
            ]
        };
        for n in names {
            let version = n.rsplit_once(".v").map(|(_, v)| v);
            assert!(
                n.starts_with("fs.")
                    && version
                        .is_some_and(|v| !v.is_empty() && v.bytes().all(|b| b.is_ascii_digit())),
                "{n}"
            );
        }
    }

    /// The table names every topic once (the health topics of every service), each with a
    /// versioned payload type, and every path reads back as its topic.
    #[test]
    fn the_topic_table_covers_every_topic_once() {
        struct All(Vec<(Topic, &'static str)>);
        impl TopicVisitor for All {
            type Error = ();
            fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), ()> {
                self.0.push((topic, T::wire_name()));
                Ok(())
            }
        }
        let mut all = All(Vec::new());
        visit_topics(&mut all).expect("visit");
        let expected: Vec<Topic> = Topic::ALL
            .into_iter()
            .chain(ServiceId::ALL.map(Topic::Health))
            .collect();
        assert_eq!(all.0.len(), expected.len());
        for t in expected {
            assert_eq!(all.0.iter().filter(|(u, _)| *u == t).count(), 1, "{t:?}");
            assert_eq!(Topic::from_path(&t.path()), Some(t));
            assert!(t.payload_name().starts_with("fs."), "{t:?}");
        }
        assert_eq!(all.0[0].0, Topic::PlantTruth);
        assert_eq!(Topic::PlantTruth.payload_name(), Truth::wire_name());
        assert_eq!(
            Topic::Health(ServiceId::Mixer).payload_name(),
            Health::wire_name()
        );
        assert_eq!(Topic::from_path("plant/lidar"), None);
    }

    #[test]
    fn service_names_round_trip() {
        for s in ServiceId::ALL {
            assert_eq!(ServiceId::from_name(s.name()), Some(s));
            let b = s.name_bytes();
            let end = b.iter().position(|&c| c == 0).unwrap_or(16);
            assert_eq!(&b[..end], s.name().as_bytes());
        }
    }

    #[test]
    fn truth_x_is_the_layout_of_eq_14() {
        let t = Truth {
            pos_g_m: [1.0, 2.0, 3.0],
            euler_rad: [4.0, 5.0, 6.0],
            vel_g_mps: [7.0, 8.0, 9.0],
            omega_b_radps: [10.0, 11.0, 12.0],
            ..Truth::default()
        };
        assert_eq!(t.x(), std::array::from_fn(|k| (k + 1) as f64));
    }

    /// Every wire type's bytes in memory are, after the encapsulation header, what an
    /// independent CDR implementation (the `cdr` crate, from the serde shape) writes for it,
    /// and what it reads back from them: recording a message is a header and a copy.
    #[test]
    fn every_wire_type_is_its_little_endian_cdr() {
        struct Check(u64, usize);
        impl TopicVisitor for Check {
            type Error = String;
            fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), String> {
                let mut v = T::zeroed();
                // Every byte set, from a generator: distinct values in every field.
                for b in bytemuck::bytes_of_mut(&mut v) {
                    self.0 = self
                        .0
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    *b = (self.0 >> 56) as u8;
                }
                let cdr = cdr::serialize::<_, _, cdr::CdrLe>(&v, cdr::Infinite)
                    .map_err(|e| format!("{topic:?}: {e}"))?;
                let mut want = CDR_LE_HEADER.to_vec();
                want.extend_from_slice(v.wire_bytes());
                if cdr != want {
                    let at = cdr.iter().zip(&want).position(|(a, b)| a != b);
                    return Err(format!(
                        "{topic:?} ({}): CDR of {} bytes differs from the header and payload of {} at byte {at:?}",
                        T::wire_name(),
                        cdr.len(),
                        want.len()
                    ));
                }
                let back: T = cdr::deserialize(&cdr).map_err(|e| format!("{topic:?}: {e}"))?;
                if back.wire_bytes() != v.wire_bytes() {
                    return Err(format!("{topic:?}: CDR read back differs"));
                }
                assert_eq!(
                    T::from_wire_bytes(&want[4..]).map(|t| t.wire_bytes().to_vec()),
                    Some(v.wire_bytes().to_vec())
                );
                assert!(T::from_wire_bytes(&want[3..]).is_none());
                self.1 += 1;
                Ok(())
            }
        }
        let mut c = Check(1, 0);
        visit_topics(&mut c).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.1, Topic::ALL.len() + ServiceId::ALL.len());
    }

    /// A recording's JSON keeps an event's text readable.
    #[test]
    fn event_text_is_a_string_in_json_and_bytes_in_cdr() {
        let mut e = Event::default();
        e.set_detail("rotor 2 failed");
        let j = serde_json::to_value(e).expect("json");
        assert_eq!(j["detail"], "rotor 2 failed");
        let back: Event = serde_json::from_value(j).expect("back");
        assert_eq!(back, e);
    }

    #[test]
    fn saturation_bits_are_distinct() {
        let mut all = 0u32;
        for r in 1..=4 {
            for k in 0..3 {
                let b = saturation::rotor_bit(r, k);
                assert_eq!(all & b, 0);
                all |= b;
            }
        }
        assert_eq!(all & saturation::WRENCH_NOT_ACHIEVED, 0);
    }
}
