//! `bridge --run ID [--export TOPICS] [--import TOPICS] [--listen EP]... [--connect EP]...`:
//! carries a running system's topics between its shared memory and Zenoh until the run
//! ends (or Ctrl-C), then prints what it carried as JSON. Started by the launcher (`--run-id
//! ID --scenario FILE --mode M`), it is the run's bridge service (`bridge::service`).

use clap::Parser;

/// Carries a run's topics between iceoryx2 and Zenoh.
#[derive(Parser)]
#[command(name = "bridge", about)]
struct Args {
    /// The run; needed when several are running.
    #[arg(long, conflicts_with = "run_id")]
    run: Option<String>,
    /// Topics from the run to Zenoh, comma-separated (`plant/truth,estimator/state`).
    #[arg(long, default_value = "")]
    export: String,
    /// Topics from Zenoh into the run.
    #[arg(long, default_value = "")]
    import: String,
    /// Zenoh endpoints to listen on (`tcp/127.0.0.1:7447`).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoints to connect to.
    #[arg(long)]
    connect: Vec<String>,
    /// The launcher's: the run's id (the bridge is then the run's service).
    #[arg(long, requires = "scenario")]
    run_id: Option<String>,
    /// The launcher's: the scenario file.
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
    /// The launcher's: the time mode.
    #[arg(long, value_parser = ["lockstep", "realtime"])]
    mode: Option<String>,
    /// The launcher's: every service's lockstep flag (the bridge always blocks).
    #[arg(long, hide = true)]
    lockstep_blocks: bool,
    /// The launcher's: offer the run to this service at the `--connect` endpoints.
    #[arg(long, requires = "run_id")]
    offer: Option<String>,
    /// The launcher's: READY once every exported topic has a subscriber on Zenoh.
    #[arg(long, requires = "run_id")]
    wait_for_subscribers: bool,
    /// Send TOPIC only once per PERIOD_NS of simulated time, `TOPIC=PERIOD_NS`.
    #[arg(long, value_name = "TOPIC=PERIOD_NS")]
    every: Vec<String>,
    /// The launcher's: where to write the report.
    #[arg(long, requires = "run_id")]
    report: Option<std::path::PathBuf>,
}

fn routes(a: &Args) -> anyhow::Result<bridge::Routes> {
    Ok(bridge::Routes {
        export: bridge::parse_topics(&a.export)?,
        import: bridge::parse_topics(&a.import)?,
        link: bridge::Link {
            listen: a.listen.clone(),
            connect: a.connect.clone(),
        },
        every: a
            .every
            .iter()
            .map(|e| {
                let (t, p) = e
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--every {e}: expected TOPIC=PERIOD_NS"))?;
                let topic = bridge::parse_topics(t)?
                    .pop()
                    .ok_or_else(|| anyhow::anyhow!("--every {e}: no topic"))?;
                let ns: u64 = p
                    .parse()
                    .map_err(|_| anyhow::anyhow!("--every {e}: '{p}' is no whole number of ns"))?;
                Ok((topic, ns))
            })
            .collect::<anyhow::Result<_>>()?,
        hold_until_matched: a.wait_for_subscribers,
    })
}

fn run(a: &Args) -> anyhow::Result<()> {
    if let (Some(run_id), Some(scenario)) = (&a.run_id, &a.scenario) {
        let args = runtime::ServiceArgs {
            run_id: run_id.clone(),
            scenario: scenario.clone(),
            mode: a.mode.clone(),
            successor: false,
            deadline_spin_us: None,
            lockstep_blocks: a.lockstep_blocks,
        };
        return bridge::service::serve(
            &args,
            &bridge::service::ServiceOptions {
                routes: routes(a)?,
                offer: a.offer.clone(),
                wait_for_subscribers: a.wait_for_subscribers,
                report: a.report.clone(),
            },
        );
    }
    let runs = runtime::runs_present();
    let run = match (&a.run, runs.as_slice()) {
        (Some(r), _) if runs.contains(r) => r.clone(),
        (Some(r), _) => anyhow::bail!("no running system '{r}' (running: {})", runs.join(", ")),
        (None, [one]) => one.clone(),
        (None, []) => anyhow::bail!("no running system found"),
        (None, _) => anyhow::bail!(
            "several systems are running, choose one with --run: {}",
            runs.join(", ")
        ),
    };
    let counts = bridge::run(&run, &routes(a)?, true)?;
    println!("{}", serde_json::to_string(&counts)?);
    Ok(())
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    runtime::main_with("bridge", || run(&a))
}
