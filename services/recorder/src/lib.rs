//! The MCAP recorder: every topic of a run into one file that Foxglove opens without plugins
//! and any MCAP library reads.
//!
//! - [`schema`]: ROS 2 message definitions and JSON Schemas generated from the wire types.
//! - [`sink`]: the MCAP file: channels, gaps against the publishers' sequence numbers,
//!   attachment and metadata, zstd chunks written as they complete.
//! - [`node`]: the subscriptions and the drain loop.
//! - `feed`: where a topic's messages come from (shared memory, or Zenoh with the `zenoh`
//!   feature).
//! - `views`: the Foxglove views derived from the messages (`/tf`, `/rotors`, paths).
//! - [`live`]: the Foxglove WebSocket server of `--live`.
//! - [`cli`]: the `recorder` command line; [`pytypes`]: the Python module's wire types.
//! - [`read`]: decoding a recording's messages, CDR or JSON.
//! - [`diff`]: two recordings compared message by message.

pub mod cli;
pub mod diff;
mod feed;
pub mod goals;
pub mod live;
pub mod node;
pub mod pytypes;
pub mod read;
pub mod ros2pkg;
pub mod schema;
pub mod sink;
mod views;
#[cfg(feature = "zenoh")]
mod zenoh_feed;

/// Said when a build without the `zenoh` feature is asked for a run over Zenoh.
#[cfg(not(feature = "zenoh"))]
pub(crate) const NO_ZENOH: &str = "this recorder was built without Zenoh (--zenoh): build or install \
     the stack with its default features (`cargo install --path launcher`)";
