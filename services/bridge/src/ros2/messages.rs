//! The stack's messages in ROS 2's standard types, and the goals ROS 2 sends in them.
//!
//! Frames (REP-103, REP-105): the ground frame is ENU-like with z up, as the stack's
//! (the IMU reads +g along body z at hover); the body frame is x forward, z up. Poses are of
//! the body in `map`; an odometry's twist is in its child frame (the body), as nav_msgs
//! says; quaternions are written x, y, z, w (the stack's are w, x, y, z).

use super::cdr::{Reader, Writer};
use anyhow::{Result, bail};

/// The ground frame's id.
pub const MAP: &str = "map";

/// The time of a header: `sim_ns` as seconds and nanoseconds.
pub fn time(w: &mut Writer, sim_ns: u64) {
    w.i32((sim_ns / 1_000_000_000) as i32);
    w.u32((sim_ns % 1_000_000_000) as u32);
}

/// A std_msgs/Header.
pub fn header(w: &mut Writer, sim_ns: u64, frame: &str) {
    time(w, sim_ns);
    w.string(frame);
}

/// A Pose (or a Transform: a Vector3 and a Quaternion have the same layout as Point and
/// Quaternion): position, then the stack's `[w, x, y, z]` as x, y, z, w.
pub fn pose(w: &mut Writer, pos: [f64; 3], quat_wxyz: [f64; 4]) {
    for v in pos {
        w.f64(v);
    }
    for i in [1, 2, 3, 0] {
        w.f64(quat_wxyz[i]);
    }
}

/// Three float64s (a Vector3).
pub fn vector3(w: &mut Writer, v: [f64; 3]) {
    for x in v {
        w.f64(x);
    }
}

/// A covariance of `n` x `n` with `diag` on its diagonal.
pub fn covariance(w: &mut Writer, n: usize, diag: &[f64]) {
    for (i, d) in diag.iter().enumerate().take(n) {
        for j in 0..n {
            w.f64(if i == j { *d } else { 0.0 });
        }
    }
}

/// `v` (ground frame) in the body frame of the body-to-ground rotation `q` (`[w, x, y, z]`):
/// `R(q)^T v`.
pub fn to_body(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    // Rows of R(q); R^T v is v against its columns.
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    [0, 1, 2].map(|j| r[0][j] * v[0] + r[1][j] * v[1] + r[2][j] * v[2])
}

/// What an odometry holds.
pub struct Odometry {
    /// Simulated time (ns).
    pub sim_ns: u64,
    /// Position, ground frame (m).
    pub pos: [f64; 3],
    /// Body to ground, `[w, x, y, z]`.
    pub quat: [f64; 4],
    /// Velocity, ground frame (m/s).
    pub vel_g: [f64; 3],
    /// Body rates (rad/s).
    pub omega_b: [f64; 3],
    /// The pose's variances (x, y, z, roll, pitch, yaw) and the twist's.
    pub pose_var: [f64; 6],
    /// The twist's variances.
    pub twist_var: [f64; 6],
}

/// nav_msgs/Odometry of the body `child` in `frame`.
pub fn odometry(o: &Odometry, frame: &str, child: &str) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, o.sim_ns, frame);
    w.string(child);
    pose(&mut w, o.pos, o.quat);
    covariance(&mut w, 6, &o.pose_var);
    vector3(&mut w, to_body(o.quat, o.vel_g));
    vector3(&mut w, o.omega_b);
    covariance(&mut w, 6, &o.twist_var);
    w.finish()
}

/// geometry_msgs/PoseStamped.
pub fn pose_stamped(sim_ns: u64, frame: &str, pos: [f64; 3], quat: [f64; 4]) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, sim_ns, frame);
    pose(&mut w, pos, quat);
    w.finish()
}

/// tf2_msgs/TFMessage of one transform, `child` in `frame`.
pub fn tf(sim_ns: u64, frame: &str, child: &str, pos: [f64; 3], quat: [f64; 4]) -> Vec<u8> {
    let mut w = Writer::new();
    w.u32(1);
    header(&mut w, sim_ns, frame);
    w.string(child);
    pose(&mut w, pos, quat);
    w.finish()
}

/// sensor_msgs/Imu of rates and specific force, with no orientation (its covariance's
/// first element -1, as the message says for "no estimate").
pub fn imu(sim_ns: u64, frame: &str, gyro: [f64; 3], accel: [f64; 3]) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, sim_ns, frame);
    pose_quat_identity(&mut w);
    let mut none = [0.0; 3];
    none[0] = -1.0;
    covariance(&mut w, 3, &none);
    vector3(&mut w, gyro);
    covariance(&mut w, 3, &[0.0; 3]);
    vector3(&mut w, accel);
    covariance(&mut w, 3, &[0.0; 3]);
    w.finish()
}

fn pose_quat_identity(w: &mut Writer) {
    for v in [0.0, 0.0, 0.0, 1.0] {
        w.f64(v);
    }
}

