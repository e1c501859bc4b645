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
}
