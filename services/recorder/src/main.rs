//! `recorder --run-id ID --output FILE [--scenario FILE]`: records a run (the launcher starts
//! it this way). `recorder attach [--run ID] [--output FILE]`: joins a running system, records
//! from then on, and closes the file on Ctrl-C or when the run ends.

use anyhow::Result;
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
    /// How the wire types' messages are written.
    #[arg(long, value_enum, default_value_t)]
    encoding: recorder::node::Encoding,
}

fn run(a: &Args) -> Result<()> {
    let mut meta = BTreeMap::new();
    meta.insert("run_id".to_string(), a.run_id.clone());
    meta.insert("encoding".to_string(), a.encoding.name().to_string());
    meta.insert(
        "software".to_string(),
        format!("flightstack {}", env!("CARGO_PKG_VERSION")),
    );
    let mut guidance = false;
    let mut vehicle = None;
    let mut attachment = None;
    if let Some(path) = &a.scenario {
        let sc = scenario::Scenario::load(path)?;
        guidance = sc.guidance.is_some();
        vehicle = Some(sc.vehicle);
        meta.insert("scenario".to_string(), sc.name.clone());
        meta.insert(
            "mode".to_string(),
            a.mode.clone().unwrap_or_else(|| sc.mode.name().to_string()),
        );
        // The scenario as it flies, its `extends` chain resolved: the recording stands alone.
        attachment = Some(scenario::resolved_text(path)?.into_bytes());
    }
    let mut sink = recorder::sink::Sink::create(&a.output, true, &meta)?;
    if let Some(bytes) = attachment {
        sink.attach("scenario.toml", "application/toml", &bytes)?;
    }
    recorder::node::record(
        &a.run_id,
        sink,
        guidance,
        vehicle,
        recorder::node::Until::Stopped,
        a.encoding,
    )
}

/// `recorder attach`: join a running system and record it from now on.
#[derive(Parser)]
#[command(name = "recorder attach", about)]
struct AttachArgs {
    /// The run to record; needed when several are running.
    #[arg(long)]
    run: Option<String>,
    /// The MCAP file; default `logs/<run>-attach-<pid>.mcap`.
    #[arg(long)]
    output: Option<PathBuf>,
    /// How the wire types' messages are written.
    #[arg(long, value_enum, default_value_t)]
    encoding: recorder::node::Encoding,
}

fn attach(a: &AttachArgs) -> Result<()> {
    let runs = runtime::runs_present();
    let run = match &a.run {
        Some(r) => {
            anyhow::ensure!(
                runs.contains(r),
                "no running system '{r}' (running: {})",
                list(&runs)
            );
            r.clone()
        }
        None => match runs.as_slice() {
            [] => anyhow::bail!("no running system found"),
            [one] => one.clone(),
            _ => anyhow::bail!(
                "several systems are running, choose one with --run: {}",
                list(&runs)
            ),
        },
    };
    let output = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("logs/{run}-attach-{}.mcap", std::process::id())));
    let mut meta = BTreeMap::new();
    meta.insert("run_id".to_string(), run.clone());
    meta.insert(
        "software".to_string(),
        format!("flightstack {}", env!("CARGO_PKG_VERSION")),
    );
    meta.insert("attached".to_string(), "true".to_string());
    meta.insert("encoding".to_string(), a.encoding.name().to_string());
    tracing::info!(
        "recorder: attached to run {run}, recording into {}",
        output.display()
    );
    // An attached recorder starts mid-stream: the first sequence number of a topic is no gap.
    let sink = recorder::sink::Sink::create(&output, false, &meta)?;
    recorder::node::record(
        &run,
        sink,
        true,
        None,
        recorder::node::Until::RunEnds,
        a.encoding,
    )?;
    tracing::info!("recorder: {} closed", output.display());
    Ok(())
}

fn list(runs: &[String]) -> String {
    if runs.is_empty() {
        "none".into()
    } else {
        runs.join(", ")
    }
}

fn main() -> std::process::ExitCode {
    if std::env::args().nth(1).as_deref() == Some("attach") {
        let a = AttachArgs::parse_from(std::env::args().skip(1));
        return runtime::main_with("recorder", || attach(&a));
    }
    let args = Args::parse();
    runtime::main_with("recorder", || run(&args))
}
