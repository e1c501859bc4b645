//! `launcher start`'s command line.

use std::path::PathBuf;

/// Arguments of `launcher start`.
#[derive(clap::Args)]
pub struct StartArgs {
    /// The scenario file (or `--from` a recording).
    #[arg(required_unless_present = "from", conflicts_with = "from")]
    pub scenario: Option<PathBuf>,
    /// Fly the scenario stored in this recording again (its recorded mode unless `--mode`
    /// says otherwise); `launcher compare` or `launcher diff` then say what changed.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Change the scenario (the file's, or the recording's with `--from`) first: `KEY=VALUE`,
    /// the key a path (`wayset.center-position-m`, `faults[0].at-s`), the value in TOML;
    /// validated as a scenario file; repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Print the summary as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Run id (the run's namespace); default: `<scenario>-<pid>-<time>`.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Directory of the service binaries; default: the launcher's own.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Do not record the run.
    #[arg(long)]
    pub no_record: bool,
    /// Serve the run live to Foxglove (its WebSocket protocol) on ADDR, default
    /// 127.0.0.1:8765: every topic, as the recording has it. The recorder serves it; what each
    /// client was sent and dropped is in the summary and in `<output-dir>/<run-id>.live.json`.
    #[arg(long, num_args = 0..=1, default_missing_value = recorder::live::DEFAULT_ADDR, value_name = "ADDR")]
    pub live: Option<String>,
    /// With `--live`: start simulated time only once this many clients are connected and
    /// subscribed (a lockstep run is otherwise over before a viewer connects).
    #[arg(long, default_value_t = 0, requires = "live", value_name = "N")]
    pub live_clients: u32,
    /// Run a service on another host instead of here, `SERVICE=ENDPOINT`: the run's bridge
    /// connects to ENDPOINT, where `guidance --zenoh ENDPOINT` serves runs, offers it the run
    /// (its id, mode and scenario), and carries `estimator/state` there and `guidance/plan`
    /// and `health/guidance` back. Only `guidance` runs offboard.
    #[arg(long = "remote", value_name = "SERVICE=ENDPOINT")]
    pub remote: Vec<String>,
    /// Run a MAVLink endpoint (the `mavlink` service) sending telemetry to the ground
    /// station at ADDR (UDP, `127.0.0.1:14550`), as the scenario's `[mavlink]` says or its
    /// defaults: ADDR takes the place of its `gcs`.
    #[arg(long, value_name = "ADDR")]
    pub mavlink: Option<std::net::SocketAddr>,
    /// Directory of the recording, `<dir>/<run-id>.mcap`.
    #[arg(long, default_value = "logs")]
    pub output_dir: PathBuf,
    /// How the recording encodes the messages: `cdr`, each message's shared-memory bytes
    /// (ROS 2 message definitions), or `json` for readers without CDR.
    #[arg(long, value_enum, default_value_t)]
    pub encoding: recorder::node::Encoding,
    /// Override the scenario's time mode.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Lockstep: fly every process of the run on core N alone, the waits blocking (the
    /// default layout takes two cores); `launcher sweep --jobs 2` or more gives each run a core
    /// so.
    #[arg(long, value_name = "N")]
    pub one_core: Option<usize>,
    /// Wall seconds without any progress of the plant after which the run is declared stalled.
    #[arg(long, default_value_t = 10.0)]
    pub stall_timeout_s: f64,
}

/// `--mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Deterministic, as fast as the processes go.
    Lockstep,
    /// On the wall clock.
    Realtime,
}

impl From<ModeArg> for scenario::TimeMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Lockstep => Self::Lockstep,
            ModeArg::Realtime => Self::Realtime,
        }
    }
}
