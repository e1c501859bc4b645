//! `mavlink --run-id ID --scenario FILE --mode M [--gcs ADDR]... [--report FILE]`: the run's
//! MAVLink endpoint (`mavlink_endpoint::service`), started by the launcher when the scenario
//! has a `[mavlink]` table or `launcher start --mavlink ADDR` is given.

use clap::Parser;

/// The run's MAVLink 2 endpoint over UDP.
#[derive(Parser)]
#[command(name = "mavlink", about)]
struct Args {
    #[command(flatten)]
    service: runtime::ServiceArgs,
    /// Ground stations to send telemetry to, in place of the scenario's `[mavlink] gcs`.
    #[arg(long)]
    gcs: Vec<std::net::SocketAddr>,
    /// Where to write the report (JSON) when stopped.
    #[arg(long)]
    report: Option<std::path::PathBuf>,
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    runtime::main_with("mavlink", || {
        mavlink_endpoint::service::serve(
            &a.service,
            &mavlink_endpoint::service::Options {
                gcs: a.gcs.clone(),
                report: a.report.clone(),
            },
        )
    })
}
