//! The standard views: what a ROS 2 user sees of a run, in ROS 2's standard types, made
//! from the run's own messages one way for the live ROS 2 side ([`super::node`]) and for a
//! recording exported as a bag (`launcher export --rosbag2`), so both carry the same bytes.

use super::messages::{self as m, MAP, StampedPose};
use ipc_types::{Battery, EstimatedState, Imu, Plan, Topic, Truth};

/// One standard view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum View {
    /// `<ns>/odom`: the estimate.
    Odom,
    /// `<ns>/truth/odom`: the truth.
    TruthOdom,
    /// `<ns>/pose`: the estimate's pose.
    Pose,
    /// `<ns>/imu`: the IMU.
    Imu,
    /// `/tf`: the body in `map`, from the estimate.
    Tf,
    /// `/clock`: the plant's tick.
    Clock,
    /// `<ns>/battery`: the quad-X's battery.
    Battery,
    /// `<ns>/plan`: the guidance's predicted poses.
    Plan,
    /// `<ns>/reference`: the quad-X's reference trajectory (the scenario's), whole.
    Reference,
}

impl View {
    /// Every view.
    pub const ALL: [View; 9] = [
        View::Odom,
        View::TruthOdom,
        View::Pose,
        View::Imu,
        View::Tf,
        View::Clock,
        View::Battery,
        View::Plan,
        View::Reference,
    ];

    /// The view's topic under namespace `ns`.
    pub fn topic(self, ns: &str) -> String {
        match self {
            View::Odom => format!("{ns}/odom"),
            View::TruthOdom => format!("{ns}/truth/odom"),
            View::Pose => format!("{ns}/pose"),
            View::Imu => format!("{ns}/imu"),
            View::Tf => "/tf".into(),
            View::Clock => "/clock".into(),
            View::Battery => format!("{ns}/battery"),
            View::Plan => format!("{ns}/plan"),
            View::Reference => format!("{ns}/reference"),
        }
    }

    /// The view's ROS 2 type.
    pub fn ros_type(self) -> &'static str {
        match self {
            View::Odom | View::TruthOdom => "nav_msgs/msg/Odometry",
            View::Pose => "geometry_msgs/msg/PoseStamped",
            View::Imu => "sensor_msgs/msg/Imu",
            View::Tf => "tf2_msgs/msg/TFMessage",
            View::Clock => "rosgraph_msgs/msg/Clock",
            View::Battery => "sensor_msgs/msg/BatteryState",
            View::Plan | View::Reference => "nav_msgs/msg/Path",
        }
    }

    /// The run's topic the view is made of (the reference: of the truth's tick, from the
    /// scenario).
    pub fn source(self) -> Topic {
        match self {
            View::Odom | View::Pose | View::Tf => Topic::EstimatorState,
            View::TruthOdom | View::Clock | View::Reference => Topic::PlantTruth,
            View::Imu => Topic::PlantImu,
            View::Battery => Topic::PlantBattery,
            View::Plan => Topic::GuidancePlan,
        }
    }
}

/// The views of one run.
pub struct Views {
    /// The body's frame, `<ns without its leading />/base_link`.
    body: String,
    /// The reference as poses (run time, position, heading as a quaternion), when the run
    /// flies one.
    reference: Option<Vec<StampedPose>>,
    /// The simulated time the reference is due again (ns).
    reference_due_ns: u64,
}

/// How often the reference goes out (simulated time): a subscriber that comes late (RViz
/// opened mid-run) has it within a second.
pub const REFERENCE_PERIOD_NS: u64 = 1_000_000_000;
/// The reference's poses are this far apart at most (ns of its time)...
const REFERENCE_STEP_NS: u64 = 50_000_000;
/// ...and at most this many.
const REFERENCE_MOST: u64 = 2_000;

impl Views {
    /// The views under namespace `ns` of a run of `trajectory` (the quad-X's reference, if
    /// it has one).
    pub fn new(ns: &str, trajectory: Option<&scenario::quad_x::TrajectoryConfig>) -> Self {
        let reference = trajectory.map(|tr| {
            let end = tr.end_ns();
            let step = REFERENCE_STEP_NS.max(end.div_ceil(REFERENCE_MOST));
            (0..=end.div_ceil(step))
                .map(|k| {
                    let t = (k * step).min(end);
                    let f = tr.sample(t);
                    let h = f.heading / 2.0;
                    (t, f.pos.into(), [h.cos(), 0.0, 0.0, h.sin()])
                })
                .collect()
        });
        Self {
            body: format!("{}/base_link", ns.trim_start_matches('/')),
            reference,
            reference_due_ns: 0,
        }
    }

    /// Whether the run has view `v`: `has` says whether the run has a topic.
    pub fn has(&self, v: View, has: impl Fn(Topic) -> bool) -> bool {
        match v {
            View::Reference => self.reference.is_some() && has(Topic::PlantTruth),
            v => has(v.source()),
        }
    }

