//! `launcher`: runs scenarios of the flight stack.
//!
//! - `launcher start <scenario.toml> [--json]`: starts the run's processes, plays the
//!   mission, ends on the scenario's end condition, prints a summary; exit 0 when the
//!   scenario's expectations hold. `--from <file.mcap> [--set k=v]...` flies a recording's
//!   scenario again.
//! - `launcher check <scenario.toml>`: validates a scenario without running it.
//! - `launcher inspect <file.mcap> [--json]`: what a recording holds.
//! - `launcher compare <a.mcap> <b.mcap> [--json]`: how far two recorded flights are apart.
//! - `launcher diff <a.mcap> <b.mcap> [--topic T]... [--json]`: whether two recordings hold
//!   the same messages byte for byte, else the first difference.
//! - `launcher replay <file.mcap> --service <name>[,..] [--set k=v]...`: services fed a
//!   recording's inputs, their outputs compared with the recorded ones.
//! - `launcher report <file.mcap>... [--output DIR]`: seed 000's Figs. 2-3 and a table.
//! - `launcher timing <scenario.toml> [--duration S] [--load N] [--json]`: latency, jitter
//!   and deadline figures of a realtime run.
//! - `launcher fault-table [scenario.toml...] [--json]`: each fault scenario against its
//!   clean twin: detection, fallback, worst deviation, messages lost.
//! - `launcher sweep <campaign.toml> [--jobs N]`: a campaign of runs, their figures in a table.
//! - `launcher identify <file.mcap> [--json]`: a vehicle identified from an experiment's
//!   recording (a load-cell sweep), its `[model]` file and the seed's figures.

mod check;
mod compare;
mod diff;
mod dist;
mod export;
mod fault_table;
mod identify;
mod inspect;
mod judge;
mod layout;
mod plot;
mod probe;
mod procs;
mod recorded;
mod replay;
mod report;
mod report_quadx;
mod start;
mod summary;
mod supervise;
mod sweep;
mod timing;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Runs scenarios of flightstack, the quadrotor flight stack: starts a scenario's processes,
/// supervises them and ends the run with a summary; records, inspects, replays and times runs.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start a scenario: create the run's services, start every process, play the mission,
    /// end on the end condition and print the summary.
    Start(start::StartArgs),
    /// Validate a scenario file without running it.
    Check(check::CheckArgs),
    /// Show what a recording holds: duration, topics, counts, rates, gaps, the scenario.
    Inspect(inspect::InspectArgs),
    /// How far two recorded flights are apart, tick by tick (a faulted run against the
    /// clean one: the fault's worst deviation from the path).
    Compare(compare::CompareArgs),
    /// Whether two recordings hold the same messages, byte for byte (the wall-clock fields
    /// aside), else the first difference and each field's deviation: exit 0 identical, 1
    /// different.
    Diff(diff::DiffArgs),
    /// Replay services against a lockstep recording: their recorded inputs in, tick by tick,
    /// their outputs compared with the recorded ones (optionally with the scenario changed).
    Replay(replay::ReplayArgs),
    /// Export a recording as a ROS 2 bag (rosbag2, MCAP storage): its CDR channels, and the
    /// views in ROS 2's standard types (odometry, IMU, /tf, /clock, the plan as a path).
    Export(export::ExportArgs),
    /// Plot seed 000's Figs. 2 and 3 from recordings, runs overlaid, and a table of figures.
    Report(report::ReportArgs),
    /// Time the stack in realtime: latency per hop and end to end, tick error, late commands,
    /// guidance deadlines, iceoryx2 against a Unix socket; optionally under competing load.
    Timing(timing::TimingArgs),
    /// The fault table: each fault scenario (default: `scenarios/faults/*.toml`) run, then
    /// run again without its faults; time to detect, time to the fallback, worst deviation
    /// from the clean flight, messages lost.
    FaultTable(fault_table::FaultTableArgs),
    /// A campaign: a scenario flown over a grid and random draws of its keys, runs in
    /// parallel, their figures in one table (`runs.csv`) and a report; resumable; `--plan`
    /// for a scheduler, `--collect` to merge.
    Sweep(sweep::SweepArgs),
    /// Identify a vehicle from an experiment's recording (a load-cell sweep, a hover through a
    /// discharge, a flight for the rotor drag, a "+" quad's throttle map or square signal):
    /// each parameter with its 95 % interval, the seed's figures, and a `[model]` file to fly on.
    Identify(identify::IdentifyArgs),
    /// Write the ROS 2 message package of the wire types (`ros2/flightstack/`: msg files,
    /// package.xml, CMakeLists.txt) into DIR.
    Ros2Package {
        /// The package's directory (its `msg/` is replaced).
        #[arg(default_value = "ros2/flightstack")]
        dir: std::path::PathBuf,
    },
    /// Print the Python module of the wire types (`python/flightstack/wire.py`): ctypes
    /// structures generated from `ipc-types`, and the topic table.
    PythonTypes,
    /// Spin until killed (the competing load of `timing`).
    #[command(hide = true)]
    Busy,
    /// Try to get into a run from outside (the isolation test, as another user).
    #[command(hide = true)]
    Probe(probe::ProbeArgs),
}

