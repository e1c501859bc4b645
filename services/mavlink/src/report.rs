//! What the endpoint did, written when it stops (`<output-dir>/<run-id>.mavlink.json`) and
//! put in the run's summary.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The endpoint's report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The address it received on (the port chosen, when `bind` asked for port 0).
    pub bind: String,
    /// The ground stations' addresses it sent to before they spoke.
    pub gcs: Vec<String>,
    /// The peers that sent it datagrams, answered at their own address.
    pub peers: Vec<String>,
    /// Datagrams received.
    pub datagrams_in: u64,
    /// Bytes received.
    pub bytes_in: u64,
    /// Received spans by outcome (`accepted`, `bad-crc`, ...; `ipc_types::frame_outcome`):
    /// every byte received lies in exactly one.
    pub frames_in: BTreeMap<String, u64>,
    /// Frames sent (each once, whatever the number of peers).
    pub frames_out: u64,
    /// Frames sent by message name.
    pub messages_out: BTreeMap<String, u64>,
    /// Commands answered, `<command id>: <MAV_RESULT>` counts.
    pub commands: BTreeMap<String, BTreeMap<String, u64>>,
    /// HEARTBEATs received from ground stations.
    pub gcs_heartbeats: u64,
    /// Datagrams the socket refused to send (no one listening at an address, ...).
    pub send_errors: u64,
    /// Offboard setpoints refused (not local NED, not positions, not finite).
    #[serde(default)]
    pub setpoints_refused: u64,
    /// MISSION_ACKs sent, by MAV_MISSION_RESULT: each upload's and clear's outcome.
    #[serde(default)]
    pub mission_acks: BTreeMap<String, u64>,
}
