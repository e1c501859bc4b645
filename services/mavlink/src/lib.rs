//! The run's MAVLink endpoint: the `mavlink` service, which speaks MAVLink 2 (common
//! dialect) over UDP to ground stations (QGroundControl, MAVSDK, pymavlink): it streams the
//! telemetry they expect from the run's topics, in their frames (north-east-down,
//! forward-right-down), answers their requests, and records every frame in and out, raw, on
//! `mavlink/frames` with what became of it.
//!
//! `frames.rs` splits a datagram into frames and says what each is; `ned.rs` converts the
//! stack's frames to MAVLink's and local positions to latitude and longitude;
//! `telemetry.rs` builds each streamed message and keeps the streams' rates; `command.rs`
//! turns commands and setpoints into the commander's requests; `mission.rs` turns a
//! mission's items into the commander's; `service.rs`
//! is the process; `report.rs` what it did, for the run's summary.

pub mod command;
pub mod frames;
pub mod mission;
pub mod ned;
pub mod report;
pub mod service;
pub mod telemetry;

pub use report::Report;
