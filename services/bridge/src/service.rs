//! The bridge as a service of a run: the launcher starts it with the run's routes (the
//! scenario's `[bridge]`, and what `--remote` adds), it reports `health/bridge` like every
//! service, plays the scenario's link faults on the simulated time it carries, offers the
//! run to a service on another host (`--offer guidance`), and writes what it did to a report
//! the launcher puts in the summary.
//!
//! Health: `steps` counts the messages carried, `rejected_inputs` the samples refused,
//! `deadline_misses` the messages lost while the link was cut, `extra` the reconnections;
//! `inputs_connected` / `inputs_expected` count the exported topics with a subscriber on
//! Zenoh when the run waits for them (`wait-for-subscribers`); `reason` is
//! [`health_reason::LINK_CUT`] during a cut and [`health_reason::LINK_RECONNECTING`] from the
//! session's reopening to the first message back.

pub use crate::report::{Cut, DelayMs, Report};
use crate::{Bridge, Link, Offer, Routes, TopicCount, offer_key};
use anyhow::{Context, Result, bail};
use ipc_types::{ServiceId, Topic, health_reason, service_state};
use runtime::{Bus, ServiceArgs, StopFlag, WaitMode};
use scenario::faults::FaultKind;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What the launcher tells the bridge beyond the run's arguments.
#[derive(Debug, Clone, Default)]
pub struct ServiceOptions {
    /// Topics, endpoints.
    pub routes: Routes,
    /// A service on another host to offer the run to (`guidance`), at the link's `connect`
    /// endpoints.
    pub offer: Option<String>,
    /// Report READY only once every exported topic has a subscriber on Zenoh.
    pub wait_for_subscribers: bool,
    /// The report's file.
    pub report: Option<PathBuf>,
}