/// sensor_msgs/BatteryState: voltage and current (negative while discharging), what is
/// not measured NaN, a LiPo discharging.
pub fn battery(sim_ns: u64, frame: &str, voltage_v: f64, current_a: f64) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, sim_ns, frame);
    w.f32(voltage_v as f32);
    w.f32(f32::NAN); // temperature
    w.f32(-current_a as f32);
    for _ in 0..4 {
        w.f32(f32::NAN); // charge, capacity, design capacity, percentage
    }
    w.u8(2); // POWER_SUPPLY_STATUS_DISCHARGING
    w.u8(0); // POWER_SUPPLY_HEALTH_UNKNOWN
    w.u8(3); // POWER_SUPPLY_TECHNOLOGY_LIPO
    w.u8(1); // present
    w.u32(0); // cell_voltage
    w.u32(0); // cell_temperature
    w.string("");
    w.string("");
    w.finish()
}

/// A pose at a time: simulated time (ns), position, attitude `[w, x, y, z]`.
pub type StampedPose = (u64, [f64; 3], [f64; 4]);

/// nav_msgs/Path of `poses`.
pub fn path(sim_ns: u64, frame: &str, poses: &[StampedPose]) -> Vec<u8> {
    let mut w = Writer::new();
    header(&mut w, sim_ns, frame);
    w.u32(poses.len() as u32);
    for (t, p, q) in poses {
        header(&mut w, *t, frame);
        pose(&mut w, *p, *q);
    }
    w.finish()
}

/// rosgraph_msgs/Clock.
pub fn clock(sim_ns: u64) -> Vec<u8> {
    let mut w = Writer::new();
    time(&mut w, sim_ns);
    w.finish()
}

/// A goal as it came: a pose in a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// The header's frame.
    pub frame: String,
    /// Position (m).
    pub pos: [f64; 3],
    /// Orientation `[w, x, y, z]` (as the stack writes it).
    pub quat: [f64; 4],
}

/// The longest frame name taken.
const FRAME_MOST: usize = 256;
/// The most poses of a path taken.
pub const PATH_MOST: usize = ipc_types::MAX_MISSION_ITEMS;

fn read_pose_stamped(r: &mut Reader) -> Result<Goal> {
    r.i32()?;
    r.u32()?;
    let frame = r.string(FRAME_MOST)?;
    let pos = [r.f64()?, r.f64()?, r.f64()?];
    let [x, y, z, w] = [r.f64()?, r.f64()?, r.f64()?, r.f64()?];
    Ok(Goal {
        frame,
        pos,
        quat: [w, x, y, z],
    })
}

/// A geometry_msgs/PoseStamped.
pub fn read_goal(b: &[u8]) -> Result<Goal> {
    let mut r = Reader::new(b)?;
    let g = read_pose_stamped(&mut r)?;
    if !r.at_end() {
        bail!("{} bytes more than a PoseStamped", b.len());
    }
    Ok(g)
}

/// A nav_msgs/Path: its frame and poses.
pub fn read_path(b: &[u8]) -> Result<(String, Vec<Goal>)> {
    let mut r = Reader::new(b)?;
    r.i32()?;
    r.u32()?;
    let frame = r.string(FRAME_MOST)?;
    let n = r.u32()? as usize;
    if n > PATH_MOST {
        bail!("a path of {n} poses (at most {PATH_MOST})");
    }
    let poses = (0..n)
        .map(|_| read_pose_stamped(&mut r))
        .collect::<Result<Vec<_>>>()?;
    Ok((frame, poses))
}

/// The farthest a goal may be from the origin on any axis (m): the scenario's range of a
/// position.
const FAR_M: f64 = 1e4;

/// A goal's heading (NaN for a zero quaternion: the heading kept), or why it is refused.
pub fn check_goal(g: &Goal) -> Result<f64, String> {
    if g.frame != MAP && !g.frame.is_empty() {
        return Err(format!(
            "frame '{}' is unknown: goals are in '{MAP}'",
            g.frame
        ));
    }
    if !g.pos.iter().chain(&g.quat).all(|v| v.is_finite()) {
        return Err(format!("not finite: {:?} {:?}", g.pos, g.quat));
    }
    if g.pos.iter().any(|v| v.abs() > FAR_M) || g.pos[2] < 0.0 {
        return Err(format!(
            "{:?} is outside the physical range (|x|, |y|, |z| <= {FAR_M} m, z >= 0: above the ground)",
            g.pos
        ));
    }
    let n = g.quat.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n == 0.0 {
        return Ok(f64::NAN);
    }
    if (n - 1.0).abs() > 1e-3 {
        return Err(format!(
            "the orientation {:?} is not a unit quaternion",
            g.quat
        ));
    }
    Ok(heading(g.quat))
}

