//! `plant --run-id ID --scenario FILE`: the plant process.

fn main() -> std::process::ExitCode {
    let args = runtime::ServiceArgs::from_env();
    runtime::main_with("plant", || plant::run(&args))
}
