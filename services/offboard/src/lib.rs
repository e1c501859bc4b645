//! `guidance --zenoh ENDPOINT... [--runs N]`: the guidance on another host than the flight
//! (a companion or ground computer). It listens on Zenoh and waits for a run's bridge to
//! offer it a run (`launcher start --remote guidance=ENDPOINT` on the vehicle's host): the
//! offer carries the run's id, mode and scenario, so both hosts fly the same bytes. For
//! each run it accepts it makes the run's topics in a shared-memory namespace of its own
//! (`remote-<pid>-<n>`: two hosts that share one machine's `/dev/shm` stay apart), carries
//! `estimator/state` in and `guidance/plan` and `health/guidance` out with a bridge on the
//! same Zenoh session, and runs the guidance service on them, unchanged. The run ends when
//! the run's bridge says so as it stops (a query this side answers), or when nothing has come from the run for
//! [`SILENCE_LIMIT`] (its host is gone); then the next offer is served.

use anyhow::{Context, Result, bail};
use bridge::{Bridge, Offer, Routes};
use ipc_types::{ServiceId, Topic};
use runtime::{Bus, ServiceArgs, StopFlag, WaitMode};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// `guidance --zenoh`.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "guidance --zenoh", about)]
pub struct RemoteArgs {
    /// Zenoh endpoints to listen on for runs (`tcp/0.0.0.0:7447`); repeatable.
    #[arg(long = "zenoh", required = true, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Serve this many runs, then exit (0: until Ctrl-C).
    #[arg(long, default_value_t = 0)]
    pub runs: u32,
    /// Run on this core only (every thread: the solver's, Zenoh's, the bridge's), as the
    /// launcher's layout keeps a local guidance off the 1 kHz chain's core.
    #[arg(long)]
    pub cpu: Option<usize>,
}

