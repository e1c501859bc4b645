//! What a bridge reports of a run: plain data, without Zenoh, so that the launcher's summary
//! reads it in a build without the network.

/// What a bridge carried, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TopicCount {
    /// The topic.
    pub topic: String,
    /// `export` or `import`.
    pub direction: String,
    /// Messages carried.
    pub carried: u64,
    /// Samples refused (import only).
    pub refused: u64,
    /// The first refusal, said.
    pub first_refusal: Option<String>,
    /// Messages lost while the link was cut (export: taken from the run and not sent).
    #[serde(default)]
    pub lost_while_cut: u64,
}

/// A cut of the link, as the bridge lived it (simulated seconds; the wall time from the
/// session's reopening to the first message back).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cut {
    /// The session closed.
    pub cut_at_s: f64,
    /// The session open again.
    pub reopened_at_s: Option<f64>,
    /// The first message back over it (an import; for an export-only bridge, a subscriber
    /// on Zenoh again).
    pub back_at_s: Option<f64>,
    /// Wall time from the reopening to that message (ms).
    pub back_after_ms: Option<f64>,
}

/// Percentiles of a delay (ms).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DelayMs {
    /// Samples.
    pub n: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl DelayMs {
    /// The percentiles of `ns` (empty: `None`).
    pub fn of(mut ns: Vec<u64>) -> Option<Self> {
        if ns.is_empty() {
            return None;
        }
        ns.sort_unstable();
        let at = |q: f64| ns[((ns.len() - 1) as f64 * q).round() as usize] as f64 * 1e-6;
        Some(Self {
            n: ns.len(),
            p50: at(0.5),
            p99: at(0.99),
            max: at(1.0),
        })
    }
}

/// What the bridge did in a run: the launcher's summary carries it.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// Where it listened and what it connected to.
    pub listen: Vec<String>,
    /// Connected endpoints.
    pub connect: Vec<String>,
    /// The service it offered the run to, which accepted it.
    pub offered: Option<String>,
    /// Per topic.
    pub topics: Vec<TopicCount>,
    /// The link's cuts.
    pub cuts: Vec<Cut>,
    /// From an estimate's publication to its plan's arrival back on this host: the network
    /// both ways, the remote host's queues and the solve (ms).
    pub plan_delay_ms: Option<DelayMs>,
    /// The same without the solve's own time: what the link and the bridges add (ms).
    pub plan_link_ms: Option<DelayMs>,
    /// The ROS 2 side, when the run has one (`[bridge.ros2]`).
    #[serde(default)]
    pub ros2: Option<Ros2Report>,
}

/// What the bridge's ROS 2 side did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ros2Report {
    /// The ROS domain.
    pub domain: u32,
    /// The run's namespace.
    pub namespace: String,
    /// The endpoints it listened on as the graph's router.
    pub listen: Vec<String>,
    /// The router it joined.
    pub connect: Vec<String>,
    /// Per ROS 2 topic: its name, type, type hash and the messages published.
    pub topics: Vec<Ros2Topic>,
    /// Goals (a pose, or a path's poses) passed to the commander.
    pub goals_passed: u64,
    /// Goals refused before the commander, each with its reason.
    pub goals_refused: Vec<GoalRefusal>,
    /// The commander's decisions on the requests of ROS 2, refusals said.
    pub decisions: Vec<GoalRefusal>,
}

/// One ROS 2 topic of the run.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Ros2Topic {
    /// Its full name (`/fs_run/odom`).
    pub name: String,
    /// Its type (`nav_msgs/msg/Odometry`).
    pub ros_type: String,
    /// Its RIHS01 hash.
    pub type_hash: String,
    /// `publish` or `subscribe`.
    pub direction: String,
    /// Messages published (or taken).
    pub count: u64,
}

/// A goal refused, or a decision on one.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GoalRefusal {
    /// Simulated time (s).
    pub t_s: f64,
    /// The topic it came on.
    pub topic: String,
    /// Why (or `accepted`).
    pub reason: String,
}
