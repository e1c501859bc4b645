//! `launcher probe --run-id ID` (hidden): tries to get into a run from the outside, as the
//! isolation test runs it under another user. It tries to create an iceoryx2 node in the
//! run's namespace, to subscribe to `plant/truth`, to publish on `controller/wrench`, and to
//! open each of the run's files for reading and writing. It prints what happened as one
//! JSON line and exits 0 when everything was refused, 1 when anything got through.

use ipc_types::{Topic, Truth, Wrench};
use runtime::{Bus, Delivery};

/// Arguments of `launcher probe`.
#[derive(clap::Args)]
pub struct ProbeArgs {
    /// The run to probe.
    #[arg(long)]
    pub run_id: String,
}

/// Runs the probe; returns the exit code.
pub fn probe(args: &ProbeArgs) -> u8 {
    let outcome = |r: runtime::Result<()>| match r {
        Ok(()) => "opened".to_string(),
        Err(e) => format!("refused: {:#}", anyhow::Error::from(e)),
    };
    let (node, subscribe, publish) = match Bus::new(&args.run_id, "probe", runtime::WaitMode::Poll)
    {
        Err(e) => {
            let why = format!("refused: {:#}", anyhow::Error::from(e));
            (why.clone(), why.clone(), why)
        }
        Ok(bus) => (
            "opened".to_string(),
            outcome(bus.subscriber::<Truth>(Topic::PlantTruth).map(|_| ())),
            outcome(
                bus.publisher::<Wrench>(Topic::ControllerWrench, Delivery::BestEffort)
                    .map(|_| ()),
            ),
        ),
    };
    let files = runtime::run_resources(&args.run_id);
    let opened = files
        .iter()
        .filter(|f| {
            std::fs::OpenOptions::new()
                .read(true)
                .write(!f.is_dir())
                .open(f)
                .is_ok()
        })
        .count();
    // SAFETY: getuid has no preconditions.
    let uid = unsafe { libc::getuid() };
    let report = serde_json::json!({
        "uid": uid,
        "node": node,
        "subscribe": subscribe,
        "publish": publish,
        "files": files.len(),
        "files_opened": opened,
    });
    println!("{report}");
    let got_in = node == "opened" || subscribe == "opened" || publish == "opened" || opened > 0;
    u8::from(got_in)
}
