//! The run's own tables: its time mode, `[plant]`, `[realtime.<service>]`, the estimator's
//! mode, `[bridge]`.

use crate::ServiceId;
use serde::Deserialize;

/// How simulated time advances, `[run] mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeMode {
    /// The plant advances a tick only once the mixer's command for it has arrived:
    /// deterministic, as fast as the processes allow.
    #[default]
    Lockstep,
    /// The plant ticks on the wall clock with absolute deadlines; late commands are counted.
    Realtime,
}

impl TimeMode {
    /// The name used in scenario files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// `[plant]`: plant options.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantConfig {
    /// First-order spin time constant (s); `None` (the default): the commanded spin applies
    /// at once, as in the paper.
    pub spin_time_constant_s: Option<f64>,
    /// Largest tilt rate (rad/s); `None` (the default): tilts follow the command at once.
    pub tilt_rate_max_radps: Option<f64>,
    /// Realtime only: sleep until this long before each tick's deadline, then spin to it
    /// (us, below 1000): the timer's wakeup latency no longer delays the tick, at the cost
    /// of that much CPU per tick. Default 0 (sleep to the deadline).
    pub deadline_spin_us: u64,
    /// How the rigid body is integrated over each 1 ms tick. Default RK4.
    pub integrator: Integrator,
}

/// `[plant] integrator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Classic fourth-order Runge-Kutta (the default).
    #[default]
    Rk4,
    /// Explicit (forward) Euler: seed 000's own numerics ("integrated with Euler at 1 ms"),
    /// to reproduce them; a tilt-quad only.
    Euler,
}

/// `[realtime.<service>]`: where and how a service runs in realtime mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeSetting {
    /// The service.
    pub service: ServiceId,
    /// The core it is pinned to.
    pub cpu: Option<usize>,
    /// Its SCHED_FIFO priority.
    pub priority: Option<i32>,
}

/// `[estimator] mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorMode {
    /// The state taken from `plant/truth`.
    Truth,
    /// The complementary and Kalman filters on the simulated sensors (the default).
    #[default]
    Filter,
    /// Seed 003's complementary filter of gyro and accelerometer for roll and pitch, the gyro
    /// for yaw, the range sensor for altitude (a vehicle flown on attitude and altitude).
    Complementary,
}

/// `[bridge]`: what the run's bridge carries between its shared memory and Zenoh.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BridgeConfig {
    /// Topics to Zenoh.
    pub export: Vec<ipc_types::Topic>,
    /// Topics from Zenoh.
    pub import: Vec<ipc_types::Topic>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Simulated time starts once every exported topic has a subscriber on Zenoh.
    pub wait_for_subscribers: bool,
    /// `[bridge.ros2]`, when the run is on ROS 2 too.
    pub ros2: Option<Ros2Config>,
}

/// `[bridge.ros2]`: the run on a ROS 2 graph of rmw_zenoh.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Config {
    /// The ROS domain id.
    pub domain: u32,
    /// The namespace; `None`: the run id's ([`Ros2Config::namespace_of`]).
    pub namespace: Option<String>,
    /// Endpoints to listen on as the graph's router (empty when `connect` is given).
    pub listen: Vec<String>,
    /// A router to join as a peer.
    pub connect: Vec<String>,
    /// Goals from ROS 2 are taken.
    pub goals: bool,
    /// Simulated time starts once `/clock` has a subscriber on the graph.
    pub wait_for_subscribers: bool,
}

impl Ros2Config {
    /// The namespace of run `run_id`: the configured one, else `/fs_<run id>` with every
    /// character other than a letter, a digit or `_` made `_` (a ROS name holds no `-`).
    pub fn namespace_of(&self, run_id: &str) -> String {
        match &self.namespace {
            Some(ns) => ns.clone(),
            None => {
                let id: String = run_id
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || c == '_' {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
                format!("/fs_{id}")
            }
        }
    }
}

/// Whether `ns` is a ROS 2 namespace: `/`, or `/` and tokens of letters, digits and `_`
/// (none starting with a digit) joined by `/`, with no `/` at the end.
pub fn is_ros2_namespace(ns: &str) -> bool {
    let Some(rest) = ns.strip_prefix('/') else {
        return false;
    };
    rest.is_empty()
        || rest.split('/').all(|t| {
            t.chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}
