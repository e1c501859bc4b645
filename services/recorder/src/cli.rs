//! The `recorder` command (its binary lives in the launcher's package, so one `cargo install`
//! installs the stack). `recorder --run-id ID [--output FILE] [--live [ADDR]] [--scenario FILE]`: records a run
//! and/or serves it live (the launcher starts it this way). `recorder attach [--run ID]
//! [--output FILE] [--zenoh ENDPOINT]`: joins a running system (here, or on another host
//! through its bridge), records from then on, and closes the file on Ctrl-C or when the run
//! ends. `recorder live [--run ID] [ADDR]`: joins a running system
//! and serves it to Foxglove until Ctrl-C or the run's end.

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
    /// The MCAP file to write (none: the live view only).
    #[arg(long)]
    output: Option<PathBuf>,
    /// Serve the run live to Foxglove WebSocket clients, on ADDR (default 127.0.0.1:8765).
    #[arg(long, num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR)]
    live: Option<String>,
    /// Where to write what the live view served, as JSON, when it ends.
    #[arg(long)]
    live_report: Option<PathBuf>,
    /// Live clients to wait for (each subscribed to something) before saying every input is
    /// connected: the launcher starts simulated time only then.
    #[arg(long, default_value_t = 0, requires = "live")]
    live_clients: u32,
    /// The run's scenario file, attached to the recording.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The run's time mode (recorded in the metadata).
    #[arg(long)]
    mode: Option<String>,
    /// How the wire types' messages are written.
    #[arg(long, value_enum, default_value_t)]
    encoding: crate::node::Encoding,
    /// The run has a bridge: its health is recorded (and waited for) too.
    #[arg(long)]
    bridge: bool,
    /// The run has a MAVLink endpoint: its frames and health are recorded (and waited for).
    #[arg(long)]
    mavlink: bool,
    /// The run's commander takes requests or replays recorded targets: its decisions and
    /// targets are recorded (and waited for).
    #[arg(long)]
    commander: bool,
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
    let mut goals = false;
    let mut requests = false;
    let mut vehicle = None;
    let mut load_cell = false;
    let mut attachment = None;
    if let Some(path) = &a.scenario {
        let sc = scenario::Scenario::load(path)?;
        guidance = sc.guidance.is_some();
        use scenario::commander::CommandSource;
        // Goals from the live view, when it serves; `commander/request` recorded when a
        // source other than the MAVLink endpoint (`--mavlink`) will publish there: the
        // bridge's ROS 2 side, or this recorder's live view (a topic nobody publishes would
        // be waited for in vain).
        goals = a.live.is_some() && sc.commander.accept.contains(&CommandSource::Foxglove);
        requests = goals || sc.commander.accept.contains(&CommandSource::Ros2);
        vehicle = Some(sc.vehicle);
        load_cell = sc.load_cell.is_some();
        meta.insert("scenario".to_string(), sc.name.clone());
        meta.insert(
            "mode".to_string(),
            a.mode.clone().unwrap_or_else(|| sc.mode.name().to_string()),
        );
        // The scenario as it flies, its `extends` chain resolved: the recording stands alone.
        attachment = Some(scenario::resolved_text(path)?.into_bytes());
    }
    let mut file = a
        .output
        .as_ref()
        .map(|path| crate::sink::Sink::create(path, true, &meta))
        .transpose()?;
    if let (Some(sink), Some(bytes)) = (&mut file, attachment) {
        sink.attach("scenario.toml", "application/toml", &bytes)?;
    }
    let live = a
        .live
        .as_deref()
        .map(crate::live::LiveBuilder::bind)
        .transpose()?
        .map(|l| if goals { l.with_client_publish() } else { l });
    let report = crate::node::record(
        &a.run_id,
        crate::node::Outputs::new(file, live)?,
        crate::node::Options {
            guidance,
            bridge: a.bridge,
            mavlink: a.mavlink,
            commander: a.commander,
            vehicle,
            load_cell,
            until: crate::node::Until::Stopped,
            encoding: a.encoding,
            live_clients: a.live_clients,
            zenoh: Vec::new(),
            goals,
            requests,
        },
    )?;
    write_report(report.as_ref(), a.live_report.as_deref())
}

