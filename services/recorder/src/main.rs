//! `recorder --run-id ID --output FILE [--scenario FILE]`: records a run (the launcher starts
//! it this way).

use anyhow::{Context, Result};
use clap::Parser;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Records every topic of a run into an MCAP file.
#[derive(Parser)]
#[command(name = "recorder", about)]
struct Args {
    /// The run to record.
    #[arg(long)]
    run_id: String,
    /// The MCAP file to write.
    #[arg(long)]
    output: PathBuf,
    /// The run's scenario file, attached to the recording.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The run's time mode (recorded in the metadata).
    #[arg(long)]
    mode: Option<String>,
}

fn run(a: &Args) -> Result<()> {
    let mut meta = BTreeMap::new();
    meta.insert("run_id".to_string(), a.run_id.clone());
    meta.insert(
        "software".to_string(),
        format!("flightstack {}", env!("CARGO_PKG_VERSION")),
    );
    let mut guidance = false;
    let mut attachment = None;
    if let Some(path) = &a.scenario {
        let sc = scenario::Scenario::load(path)?;
        guidance = sc.guidance.is_some();
        meta.insert("scenario".to_string(), sc.name.clone());
        meta.insert(
            "mode".to_string(),
            a.mode.clone().unwrap_or_else(|| sc.mode.name().to_string()),
        );
        attachment =
            Some(std::fs::read(path).with_context(|| format!("reading {}", path.display()))?);
    }
    let mut sink = recorder::sink::Sink::create(&a.output, true, &meta)?;
    if let Some(bytes) = attachment {
        sink.attach("scenario.toml", "application/toml", &bytes)?;
    }
    recorder::node::record(&a.run_id, sink, guidance)
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    runtime::main_with("recorder", || run(&args))
}
