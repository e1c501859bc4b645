//! What every service process shares: the command line the launcher gives it, logging, and
//! the entry that prints the error chain.

use crate::WaitMode;
use crate::error::{Error, Result};
use std::fmt::Debug;

/// The command line every service takes from the launcher.
#[derive(Debug, Clone, clap::Parser)]
pub struct ServiceArgs {
    /// The run's id: its namespace on the bus.
    #[arg(long)]
    pub run_id: String,
    /// The scenario file; the service reads its own table of it.
    #[arg(long)]
    pub scenario: std::path::PathBuf,
    /// The run's time mode, overriding the scenario's (`lockstep` or `realtime`): the
    /// launcher always passes the mode it runs in.
    #[arg(long, value_parser = ["lockstep", "realtime"])]
    pub mode: Option<String>,
    /// A restart: the flight is under way (the launcher passes it to a successor).
    #[arg(long)]
    pub successor: bool,
    /// The plant's deadline spin (us) where the scenario sets none: the launcher's default
    /// realtime layout passes it.
    #[arg(long)]
    pub deadline_spin_us: Option<u64>,
    /// Lockstep waits that block (each timeout kept by the process's `Waker`) instead of
    /// polling: the launcher passes it with the lockstep layout, where the chain shares one
    /// core under SCHED_FIFO and a poller would starve the process it waits for.
    #[arg(long)]
    pub lockstep_blocks: bool,
}

impl ServiceArgs {
    /// Parses the process's command line (exits with usage on error).
    pub fn from_env() -> Self {
        <Self as clap::Parser>::parse()
    }

    /// Loads and validates the scenario, with the mode of the command line.
    pub fn load_scenario(&self) -> Result<scenario::Scenario> {
        let mut s = scenario::Scenario::load(&self.scenario)?;
        match self.mode.as_deref() {
            Some("realtime") => s.mode = scenario::TimeMode::Realtime,
            Some("lockstep") => s.mode = scenario::TimeMode::Lockstep,
            _ => {}
        }
        if let Some(us) = self.deadline_spin_us
            && s.plant.deadline_spin_us == 0
        {
            if us >= 1000 {
                return Err(Error::Invalid(format!(
                    "--deadline-spin-us must be below the 1000 us tick, got {us}"
                )));
            }
            s.plant.deadline_spin_us = us;
        }
        Ok(s)
    }

    /// How this process waits in the run's time mode `mode`: [`WaitMode::Block`] in
    /// realtime; in lockstep [`WaitMode::BlockTimed`] when the launcher says so
    /// (`--lockstep-blocks`), else [`WaitMode::Poll`].
    pub fn waits(&self, mode: scenario::TimeMode) -> WaitMode {
        match (mode, self.lockstep_blocks) {
            (scenario::TimeMode::Lockstep, true) => WaitMode::BlockTimed,
            (m, _) => m.into(),
        }
    }
}

/// Logs to stderr through `tracing`, filtered by `RUST_LOG` (default `info`), and keeps
/// iceoryx2's own log at warnings.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
}

/// Runs a service's `run`, printing the error chain and exiting non-zero on failure.
pub fn main_with<E: std::fmt::Display>(
    name: &str,
    run: impl FnOnce() -> std::result::Result<(), E>,
) -> std::process::ExitCode {
    init_logging();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{name}: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
