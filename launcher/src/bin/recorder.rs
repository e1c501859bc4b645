//! `recorder`: records a run and/or serves it live; `recorder attach`, `recorder live`: join
//! a running system.

fn main() -> std::process::ExitCode {
    recorder::cli::main()
}