/// Logs what the live view served, and writes it as JSON to `path`.
fn write_report(
    report: Option<&crate::live::LiveReport>,
    path: Option<&std::path::Path>,
) -> Result<()> {
    let Some(r) = report else { return Ok(()) };
    for c in &r.clients {
        tracing::info!(
            "live view: client {} ({}): {} messages sent, {} dropped, {} unsent at the end",
            c.id,
            c.address,
            c.sent,
            c.dropped,
            c.unsent
        );
    }
    if let Some(path) = path {
        let text = serde_json::to_string_pretty(r)?;
        std::fs::write(path, text)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    }
    Ok(())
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
    encoding: crate::node::Encoding,
    /// Record a run on another host from Zenoh, through its bridge: the endpoint to connect
    /// to (`tcp/10.0.0.1:7447`); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    zenoh: Vec<String>,
}

/// `recorder live`: join a running system and serve it to Foxglove.
#[derive(Parser)]
#[command(name = "recorder live", about)]
struct LiveArgs {
    /// The run to serve; needed when several are running.
    #[arg(long)]
    run: Option<String>,
    /// The address to listen on.
    #[arg(default_value = crate::live::DEFAULT_ADDR)]
    addr: String,
    /// How the wire types' messages are served.
    #[arg(long, value_enum, default_value_t)]
    encoding: crate::node::Encoding,
    /// Where to write what the live view served, as JSON, when it ends.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Serve a run of another host, from Zenoh through its bridge (a ground station): the
    /// endpoint to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    zenoh: Vec<String>,
}

fn live(a: &LiveArgs) -> Result<()> {
    let run = run_of(a.run.as_deref(), &a.zenoh)?;
    let live = crate::live::LiveBuilder::bind(&a.addr)?;
    tracing::info!("recorder: serving run {run} live on ws://{}", a.addr);
    let report = crate::node::record(
        &run,
        crate::node::Outputs::new(None, Some(live))?,
        crate::node::Options {
            zenoh: a.zenoh.clone(),
            ..attached(a.encoding)
        },
    )?;
    write_report(report.as_ref(), a.report.as_deref())
}

/// The run to join: a run here by its id (or the only one), or, with `--zenoh`
/// endpoints, one over Zenoh (the first whose truth arrives, without `--run`).
fn run_of(run: Option<&str>, zenoh: &[String]) -> Result<String> {
    match (zenoh.is_empty(), run) {
        (true, _) => choose_run(run),
        (false, Some(r)) => Ok(r.to_string()),
        #[cfg(feature = "zenoh")]
        (false, None) => crate::zenoh_feed::find_run(zenoh),
        #[cfg(not(feature = "zenoh"))]
        (false, None) => anyhow::bail!("{}", crate::NO_ZENOH),
    }
}

/// How a recorder that joins a running system records: whatever it finds, until the run
/// ends.
fn attached(encoding: crate::node::Encoding) -> crate::node::Options {
    crate::node::Options {
        guidance: true,
        bridge: true,
        mavlink: true,
        commander: true,
        vehicle: None,
        load_cell: true,
        until: crate::node::Until::RunEnds,
        encoding,
        live_clients: 0,
        zenoh: Vec::new(),
        goals: false,
        requests: true,
    }
}

/// The running system `wanted`, or the only one.
fn choose_run(wanted: Option<&str>) -> Result<String> {
    let runs = runtime::runs_present();
    Ok(match wanted {
        Some(r) => {
            anyhow::ensure!(
                runs.iter().any(|x| x == r),
                "no running system '{r}' (running: {})",
                list(&runs)
            );
            r.to_string()
        }
        None => match runs.as_slice() {
            [] => anyhow::bail!("no running system found"),
            [one] => one.clone(),
            _ => anyhow::bail!(
                "several systems are running, choose one with --run: {}",
                list(&runs)
            ),
        },
    })
}

fn attach(a: &AttachArgs) -> Result<()> {
    let run = run_of(a.run.as_deref(), &a.zenoh)?;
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
    let sink = crate::sink::Sink::create(&output, false, &meta)?;
    crate::node::record(
        &run,
        crate::node::Outputs::new(Some(sink), None)?,
        crate::node::Options {
            zenoh: a.zenoh.clone(),
            ..attached(a.encoding)
        },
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

/// The `recorder` binary's `main`.
pub fn main() -> std::process::ExitCode {
    match std::env::args().nth(1).as_deref() {
        Some("attach") => {
            let a = AttachArgs::parse_from(std::env::args().skip(1));
            return runtime::main_with("recorder", || attach(&a));
        }
        Some("live") => {
            let a = LiveArgs::parse_from(std::env::args().skip(1));
            return runtime::main_with("recorder", || live(&a));
        }
        _ => {}
    }
    let args = Args::parse();
    runtime::main_with("recorder", || run(&args))
}