    /// The views of a truth: its odometry, the clock, and the reference when it is due.
    pub fn of_truth(&mut self, t: &Truth, out: &mut impl FnMut(View, Vec<u8>)) {
        let ns = t.header.sim_time_ns;
        let o = m::Odometry {
            sim_ns: ns,
            pos: t.pos_g_m,
            quat: t.quat_gb,
            vel_g: t.vel_g_mps,
            omega_b: t.omega_b_radps,
            pose_var: [0.0; 6],
            twist_var: [0.0; 6],
        };
        out(View::TruthOdom, m::odometry(&o, MAP, &self.body));
        out(View::Clock, m::clock(ns));
        if let Some(poses) = &self.reference
            && ns >= self.reference_due_ns
        {
            out(View::Reference, m::path(ns, MAP, poses));
            self.reference_due_ns = (ns / REFERENCE_PERIOD_NS + 1) * REFERENCE_PERIOD_NS;
        }
    }

    /// The views of an estimate: its odometry (covariance: its variances), pose and `/tf`.
    pub fn of_estimate(&self, e: &EstimatedState, out: &mut impl FnMut(View, Vec<u8>)) {
        let ns = e.header.sim_time_ns;
        let pos = [e.x[0], e.x[1], e.x[2]];
        let v = e.variance;
        let o = m::Odometry {
            sim_ns: ns,
            pos,
            quat: e.quat_gb,
            vel_g: [e.x[6], e.x[7], e.x[8]],
            omega_b: [e.x[9], e.x[10], e.x[11]],
            pose_var: [v[0], v[1], v[2], v[3], v[4], v[5]],
            twist_var: [v[6], v[7], v[8], v[9], v[10], v[11]],
        };
        out(View::Odom, m::odometry(&o, MAP, &self.body));
        out(View::Pose, m::pose_stamped(ns, MAP, pos, e.quat_gb));
        out(View::Tf, m::tf(ns, MAP, &self.body, pos, e.quat_gb));
    }

    /// The view of an IMU sample.
    pub fn of_imu(&self, i: &Imu) -> Vec<u8> {
        m::imu(i.header.sim_time_ns, &self.body, i.gyro_radps, i.accel_mps2)
    }

    /// The view of a battery sample.
    pub fn of_battery(&self, b: &Battery) -> Vec<u8> {
        m::battery(b.header.sim_time_ns, &self.body, b.voltage_v, b.current_a)
    }

    /// The view of a plan: its predicted poses.
    pub fn of_plan(&self, p: &Plan) -> Vec<u8> {
        m::path(p.header.sim_time_ns, MAP, &m::plan_poses(p))
    }

    /// The reference's poses, if the run has one.
    pub fn reference(&self) -> Option<&[StampedPose]> {
        self.reference.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circle's reference: its poses are the trajectory's at their times, on the circle
    /// the scenario file names, start and end included, and it goes out on the first truth
    /// and then once a second of simulated time.
    #[test]
    fn a_circle_s_reference_is_the_scenario_s_circle_once_a_second() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let sc = scenario::Scenario::load(&root.join("scenarios/quadx-circle.toml"))
            .expect("quadx-circle");
        let tr = sc.trajectory.as_ref().expect("a trajectory");
        let mut views = Views::new("/fs_x", Some(tr));
        let poses = views.reference().expect("a reference").to_vec();
        assert_eq!(poses[0].0, 0);
        assert_eq!(poses.last().map(|p| p.0), Some(tr.end_ns()));
        for (t, p, q) in &poses {
            let f = tr.sample(*t);
            for (got, want) in p.iter().zip(f.pos.iter()) {
                assert!((got - want).abs() < 1e-12);
            }
            // A unit quaternion about z of the reference's heading.
            assert!((q[0] * q[0] + q[3] * q[3] - 1.0).abs() < 1e-12);
            assert!((2.0 * q[3].atan2(q[0]) - f.heading).abs() < 1e-9);
        }
        // On the file's circle (centre-m = [0, 0, 1], radius-m = 1.8), start and end too.
        for (t, p, _) in &poses {
            let r = p[0].hypot(p[1]);
            assert!(
                (r - 1.8).abs() < 1e-9 && (p[2] - 1.0).abs() < 1e-12,
                "{t}: {p:?}"
            );
        }
        // Out on the first truth, then at each whole second.
        let mut sent = Vec::new();
        for k in 0..2_500u64 {
            let mut t = Truth::default();
            t.header.sim_time_ns = k * 1_000_000;
            views.of_truth(&t, &mut |v, _| {
                if v == View::Reference {
                    sent.push(k);
                }
            });
        }
        assert_eq!(sent, vec![0, 1000, 2000]);
        // No trajectory, no reference view.
        let none = Views::new("/fs_x", None);
        assert!(!none.has(View::Reference, |_| true));
        assert!(views.has(View::Reference, |t| t == Topic::PlantTruth));
    }
}
