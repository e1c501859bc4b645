//! The plant's topics: `plant/truth`, the simulated sensors (`plant/imu`, `plant/mocap`,
//! `plant/range`), the rotors' telemetry (`plant/esc`), the battery, and the timing probe's
//! hops (`estimator/hops`).

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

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
    /// [`crate::EstimatedState::x`].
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

/// `plant/load-cell`, 1 kHz (a `[load-cell]` experiment): the six-axis load cell under one
/// rotor of a vehicle held on the test stand, and the supply's voltage. Rotor frame (the
/// body's axes at the rotor's hub): `force_n[2]` is the rotor's thrust, `torque_nm[2]` its
/// drag torque on the stand (+z for rotors 1 and 3, -z for 2 and 4); each axis carries the
/// cell's noise and bias.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.plant.LoadCell.v1")]
pub struct LoadCell {
    /// Common header; `sim_time_ns` is the sample time.
    pub header: Header,
    /// Force on the cell (N).
    pub force_n: [f64; 3],
    /// Torque on the cell (N m).
    pub torque_nm: [f64; 3],
    /// The supply's voltage (V), as the power supply unit reports it.
    pub supply_v: f64,
    /// The rotor on the cell, 1 to 4.
    pub rotor: u32,
    /// Reserved (zero).
    pub reserved: u32,
}
const _: () = assert!(size_of::<LoadCell>() == 96);