/// The heading (yaw about z, rad) of `[w, x, y, z]`, Z-Y-X.
pub fn heading(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The predicted poses of a guidance plan: x_{j+1} at t_k + d + (j + 1) t_s, its attitude
/// from Euler 1-2-3.
pub fn plan_poses(p: &ipc_types::Plan) -> Vec<StampedPose> {
    let n = (p.horizon as usize).min(p.x_pred.len());
    (0..n)
        .map(|j| {
            let x = p.x_pred[j];
            let t = p.start_ns + (j as u64 + 1) * p.sample_ns;
            (t, [x[0], x[1], x[2]], quat_of_euler123([x[3], x[4], x[5]]))
        })
        .collect()
}

/// The quaternion `[w, x, y, z]` of Euler angles 1-2-3 (seed 000: R = Rx(phi) Ry(theta)
/// Rz(psi)).
fn quat_of_euler123(a: [f64; 3]) -> [f64; 4] {
    let h = |v: f64| ((v / 2.0).cos(), (v / 2.0).sin());
    let (c1, s1) = h(a[0]);
    let (c2, s2) = h(a[1]);
    let (c3, s3) = h(a[2]);
    // q = qx(phi) * qy(theta) * qz(psi)
    let qx = [c1, s1, 0.0, 0.0];
    let qy = [c2, 0.0, s2, 0.0];
    let qz = [c3, 0.0, 0.0, s3];
    mul(mul(qx, qy), qz)
}

fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_stamped_round_trips_and_its_layout_is_cdr_s() {
        let q = [0.5f64.sqrt(), 0.0, 0.0, 0.5f64.sqrt()];
        let b = pose_stamped(1_500_000_000, "map", [1.0, 2.0, 3.0], q);
        // Header (4), sec (4), nanosec (4), "map\0" with its length (8), then the
        // float64s from offset 16 of the body (20 of the buffer): 7 of them.
        assert_eq!(b.len(), 4 + 16 + 7 * 8);
        assert_eq!(&b[4..8], &1i32.to_le_bytes());
        assert_eq!(&b[8..12], &500_000_000u32.to_le_bytes());
        assert_eq!(&b[12..16], &4u32.to_le_bytes());
        assert_eq!(&b[16..20], b"map\0");
        let g = read_goal(&b).expect("read");
        assert_eq!(g.frame, "map");
        assert_eq!(g.pos, [1.0, 2.0, 3.0]);
        assert_eq!(g.quat, q);
        assert!((heading(q) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(read_goal(&b[..30]).is_err());
        let mut big = b.clone();
        big[1] = 0x00;
        assert!(read_goal(&big).is_err(), "big-endian");
    }

    #[test]
    fn a_path_round_trips() {
        let poses = [
            (0, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]),
            (1, [1.0, 0.5, 1.0], [1.0, 0.0, 0.0, 0.0]),
        ];
        let b = path(7, "map", &poses);
        let (frame, got) = read_path(&b).expect("read");
        assert_eq!(frame, "map");
        assert_eq!(got.len(), 2);
        assert_eq!(got[1].pos, [1.0, 0.5, 1.0]);
    }

    fn goal(frame: &str, pos: [f64; 3], quat: [f64; 4]) -> Goal {
        Goal {
            frame: frame.into(),
            pos,
            quat,
        }
    }

    #[test]
    fn goals_are_checked_before_the_commander() {
        let q = [1.0, 0.0, 0.0, 0.0];
        assert_eq!(check_goal(&goal("map", [1.0, 2.0, 1.0], q)), Ok(0.0));
        assert!(
            check_goal(&goal("map", [1.0, 2.0, 1.0], [0.0; 4]))
                .expect("ok")
                .is_nan()
        );
        for (g, says) in [
            (goal("odom", [1.0, 0.0, 1.0], q), "frame 'odom'"),
            (goal("map", [f64::NAN, 0.0, 1.0], q), "not finite"),
            (goal("map", [2e4, 0.0, 1.0], q), "physical range"),
            (goal("map", [0.0, 0.0, -0.5], q), "above the ground"),
            (
                goal("map", [0.0, 0.0, 1.0], [2.0, 0.0, 0.0, 0.0]),
                "unit quaternion",
            ),
        ] {
            let e = check_goal(&g).expect_err("refused");
            assert!(e.contains(says), "{e}");
        }
    }

    /// Euler 1-2-3 by hand: a yaw alone is a rotation about z by it; a roll alone about x.
    #[test]
    fn a_plan_s_attitude_as_a_quaternion() {
        let q = quat_of_euler123([0.0, 0.0, 0.8]);
        assert!((heading(q) - 0.8).abs() < 1e-12);
        let r = quat_of_euler123([0.3, 0.0, 0.0]);
        assert!((r[0] - 0.15f64.cos()).abs() < 1e-12 && (r[1] - 0.15f64.sin()).abs() < 1e-12);
    }

    /// The body-frame velocity by hand: a body yawed +90 deg flying +x of the ground moves
    /// along its own -y.
    #[test]
    fn a_ground_velocity_in_the_body_frame_by_hand() {
        let q = [0.5f64.sqrt(), 0.0, 0.0, 0.5f64.sqrt()];
        let v = to_body(q, [1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12 && v[2].abs() < 1e-12);
    }
}
