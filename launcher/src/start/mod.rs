//! `launcher start`: one run of a scenario, end to end, in four parts.
//!
//! 1. [`setup`]: validate the scenario (a bad file is refused before anything starts),
//!    create every topic of the run in its own namespace from the table of
//!    `ipc_types::visit_topics`, start the processes downstream first and wait until each
//!    is READY, publish the mission, start the plant, apply the realtime settings.
//! 2. [`flight`]: the [`flight::Flight`] supervises until the end condition (inside the
//!    wayset for the hold time, or the time limit): it plays the faults, reaps, restarts,
//!    resumes lockstep breakpoints, watches heartbeats and stalls. [`watch`] reads the
//!    flight's topics.
//! 3. [`finish`]: stop the processes upstream first, collect their final health, build the
//!    summary.
//! 4. [`crate::judge::judge`]: the expectations against the summary; exit 0 only when they
//!    hold.
//!
//! Other commands plug in: `fault-table` calls [`execute`], `timing` calls it with an
//! [`Observer`] of its own.

mod args;
mod commander;
mod finish;
mod flight;
mod observer;
mod setup;
mod step;
mod tracking;
mod watch;

use crate::summary::Summary;
use crate::{Failure, exit};
use anyhow::Result;
use scenario::Scenario;
use std::path::PathBuf;

pub use args::{ModeArg, StartArgs};
pub use observer::{NoObserver, Observer};

/// Runs the scenario; its exit code.
pub fn start(args: &StartArgs) -> crate::Outcome {
    let summary = execute(args, &mut NoObserver)?;
    // A person reads the summary; with --json a script reads the last line.
    summary.print_human();
    if args.json {
        match serde_json::to_string(&summary) {
            Ok(j) => println!("{j}"),
            Err(e) => eprintln!("launcher: cannot write the JSON summary: {e}"),
        }
    }
    Ok(exit_code(&summary))
}

/// The scenario file `file` (its `extends` resolved) changed by `sets`, written next to the
/// run's recording (`<dir>/<stem>-set-<pid>.toml`): the services read it, and the recording
/// holds what was flown.
fn with_sets(
    file: &std::path::Path,
    sets: &[String],
    dir: &std::path::Path,
) -> Result<PathBuf, Failure> {
    let text = scenario::resolved_text(file)
        .map_err(|e| Failure::bad(format!("invalid scenario: {e}")))?;
    let text = scenario::set::apply_to_text(&text, sets).map_err(Failure::bad)?;
    // Refused before it is written: the error names the file the user gave.
    Scenario::parse(file, &text).map_err(|e| {
        Failure::bad(format!(
            "invalid scenario (changed by --set {}): {e}",
            sets.join(" --set ")
        ))
    })?;
    write_beside(dir, file, "scenario", "set", &text)
}

/// Writes a changed scenario `text` into the run's output directory `dir`, as
/// `<stem of from>-<tag>-<pid>.toml`; its path.
fn write_beside(
    dir: &std::path::Path,
    from: &std::path::Path,
    default_stem: &str,
    tag: &str,
    text: &str,
) -> Result<PathBuf, Failure> {
    let stem = from
        .file_stem()
        .map_or(default_stem.into(), |s| s.to_string_lossy());
    std::fs::create_dir_all(dir).map_err(|e| Failure::bad(format!("{}: {e}", dir.display())))?;
    let path = dir.join(format!("{stem}-{tag}-{}.toml", std::process::id()));
    std::fs::write(&path, text).map_err(|e| Failure::failed(format!("{}: {e}", path.display())))?;
    Ok(path)
}

/// The scenario stored in recording `rec`, changed by `sets`, written next to the run's
/// recording (`<dir>/<stem>-from-<pid>.toml`), and the mode it was recorded in.
fn from_recording(
    rec: &std::path::Path,
    sets: &[String],
    dir: &std::path::Path,
) -> Result<(PathBuf, Option<scenario::TimeMode>), Failure> {
    let bytes = std::fs::read(rec)
        .map_err(|e| Failure::bad(format!("--from {}: cannot read: {e}", rec.display())))?;
    let (text, mode) = crate::replay::recorded_scenario(rec, &bytes).map_err(Failure::bad)?;
    let text = scenario::set::apply_to_text(&text, sets).map_err(Failure::bad)?;
    let path = write_beside(dir, rec, "recording", "from", &text)?;
    let mode = match mode.as_deref() {
        Some("realtime") => Some(scenario::TimeMode::Realtime),
        Some("lockstep") => Some(scenario::TimeMode::Lockstep),
        _ => None,
    };
    Ok((path, mode))
}

