//! `launcher check`: validates a scenario file.

use std::path::PathBuf;

/// Arguments of `launcher check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// The scenario file.
    pub scenario: PathBuf,
}

/// Validates the file; prints what it found.
pub fn check(args: &CheckArgs) -> u8 {
    match scenario::Scenario::load(&args.scenario) {
        Ok(s) => {
            println!(
                "ok: {}: scenario '{}', {} mode, {} mission item(s), actuator limits {}, time limit {} s",
                args.scenario.display(),
                s.name,
                s.mode.name(),
                s.mission.len(),
                if s.actuator_limits { "enforced" } else { "off" },
                s.time_limit_s
            );
            crate::exit::OK
        }
        Err(e) => {
            eprintln!("launcher: invalid scenario: {e}");
            crate::exit::BAD_INPUT
        }
    }
}
