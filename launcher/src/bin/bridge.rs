//! `bridge --run ID [--export TOPICS] [--import TOPICS] [--listen EP]... [--connect EP]...`:
//! carries a running system's topics between its shared memory and Zenoh until the run
//! ends (or Ctrl-C), then prints what it carried as JSON.

use clap::Parser;

/// Carries a run's topics between iceoryx2 and Zenoh.
#[derive(Parser)]
#[command(name = "bridge", about)]
struct Args {
    /// The run; needed when several are running.
    #[arg(long)]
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
}

fn run(a: &Args) -> anyhow::Result<()> {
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
    let routes = bridge::Routes {
        export: bridge::parse_topics(&a.export)?,
        import: bridge::parse_topics(&a.import)?,
        link: bridge::Link {
            listen: a.listen.clone(),
            connect: a.connect.clone(),
        },
    };
    let counts = bridge::run(&run, &routes, true)?;
    println!("{}", serde_json::to_string(&counts)?);
    Ok(())
}

fn main() -> std::process::ExitCode {
    let a = Args::parse();
    runtime::main_with("bridge", || run(&a))
}