/// Runs the bridge of a run until SIGTERM (the launcher stops it after the flight).
pub fn serve(args: &ServiceArgs, o: &ServiceOptions) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let bus = Bus::new(&args.run_id, ServiceId::Bridge.name(), WaitMode::BlockTimed)?;
    let mut health = bus.health(ServiceId::Bridge)?;
    let ros2_cfg = sc.bridge.as_ref().and_then(|b| b.ros2.clone());
    if ros2_cfg.is_none() {
        o.routes.check()?;
    }
    let mut bridge = Bridge::new(
        &bus,
        &args.run_id,
        &o.routes,
        runtime::delivery_for(sc.mode),
    )?;
    bridge.open()?;
    let mut ros2 = match &ros2_cfg {
        Some(cfg) => Some(crate::ros2::node::Ros2Node::open(
            &bus,
            &args.run_id,
            cfg,
            &sc,
        )?),
        None => None,
    };
    if let Some(service) = &o.offer {
        offer(&bridge, service, &o.routes.link, args, &sc, &stop)?;
    }
    let link_faults: Vec<_> = sc
        .faults
        .iter()
        .filter(|f| matches!(f.kind, FaultKind::LinkCut | FaultKind::LinkDelay { .. }))
        .cloned()
        .collect();
    // The clock of the link faults: the plant's, whatever the bridge carries.
    let truth = match link_faults.is_empty() {
        true => None,
        false => Some(bus.subscriber_unwoken::<ipc_types::Truth>(Topic::PlantTruth)?),
    };
    let exports = bridge.matched().1;
    let waits = o.wait_for_subscribers && exports > 0;
    // A ROS 2 side that waits: its /clock is one more input to be connected.
    let ros2_waits = ros2_cfg.as_ref().is_some_and(|r| r.wait_for_subscribers);
    health.counters().inputs_expected = if waits { exports } else { 0 } + u32::from(ros2_waits);
    health.set_state(service_state::READY)?;
    tracing::info!(
        "bridge: run {}, export {:?}, import {:?}, link {:?}",
        args.run_id,
        o.routes.export.iter().map(|t| t.path()).collect::<Vec<_>>(),
        o.routes.import.iter().map(|t| t.path()).collect::<Vec<_>>(),
        o.routes.link
    );
    let mut cuts: Vec<Cut> = Vec::new();
    let mut reopened: Option<Instant> = None;
    let mut last_report = Instant::now();
    let mut clock_ns = 0u64;
    let mut last_sent_ns = 0u64;
    let mut running = false;
    while !stop.is_set() {
        match (&mut ros2, bridge.carries_any()) {
            (Some(r), false) => {
                r.wait(Duration::from_millis(1))?;
            }
            _ => {
                bridge.step(Duration::from_millis(1))?;
            }
        }
        if let Some(r) = &mut ros2 {
            r.pump()?;
            clock_ns = clock_ns.max(r.clock_ns());
        }
        if let Some(t) = &truth {
            while let Some(m) = t.try_recv()? {
                clock_ns = clock_ns.max(m.header.sim_time_ns);
            }
        }
        let t = clock_ns.max(bridge.clock_ns());
        let s = t as f64 * 1e-9;
        let cut = link_faults
            .iter()
            .any(|f| f.kind == FaultKind::LinkCut && f.active(t));
        if cut && bridge.session().is_some() {
            bridge.cut()?;
            tracing::warn!("bridge: link cut at t = {s:.3} s");
            cuts.push(Cut {
                cut_at_s: s,
                ..Cut::default()
            });
            reopened = None;
            health.set_reason_at(health_reason::LINK_CUT, t)?;
        } else if !cut && bridge.session().is_none() {
            bridge.open()?;
            tracing::info!("bridge: link open again at t = {s:.3} s");
            if let Some(c) = cuts.last_mut() {
                c.reopened_at_s = Some(s);
            }
            reopened = Some(Instant::now());
            health.counters().extra += 1;
            health.set_reason_at(health_reason::LINK_RECONNECTING, t)?;
        }
        if let Some(w) = reopened {
            let back = match o.routes.import.is_empty() {
                false => bridge.imported_since_open() > 0,
                true => bridge.matched().0 > 0,
            };
            if back {
                if let Some(c) = cuts.last_mut() {
                    c.back_at_s = Some(s);
                    c.back_after_ms = Some(w.elapsed().as_secs_f64() * 1e3);
                }
                reopened = None;
                health.set_reason_at(health_reason::NONE, t)?;
            }
        }
        let delay = link_faults
            .iter()
            .find_map(|f| match f.kind {
                FaultKind::LinkDelay { delay } if f.active(t) => Some(delay),
                _ => None,
            })
            .unwrap_or_default();
        bridge.set_delay(delay);
        // Every 100 ms of simulated time (the supervisor's heartbeat clock) or of wall time
        // (simulated time stands still before the start, and when the plant stalls).
        if t >= last_sent_ns + HEALTH_PERIOD_NS || last_report.elapsed() >= HEALTH_PERIOD {
            last_sent_ns = t;
            let c = health.counters();
            c.header.sim_time_ns = t;
            count_into(c, &bridge.counts());
            if waits || ros2_waits {
                c.inputs_connected = if waits { bridge.matched().0 } else { 0 }
                    + u32::from(ros2.as_ref().is_some_and(|r| r.clock_matched()));
            }
            if !running && t > 0 {
                running = true;
                health.set_state_at(service_state::RUNNING, t)?;
            }
            health.send()?;
            last_report = Instant::now();
        }
    }
    let delays: Vec<(u64, u64)> = bridge.plan_delays().to_vec();
    let ros2 = ros2.map(crate::ros2::node::Ros2Node::close).transpose()?;
    let topics = bridge.close(o.offer.is_some())?;
    count_into(health.counters(), &topics);
    health.finish()?;
    let report = Report {
        listen: o.routes.link.listen.clone(),
        connect: o.routes.link.connect.clone(),
        offered: o.offer.clone(),
        topics,
        cuts,
        plan_delay_ms: DelayMs::of(delays.iter().map(|d| d.0).collect()),
        plan_link_ms: DelayMs::of(delays.iter().map(|d| d.0.saturating_sub(d.1)).collect()),
        ros2,
    };
    if let Some(path) = &o.report {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// The bridge's health counters from its topics' counts: `steps` what it carried,
/// `rejected_inputs` what it refused, `deadline_misses` what was lost while the link was cut.
fn count_into(c: &mut ipc_types::Health, topics: &[TopicCount]) {
    c.steps = topics.iter().map(|c| c.carried).sum();
    c.rejected_inputs = topics.iter().map(|c| c.refused).sum();
    c.deadline_misses = topics.iter().map(|c| c.lost_while_cut).sum();
}

/// How often the bridge reports its health, in simulated time.
const HEALTH_PERIOD_NS: u64 = 100_000_000;
/// And in wall time.
const HEALTH_PERIOD: Duration = Duration::from_millis(100);

/// How long an offer waits for the remote service to answer.
const OFFER_LIMIT: Duration = Duration::from_secs(20);

/// Offers the run to `service` on another host until it accepts (or refuses, or
/// [`OFFER_LIMIT`] passes).
fn offer(
    bridge: &Bridge,
    service: &str,
    link: &Link,
    args: &ServiceArgs,
    sc: &scenario::Scenario,
    stop: &StopFlag,
) -> Result<()> {
    let session = bridge.session().context("the link is not open")?;
    let payload = serde_json::to_vec(&Offer {
        run_id: args.run_id.clone(),
        mode: sc.mode.name().into(),
        scenario: scenario::resolved_text(&args.scenario)?,
    })?;
    let t0 = Instant::now();
    loop {
        let replies = session
            .get(offer_key(service))
            .payload(payload.clone())
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(|e| anyhow::anyhow!("offering the run to {service}: {e}"))?;
        // The first answer decides (one guidance answers an offer).
        if let Ok(reply) = replies.recv() {
            match reply.into_result() {
                Ok(_) => {
                    tracing::info!("bridge: {service} at {:?} serves the run", link.connect);
                    return Ok(());
                }
                Err(e) => bail!(
                    "the {service} at {:?} refused the run: {}",
                    link.connect,
                    e.payload()
                        .try_to_string()
                        .unwrap_or_else(|_| "(unreadable)".into())
                ),
            }
        }
        if stop.is_set() {
            bail!("interrupted while offering the run to {service}");
        }
        if t0.elapsed() > OFFER_LIMIT {
            bail!(
                "no {service} answered at {:?} within {} s: is `{service} --zenoh <endpoint>` running there?",
                link.connect,
                OFFER_LIMIT.as_secs()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_percentiles_of_a_hand_worked_list() {
        let d = DelayMs::of((1..=100).map(|k| k * 1_000_000).collect()).expect("some");
        assert_eq!(d.n, 100);
        // Index round(99 q): 50 (51 ms) for q = 0.5, 98 (99 ms) for 0.99.
        assert_eq!(d.p50, 51.0);
        assert_eq!(d.p99, 99.0);
        assert_eq!(d.max, 100.0);
        assert_eq!(DelayMs::of(Vec::new()), None);
    }
}
