//! `estimator --run-id ID --scenario FILE`: the estimator process.

fn main() -> std::process::ExitCode {
    let args = runtime::ServiceArgs::from_env();
    runtime::main_with("estimator", || estimator::run(&args))
}
