//! `guidance --run-id ID --scenario FILE`: the NMPC guidance process; `guidance solve
//! <scenario.toml>`: one cold solve; `guidance --zenoh ENDPOINT`: the guidance of runs on
//! other hosts (the `zenoh` feature).

fn main() -> std::process::ExitCode {
    if std::env::args().any(|a| a == "--zenoh" || a.starts_with("--zenoh=")) {
        #[cfg(feature = "zenoh")]
        {
            let a = <offboard::RemoteArgs as clap::Parser>::parse();
            return runtime::main_with("guidance", || offboard::serve(&a));
        }
        #[cfg(not(feature = "zenoh"))]
        {
            eprintln!(
                "guidance --zenoh: this guidance was built without Zenoh: build or install the \
                 stack with its default features (`cargo install --path launcher`)"
            );
            return std::process::ExitCode::from(2);
        }
    }
    guidance::cli::main()
}
