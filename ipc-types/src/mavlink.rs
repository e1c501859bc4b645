//! `mavlink/frames`: every MAVLink frame the run's ground link received or sent, raw, with
//! what became of it.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// The longest MAVLink 2 frame: 10 header bytes, 255 of payload, 2 of checksum, 13 of
/// signature.
pub const MAVLINK_FRAME_MAX: usize = 280;

/// Which way a frame went, [`MavlinkFrame::direction`].
pub mod frame_direction {
    /// From a ground station to the vehicle.
    pub const IN: u32 = 0;
    /// From the vehicle.
    pub const OUT: u32 = 1;
}

/// What became of a received frame, [`MavlinkFrame::outcome`] (an outbound frame is
/// [`frame_outcome::ACCEPTED`]).
pub mod frame_outcome {
    /// Parsed and handled.
    pub const ACCEPTED: u32 = 0;
    /// Bytes that do not start a frame (no start marker): skipped up to the next marker.
    pub const NOT_A_FRAME: u32 = 1;
    /// Cut short: the datagram ended before the frame its header announced.
    pub const TRUNCATED: u32 = 2;
    /// The checksum does not match the bytes.
    pub const BAD_CRC: u32 = 3;
    /// A message id the common dialect does not have.
    pub const UNKNOWN_ID: u32 = 4;
    /// A payload the dialect cannot decode (an enum value out of its range).
    pub const BAD_PAYLOAD: u32 = 5;
    /// A frame with incompatibility flags this endpoint does not know.
    pub const UNSUPPORTED_FLAGS: u32 = 6;
    /// Addressed to another system or component: ignored.
    pub const NOT_FOR_US: u32 = 7;
    /// Well-formed, and refused: a value out of range or not finite, a command in a state
    /// that does not take it. A STATUSTEXT (or the COMMAND_ACK) says why.
    pub const REFUSED: u32 = 8;
    /// Well-formed, of a message this endpoint does not handle: counted and ignored.
    pub const IGNORED: u32 = 9;
    /// Not signed, on a link that signs (`[mavlink] signing-key-file`): refused.
    pub const UNSIGNED: u32 = 10;
    /// Signed with another key, or replayed (its timestamp not newer than its stream's
    /// newest): refused.
    pub const BAD_SIGNATURE: u32 = 11;
    /// The number of outcomes.
    pub const COUNT: usize = 12;
    /// The outcomes' names, by value, as the summary and the report print them.
    pub const NAMES: [&str; COUNT] = [
        "accepted",
        "not-a-frame",
        "truncated",
        "bad-crc",
        "unknown-id",
        "bad-payload",
        "unsupported-flags",
        "not-for-us",
        "refused",
        "ignored",
        "unsigned",
        "bad-signature",
    ];
}

/// `mavlink/frames`, on traffic: one MAVLink frame received or sent by the run's `mavlink`
/// service, as its bytes lay on the wire (a span of bytes that is no frame too, when
/// received), stamped with the simulated time the service had seen when it handled it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable)]
#[repr(C)]
#[type_name("fs.mavlink.Frame.v1")]
pub struct MavlinkFrame {
    /// Common header: `sim_time_ns` = the newest simulated time the service had seen.
    pub header: Header,
    /// One of [`frame_direction`].
    pub direction: u32,
    /// One of [`frame_outcome`].
    pub outcome: u32,
    /// The frame's message id (0 when it has none: no frame, truncated before the id).
    pub msg_id: u32,
    /// The span's length in bytes; `bytes` holds its first [`MAVLINK_FRAME_MAX`].
    pub len: u32,
    /// The bytes, zero-padded.
    #[serde(with = "crate::byte_array")]
    pub bytes: [u8; MAVLINK_FRAME_MAX],
}
const _: () = assert!(size_of::<MavlinkFrame>() == 328);

impl Default for MavlinkFrame {
    fn default() -> Self {
        Self::zeroed()
    }
}

impl MavlinkFrame {
    /// A frame of `bytes` (cut at [`MAVLINK_FRAME_MAX`]; `len` keeps their whole length).
    pub fn of(direction: u32, outcome: u32, msg_id: u32, bytes: &[u8]) -> Self {
        let mut f = Self {
            direction,
            outcome,
            msg_id,
            len: bytes.len() as u32,
            ..Self::default()
        };
        let n = bytes.len().min(MAVLINK_FRAME_MAX);
        f.bytes[..n].copy_from_slice(&bytes[..n]);
        f
    }

    /// The bytes recorded (the first [`MAVLINK_FRAME_MAX`] of the span).
    pub fn recorded(&self) -> &[u8] {
        &self.bytes[..(self.len as usize).min(MAVLINK_FRAME_MAX)]
    }
}
