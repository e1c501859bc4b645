//! The service runtime shared by every process of the stack. Every name is at the crate's
//! root; each file holds one idea:
//!
//! - `bus.rs`: [`Bus`], one iceoryx2 node in the run's namespace (its own config prefix, so
//!   the run's shared memory is found and removed by prefix), creating each topic as a
//!   publish-subscribe service paired with an event service of the same name, with one QoS
//!   for every process.
//! - `publisher.rs`: [`Pub`] stamps the header (sequence number, wall clock), applies the
//!   topic's faults and notifies after sending; `subscriber.rs`: [`Sub`] waits on the event
//!   and drains it, so a consumer never busy-polls; `wait.rs`: how it waits ([`WaitMode`]).
//! - `waker.rs`: the threads that wake waits (a topic's watchdog, the bus's waker).
//! - `health.rs`: [`HealthReporter`], the service's `health/<service>` topic.
//! - `signals.rs`: [`StopFlag`], SIGINT and SIGTERM set a flag that every loop checks.
//! - `service.rs`: [`ServiceArgs`], the command line every service takes; logging.
//! - `runs.rs`: a run's namespace from outside (its files, whether it is alive, its end).
//! - [`clock`]: `CLOCK_MONOTONIC` and absolute-deadline sleeps for the 1 kHz realtime loop;
//!   [`link`]: a consumer's link to its periodic input; [`corrupt`], [`digest`],
//!   [`baseline`], [`transport`], [`error`].

pub mod baseline;
mod bus;
pub mod clock;
pub mod corrupt;
pub mod digest;
pub mod error;
mod health;
pub mod link;
mod message;
mod node;
mod publisher;
mod runs;
mod service;
mod signals;
mod subscriber;
pub mod transport;
mod wait;
mod waker;

/// The iceoryx2 service type every process of the stack uses.
pub type Ipc = transport::Ipc;

pub use bus::*;
pub use error::{Error, Result};
pub use health::*;
pub use message::*;
pub use publisher::*;
pub use runs::*;
pub use service::*;
pub use signals::*;
pub use subscriber::*;
pub use wait::*;
pub use waker::*;
