//! `guidance`: the NMPC guidance process (`guidance --run-id ID --scenario FILE`, as the
//! launcher starts it), or one cold solve (`guidance solve <scenario.toml>`).

use clap::Parser;

/// One cold solve of the guidance problem.
#[derive(Parser)]
#[command(name = "guidance", about)]
enum Cli {
    /// Solve (23)-(28) once, cold, from the scenario's initial state (or --state).
    Solve(guidance::solve::SolveArgs),
}

fn main() -> std::process::ExitCode {
    if std::env::args().nth(1).as_deref() == Some("solve") {
        runtime::init_logging();
        let Cli::Solve(a) = Cli::parse();
        return match guidance::solve::solve(&a) {
            Ok(true) => std::process::ExitCode::SUCCESS,
            Ok(false) => std::process::ExitCode::from(1),
            Err(e) => {
                tracing::error!("guidance solve: {e:#}");
                std::process::ExitCode::from(2)
            }
        };
    }
    let args = runtime::ServiceArgs::from_env();
    runtime::main_with("guidance", || guidance::node::run(&args))
}
