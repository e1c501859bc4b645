//! The bridge: chosen topics of a run carried between iceoryx2 and Zenoh, both ways.
//!
//! On Zenoh a topic is the key `flightstack/<run-id>/<topic>` (`plant/truth`). Each sample's
//! payload is the message's bytes as they lie in shared memory, unchanged; its attachment
//! ([`Attachment`]) names the wire type (the iceoryx2 type name, version included), its size
//! and carries the message header, so a receiver checks what it got before it looks at the
//! bytes. A sample whose type name or size the receiving side does not know for that topic
//! is refused and counted ([`Refusal`]), never published.
//!
//! Exported topics are sent reliably with congestion control `Block`: a slow link holds the
//! bridge, whose iceoryx2 queue then holds the publisher (lockstep delivery is reliable), so
//! nothing is lost on the way; in realtime the flight's publishers do not wait for the
//! bridge (they drop to a full queue), and the losses show as sequence gaps downstream.
//!
//! Without its `zenoh` feature the crate is [`report`] and the ROS 2 messages of [`ros2`]
//! alone: what the launcher reads of a bridge's run and writes to a ROS 2 bag, for a stack
//! built without the network.

pub mod report;
pub use report::TopicCount;

#[cfg(feature = "zenoh")]
mod carry;
#[cfg(feature = "zenoh")]
pub use carry::*;
pub mod ros2;
#[cfg(feature = "zenoh")]
pub mod service;
