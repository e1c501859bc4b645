//! `controller --run-id ID --scenario FILE`: the controller process.

fn main() -> std::process::ExitCode {
    let args = runtime::ServiceArgs::from_env();
    runtime::main_with("controller", || controller::run(&args))
}
