//! `launcher check`: validates a scenario file.

use std::path::PathBuf;

/// Arguments of `launcher check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Print the resolved scenario (its `extends` chain merged) as TOML.
    #[arg(long)]
    pub print: bool,
}

/// Validates the file; prints what it found.
pub fn check(args: &CheckArgs) -> crate::Outcome {
    match scenario::Scenario::load(&args.scenario) {
        Ok(s) => {
            if args.print {
                print!(
                    "{}",
                    scenario::resolved_text(&args.scenario).map_err(crate::Failure::bad)?
                );
            }
            println!(
                "ok: {}: scenario '{}', vehicle {}, {} mode, {} mission item(s), actuator limits {}, time limit {} s",
                args.scenario.display(),
                s.name,
                s.vehicle.kind().name(),
                s.mode.name(),
                s.mission.len(),
                if s.vehicle.actuator_limits() {
                    "enforced"
                } else {
                    "off"
                },
                s.time_limit_s()
            );
            Ok(crate::exit::OK)
        }
        Err(e) => Err(crate::Failure::bad(format!("invalid scenario: {e}"))),
    }
}
