//! The `guidance` command: the NMPC guidance process (`guidance --run-id ID --scenario FILE`,
//! as the launcher starts it) or one cold solve (`guidance solve <scenario.toml>`). Its
//! binary lives in the launcher's package, so one `cargo install` installs the stack; the
//! binary also serves runs of other hosts (`guidance --zenoh ENDPOINT`, the `offboard`
//! crate).

use clap::Parser;

/// One cold solve of the guidance problem.
#[derive(Parser)]
#[command(name = "guidance", about)]
enum Cli {
    /// Solve (23)-(28) once, cold, from the scenario's initial state (or --state).
    Solve(crate::solve::SolveArgs),
}

/// The `guidance` binary's `main`.
pub fn main() -> std::process::ExitCode {
    if std::env::args().nth(1).as_deref() == Some("solve") {
        runtime::init_logging();
        let Cli::Solve(a) = Cli::parse();
        return match crate::solve::solve(&a) {
            Ok(true) => std::process::ExitCode::SUCCESS,
            Ok(false) => std::process::ExitCode::from(1),
            Err(e) => {
                tracing::error!("guidance solve: {e:#}");
                std::process::ExitCode::from(2)
            }
        };
    }
    let args = runtime::ServiceArgs::from_env();
    runtime::main_with("guidance", || crate::node::run(&args))
}
