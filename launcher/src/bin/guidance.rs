//! `guidance --run-id ID --scenario FILE`: the NMPC guidance process; `guidance solve
//! <scenario.toml>`: one cold solve.

fn main() -> std::process::ExitCode {
    guidance::cli::main()
}