/// Pins the process (the calling thread, before it makes any other) to `cpu`.
fn pin(cpu: usize) -> Result<()> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it (checked
    // against its size); sched_setaffinity reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if cpu >= 8 * size_of::<libc::cpu_set_t>() {
            bail!("--cpu {cpu}: no such core");
        }
        libc::CPU_SET(cpu, &mut set);
        // pid 0: the calling thread.
        if libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set) != 0 {
            bail!("--cpu {cpu}: {}", std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// How long a run may send nothing before its host counts as gone.
pub const SILENCE_LIMIT: Duration = Duration::from_secs(30);

/// Serves runs until Ctrl-C (or `--runs` of them).
pub fn serve(a: &RemoteArgs) -> Result<()> {
    if let Some(cpu) = a.cpu {
        pin(cpu)?;
    }
    let outer = StopFlag::install()?;
    let session = bridge::Link {
        listen: a.listen.clone(),
        connect: Vec::new(),
    }
    .open()?;
    let offers = session
        .declare_queryable(bridge::offer_key("guidance"))
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the offer queryable: {e}"))?;
    tracing::info!("guidance: serving runs on {:?}", a.listen);
    let mut served = 0u32;
    while !outer.is_set() && (a.runs == 0 || served < a.runs) {
        let Some(query) = offers
            .recv_timeout(Duration::from_millis(200))
            .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?
        else {
            continue;
        };
        let offer: Result<Offer> = query
            .payload()
            .context("an offer without a payload")
            .and_then(|p| Ok(serde_json::from_slice(&p.to_bytes())?));
        let prepared = offer.and_then(|o| prepare(o, served));
        let run = match prepared {
            Ok(r) => r,
            Err(e) => {
                tracing::error!("guidance: offer refused: {e:#}");
                let _ = query.reply_err(format!("{e:#}")).wait();
                continue;
            }
        };
        let id = run.offer.run_id.clone();
        tracing::info!("guidance: serving run {id} (here {})", run.local);
        let outcome = serve_run(&session, query, &run);
        runtime::remove_run_resources(&run.local);
        let _ = std::fs::remove_file(&run.scenario);
        outcome.with_context(|| format!("serving run {id}"))?;
        served += 1;
        tracing::info!("guidance: run {id} over");
    }
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the zenoh session: {e}"))
}

/// A run accepted: its offer, its scenario file here, its shared-memory namespace here.
struct Accepted {
    offer: Offer,
    scenario: std::path::PathBuf,
    local: String,
}

/// Writes the offered scenario here and checks it, as the guidance will read it.
fn prepare(offer: Offer, served: u32) -> Result<Accepted> {
    ipc_types::validate_run_id(&offer.run_id).map_err(|e| anyhow::anyhow!(e))?;
    if !matches!(offer.mode.as_str(), "lockstep" | "realtime") {
        bail!("mode '{}' is neither lockstep nor realtime", offer.mode);
    }
    let dir = std::env::temp_dir().join(format!("flightstack-guidance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let scenario = dir.join(format!("{}.toml", offer.run_id));
    std::fs::write(&scenario, &offer.scenario)
        .with_context(|| format!("writing {}", scenario.display()))?;
    let sc = scenario::Scenario::load(&scenario).context("the offered scenario")?;
    if sc.guidance.is_none() {
        bail!("the offered scenario has no [guidance] table");
    }
    Ok(Accepted {
        offer,
        scenario,
        local: format!("remote-{}-{served}", std::process::id()),
    })
}

/// One run: its topics here, the bridge, the guidance; the offer answered once the bridge's
/// side is declared, so the guidance's READY reaches the run.
fn serve_run(session: &zenoh::Session, query: zenoh::query::Query, run: &Accepted) -> Result<()> {
    let mode = if run.offer.mode == "realtime" {
        scenario::TimeMode::Realtime
    } else {
        scenario::TimeMode::Lockstep
    };
    let bus = Bus::new(&run.local, "guidance-host", WaitMode::BlockTimed)?;
    bus.create_all_topics()?;
    let routes = Routes {
        export: vec![Topic::GuidancePlan, Topic::Health(ServiceId::Guidance)],
        import: vec![Topic::EstimatorState],
        link: bridge::Link::default(),
        every: Vec::new(),
        hold_until_matched: false,
    };
    let mut bridge = Bridge::new(
        &bus,
        &run.offer.run_id,
        &routes,
        runtime::delivery_for(mode),
    )?;
    bridge.attach(session.clone())?;
    let end = session
        .declare_queryable(bridge::end_key(&run.offer.run_id))
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to the run's end: {e}"))?;
    query
        .reply(bridge::offer_key("guidance"), "accepted")
        .wait()
        .map_err(|e| anyhow::anyhow!("answering the offer: {e}"))?;
    drop(query);
    let stop = StopFlag::install()?;
    let args = ServiceArgs {
        run_id: run.local.clone(),
        scenario: run.scenario.clone(),
        mode: Some(run.offer.mode.clone()),
        successor: false,
        deadline_spin_us: None,
        lockstep_blocks: true,
    };
    let guidance = {
        let stop = stop.clone();
        std::thread::Builder::new()
            .name("guidance".into())
            .spawn(move || guidance::node::run_until(&args, &stop, Some(WaitMode::BlockTimed)))
            .context("starting the guidance thread")?
    };
    let mut last_in = Instant::now();
    let mut imported = 0;
    while !guidance.is_finished() {
        bridge.step(Duration::from_millis(1))?;
        let now_in = bridge.counts().iter().map(|c| c.carried).sum::<u64>();
        if now_in != imported {
            imported = now_in;
            last_in = Instant::now();
        }
        if let Ok(Some(q)) = end.try_recv() {
            let _ = q.reply(bridge::end_key(&run.offer.run_id), "over").wait();
            stop.set();
        } else if last_in.elapsed() > SILENCE_LIMIT && !stop.is_set() {
            tracing::warn!(
                "guidance: nothing from run {} for {} s: its host is gone, the run ends here",
                run.offer.run_id,
                SILENCE_LIMIT.as_secs()
            );
            stop.set();
        }
    }
    let result = guidance
        .join()
        .map_err(|_| anyhow::anyhow!("the guidance thread panicked"))?;
    // Its last health (STOPPING) out to whoever still listens.
    bridge.close(false)?;
    result
}