/// Why a command could not do its work. `main` is the one place where an error becomes an
/// exit code and a line on stderr.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// The input is unusable (a scenario, a recording, an argument): exit 2.
    #[error("{0:#}")]
    BadInput(anyhow::Error),
    /// The run, or writing its output, failed: exit 3.
    #[error("{0:#}")]
    RunFailed(anyhow::Error),
}

impl Failure {
    /// Its exit code.
    pub const fn code(&self) -> u8 {
        match self {
            Self::BadInput(_) => exit::BAD_INPUT,
            Self::RunFailed(_) => exit::RUN_FAILED,
        }
    }

    /// Bad input, with a message.
    pub fn bad(e: impl std::fmt::Display) -> Self {
        Self::BadInput(anyhow::anyhow!("{e}"))
    }

    /// A failed run or output, with a message.
    pub fn failed(e: impl std::fmt::Display) -> Self {
        Self::RunFailed(anyhow::anyhow!("{e}"))
    }
}

/// What a command returns: its exit code when it did its work (0, or 1 for an expectation
/// that did not hold), or why it could not.
pub type Outcome = Result<u8, Failure>;

/// Exit codes of `launcher`.
pub mod exit {
    /// The run ended and every expectation held (or the file is valid).
    pub const OK: u8 = 0;
    /// The run ended but an expectation did not hold.
    pub const EXPECTATION_FAILED: u8 = 1;
    /// Bad input: the scenario file or the arguments.
    pub const BAD_INPUT: u8 = 2;
    /// The run failed: a process died, stalled or could not start.
    pub const RUN_FAILED: u8 = 3;
}

fn main() -> ExitCode {
    runtime::init_logging();
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Start(a) => start::start(&a),
        Command::Check(a) => check::check(&a),
        Command::Inspect(a) => inspect::inspect(&a),
        Command::Report(a) => report::report(&a),
        Command::Export(a) => export::export(&a),
        Command::Compare(a) => compare::compare(&a),
        Command::Diff(a) => diff::diff(&a),
        Command::Replay(a) => replay::replay(&a),
        Command::Timing(a) => timing::timing(&a),
        Command::FaultTable(a) => fault_table::fault_table(&a),
        Command::Sweep(a) => sweep::sweep(&a),
        Command::Identify(a) => identify::identify(&a),
        Command::Ros2Package { dir } => ros2_package(&dir),
        Command::PythonTypes => match recorder::pytypes::python_module() {
            Ok(m) => {
                print!("{m}");
                Ok(exit::OK)
            }
            Err(e) => Err(Failure::failed(e)),
        },
        Command::Busy => Ok(timing::busy()),
        Command::Probe(a) => Ok(probe::probe(&a)),
    };
    ExitCode::from(match outcome {
        Ok(code) => code,
        Err(f) => {
            eprintln!("launcher: {f}");
            f.code()
        }
    })
}

/// `launcher ros2-package DIR`: the package's files written, its `msg/` made anew.
fn ros2_package(dir: &std::path::Path) -> Outcome {
    let files = recorder::ros2pkg::files()
        .map_err(|e| Failure::RunFailed(anyhow::anyhow!("generating the package: {e}")))?;
    let write = || -> anyhow::Result<()> {
        let msg = dir.join("msg");
        if msg.exists() {
            std::fs::remove_dir_all(&msg)?;
        }
        std::fs::create_dir_all(&msg)?;
        for (path, text) in &files {
            std::fs::write(dir.join(path), text)?;
        }
        Ok(())
    };
    write().map_err(|e| Failure::RunFailed(anyhow::anyhow!("writing {}: {e}", dir.display())))?;
    println!("{}: {} files", dir.display(), files.len());
    Ok(exit::OK)
}