/// The exit code of a finished run.
pub fn exit_code(summary: &Summary) -> u8 {
    if summary.run_failed {
        exit::RUN_FAILED
    } else if summary.expectations_met {
        exit::OK
    } else {
        exit::EXPECTATION_FAILED
    }
}

/// `--live ADDR`: an address (`host:port`) this machine can listen on now.
fn check_live_addr(addr: &str) -> Result<(), Failure> {
    use std::net::ToSocketAddrs;
    let resolved = addr
        .to_socket_addrs()
        .map_err(|e| {
            Failure::bad(format!(
                "--live {addr}: not an address to listen on (host:port): {e}"
            ))
        })?
        .next()
        .ok_or_else(|| Failure::bad(format!("--live {addr}: resolves to no address")))?;
    // Taken now is taken for the recorder too; free now may still be taken by then (the
    // recorder then fails, and the run with it).
    std::net::TcpListener::bind(resolved)
        .map(drop)
        .map_err(|e| Failure::bad(format!("--live {addr}: cannot listen there: {e}")))
}

/// Loads the scenario, runs it and cleans up: the summary, or why no run could be made.
pub fn execute(args: &StartArgs, observer: &mut dyn Observer) -> Result<Summary, Failure> {
    if let Some(addr) = &args.live {
        check_live_addr(addr)?;
    }
    let (path, recorded_mode) = match (&args.scenario, &args.from) {
        (_, Some(rec)) => from_recording(rec, &args.set, &args.output_dir)?,
        (Some(p), None) if args.set.is_empty() => (p.clone(), None),
        (Some(p), None) => (with_sets(p, &args.set, &args.output_dir)?, None),
        (None, None) => return Err(Failure::bad("a scenario file or --from a recording")),
    };
    let mut scenario = Scenario::load(&path).map_err(|e| {
        let changed = if args.set.is_empty() {
            String::new()
        } else {
            format!(" (changed by --set {})", args.set.join(" --set "))
        };
        Failure::bad(format!("invalid scenario{changed}: {e}"))
    })?;
    if let Some(m) = recorded_mode {
        scenario.mode = m;
    }
    if let Some(m) = args.mode {
        scenario.mode = m.into();
    }
    if let Some(addr) = args.mavlink {
        let mut m = scenario.mavlink.take().unwrap_or_default();
        m.gcs = vec![addr];
        scenario.mavlink = Some(m);
        // A ground station given on the command line may command the run.
        let accept = &mut scenario.commander.accept;
        if !accept.contains(&scenario::commander::CommandSource::Mavlink) {
            accept.push(scenario::commander::CommandSource::Mavlink);
        }
    }
    // A re-flight of a commanded session: its recorded targets at their ticks, without the
    // ground station (no endpoint unless --mavlink asks for one, no source accepted).
    let replayed = match &args.from {
        Some(rec) => crate::recorded::commanded(rec).map_err(Failure::bad)?,
        None => crate::recorded::Commanded::default(),
    };
    if !replayed.is_empty() {
        let from = args
            .from
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        for (n, topic) in [
            (replayed.targets.len(), ipc_types::Topic::CommanderTarget),
            (replayed.gains.len(), ipc_types::Topic::CommanderParam),
        ] {
            if n > topic.subscriber_buffer() {
                return Err(Failure::bad(format!(
                    "--from {from}: {n} messages of {}, more than a re-flight sends before its start ({})",
                    topic.path(),
                    topic.subscriber_buffer()
                )));
            }
        }
        if args.mavlink.is_none() {
            scenario.mavlink = None;
        }
        scenario.commander.accept.clear();
    }
    let remote = remote_services(&args.remote, &scenario)?;
    if sc_needs_bridge(&scenario) && scenario.bridge.is_none() && remote.is_empty() {
        return Err(Failure::bad(format!(
            "invalid scenario: {}: a link fault acts on the run's bridge, and this run has none: add a [bridge] table or --remote",
            scenario.file.display()
        )));
    }
    if scenario.bridge.is_some() || !remote.is_empty() {
        let bins = crate::procs::bin_dir(args.bin_dir.as_deref()).map_err(Failure::RunFailed)?;
        if !bins.join(ipc_types::ServiceId::Bridge.name()).exists() {
            return Err(Failure::bad(format!(
                "{}: the run needs the bridge (a [bridge] table or --remote), and {} has none: \
                 this stack was built without its `zenoh` feature (build or install it with \
                 the default features)",
                scenario.file.display(),
                bins.display()
            )));
        }
    }
    let run_id = match &args.run_id {
        Some(id) => id.clone(),
        None => {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis() % 100_000_000)
                .unwrap_or(0);
            format!("{}-{}-{t}", scenario.name, std::process::id())
        }
    };
    ipc_types::validate_run_id(&run_id).map_err(|e| Failure::bad(format!("--run-id: {e}")))?;
    // A run whose launcher was killed leaves its shared memory behind: remove it now.
    for (id, n) in runtime::clean_dead_runs(&run_id) {
        eprintln!("launcher: removed {n} stale files of dead run {id}");
    }
    let result = run(args, &scenario, &run_id, &remote, replayed, observer);
    // Every port and process of the run is gone by now, except observers that joined it (an
    // attached recorder closes its file once the plant is gone): let them leave first, then
    // remove what the run left in shared memory.
    let t0 = std::time::Instant::now();
    while runtime::nodes_alive(&run_id) > 0 && t0.elapsed() < std::time::Duration::from_secs(3) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    runtime::remove_run_resources(&run_id);
    result.map_err(|e| Failure::RunFailed(e.context(format!("run {run_id} failed"))))
}

