//! Scenario files (`scenarios/*.toml`), read in three stages: [`mod@file`] reads the TOML and
//! resolves `extends`, [`raw`] is what serde reads (unknown keys refused, kebab-case, closed
//! choices as enums, durations as nanoseconds, defaults documented with units), and
//! [`validate`] checks every value against its physical range into the typed [`Scenario`].
//! Every error names the file, the key and the reason.
//!
//! The launcher validates a scenario before anything starts; each service loads the same
//! file and uses only its own table (and the shared `[vehicle]`).
//!
//! The typed tables, every name at the crate's root: `scenario.rs` ([`Scenario`], loading),
//! `vehicle_config.rs` ([`VehicleConfig`]; each kind's own in [`quad_x`], [`quad_plus`]),
//! `route.rs` ([`Wayset`], [`Waypoint`], [`RouteProgress`], [`EndCondition`]),
//! `mission.rs` ([`MissionItem`]), `guidance.rs` ([`GuidanceConfig`]), `expect.rs`
//! ([`Expectations`]), `run.rs` ([`TimeMode`], [`PlantConfig`], [`RealtimeSetting`],
//! [`EstimatorMode`], [`BridgeConfig`]), [`sensors`], [`faults`], `error.rs`
//! ([`ScenarioError`]); [`mavlink`] (`[mavlink]`, the ground link); [`commander`] (`[commander]`, who commands); [`set`]: `--set KEY=VALUE`; [`units`]: durations and angles.

mod check;
pub mod commander;
mod decode;
pub mod faults;
pub mod file;
pub mod load_cell;
pub mod mavlink;
pub mod params;
pub mod quad_plus;
pub mod quad_x;
pub mod raw;
pub mod sensors;
pub mod set;
pub mod units;
pub mod validate;

mod error;
mod expect;
mod guidance;
mod load;
mod mission;
mod route;
mod run;
mod scenario;
mod vehicle_config;

pub use error::*;
pub use expect::*;
pub use guidance::*;
pub use ipc_types::ServiceId;
pub use load::*;
pub use mission::*;
pub use route::*;
pub use run::*;
pub use scenario::*;
pub use vehicle_config::*;

#[cfg(test)]
mod tests;
