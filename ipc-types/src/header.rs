//! The header every message starts with: its sequence number, its simulated times and its
//! publish stamp.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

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