/// Whether the scenario has faults of the bridge's link.
pub(crate) fn sc_needs_bridge(sc: &Scenario) -> bool {
    sc.faults.iter().any(|f| {
        matches!(
            f.kind,
            scenario::faults::FaultKind::LinkCut | scenario::faults::FaultKind::LinkDelay { .. }
        )
    })
}

/// `--remote SERVICE=ENDPOINT`: the services run on other hosts.
fn remote_services(
    list: &[String],
    sc: &Scenario,
) -> Result<Vec<(ipc_types::ServiceId, String)>, Failure> {
    let mut out = Vec::new();
    for item in list {
        let Some((name, endpoint)) = item.split_once('=') else {
            return Err(Failure::bad(format!(
                "--remote {item}: expected SERVICE=ENDPOINT (guidance=tcp/10.0.0.2:7447)"
            )));
        };
        if name != "guidance" {
            return Err(Failure::bad(format!(
                "--remote {item}: only the guidance runs on another host ('{name}' runs here)"
            )));
        }
        if sc.guidance.is_none() {
            return Err(Failure::bad(format!(
                "--remote {item}: the scenario has no [guidance] table"
            )));
        }
        if !scenario::validate::is_zenoh_endpoint(endpoint) {
            return Err(Failure::bad(format!(
                "--remote {item}: '{endpoint}' is not a Zenoh endpoint (<protocol>/<address>, tcp/10.0.0.2:7447)"
            )));
        }
        if sc.restart.contains_key(&ipc_types::ServiceId::Guidance)
            || sc.faults.iter().any(|f| {
                matches!(
                    f.kind,
                    scenario::faults::FaultKind::Kill {
                        service: ipc_types::ServiceId::Guidance,
                        ..
                    } | scenario::faults::FaultKind::Stall {
                        service: ipc_types::ServiceId::Guidance,
                        ..
                    }
                )
            })
        {
            return Err(Failure::bad(format!(
                "--remote {item}: the scenario kills, stalls or restarts the guidance, and the launcher has no hand on a process of another host"
            )));
        }
        out.push((ipc_types::ServiceId::Guidance, endpoint.to_string()));
    }
    Ok(out)
}

/// One run: set up, fly, stop, judge.
fn run(
    args: &StartArgs,
    sc: &Scenario,
    run_id: &str,
    remote: &[(ipc_types::ServiceId, String)],
    replayed: crate::recorded::Commanded,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let mut run = setup::Run::start(args, sc, run_id, remote, replayed, &mut *observer)?;
    let mut flight = flight::Flight::new(sc, args.stall_timeout_s);
    flight.fly(&mut run, &mut *observer)?;
    let mut s = finish::finish(run, flight, sc, &mut *observer)?;
    let expectations = crate::judge::judge(&sc.expect, &s);
    s.expectations_met = expectations.is_empty() && s.failures.is_empty();
    s.failures.extend(expectations);
    Ok(s)
}
