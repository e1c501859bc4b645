//! `mixer --run-id ID --scenario FILE`: the control-allocation process.

fn main() -> std::process::ExitCode {
    let args = runtime::ServiceArgs::from_env();
    runtime::main_with("mixer", || mixer::run(&args))
}
