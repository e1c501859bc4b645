//! The end of a run: the processes stopped upstream first, their final health collected,
//! the summary built.

use super::flight::Flight;
use super::observer::Observer;
use super::setup::Run;
use super::watch::drain;
use crate::summary::{GuidanceFigures, ServiceFigures, Summary};
use anyhow::Result;
use ipc_types::{ServiceId, service_state};
use scenario::Scenario;
use std::collections::BTreeMap;
use std::time::Duration;

/// Stops every process and builds the summary (not yet judged).
pub fn finish(
    mut run: Run,
    flight: Flight,
    sc: &Scenario,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let (wall0, wall1) = flight.wall_ns;
    let wall_s = (wall1 - wall0) as f64 * 1e-9;
    // CPU time of each process over the flight, read before it is stopped and reaped.
    let cpu: BTreeMap<ServiceId, f64> = run
        .procs
        .iter()
        .filter_map(|p| Some((p.id, p.cpu_seconds()?)))
        .collect();
    let mut failures = flight.failures.clone();
    stop_all(&mut run, &mut failures, &mut *observer)?;

    let watch = &mut run.watch;
    watch.waypoints_left();
    let mut s = std::mem::take(&mut watch.s);
    s.reached_wayset = watch.end.reached;
    s.time_to_wayset_s = watch
        .end
        .entered_ns
        .filter(|_| watch.end.reached)
        .map(|t| t as f64 * 1e-9);
    s.sim_time_s = watch.last_t_ns as f64 * 1e-9;
    s.wall_time_s = wall_s;
    s.realtime_factor = if s.wall_time_s > 0.0 {
        s.sim_time_s / s.wall_time_s
    } else {
        0.0
    };
    s.truth_digest = format!("{:016x}", watch.digest.finish());
    // The rotor fields the vehicle has (a vehicle without tilts has no tilt figures).
    let tilts = sc.vehicle.rotor_limits().tilts_rad.is_some();
    s.max_tilt_rad = tilts.then_some(watch.max_tilt_rad);
    s.max_tilt_demand_rad = tilts.then_some(watch.max_tilt_demand_rad);
    s.estimation_rms = watch.estimation.figures(sc.estimator);
    s.step_response = watch.step.as_ref().map(|w| w.figures());
    if let Some(tr) = &watch.tracking {
        let (t, att) = tr.figures();
        s.tracking = Some(t);
        s.attitude_error_rms_rad = Some(att);
        s.saturated_ticks = Some(tr.saturated_ticks);
        s.battery_min_v = tr.battery_min_v;
    }
    s.realtime_settings = std::mem::take(&mut run.realtime_settings);
    s.faults = sc
        .faults
        .iter()
        .map(|f| format!("{} at {} s", f.name(), f.at_s()))
        .collect();
    s.fault_response = watch.sup.response();
    s.restarts = watch.sup.restarts;
    s.envelope = watch.sup.envelope.clone();
    s.events = std::mem::take(&mut watch.sup.list);
    s.events_unlisted = watch.sup.unlisted;
    if sc.guidance.is_some() {
        s.guidance_deadline_misses = Some(watch.guidance.deadline_misses);
    }
    observer.finish(&mut s, &watch.guidance.solve);
    if sc.guidance.is_some() {
        s.guidance = Some(guidance_figures(&mut watch.guidance));
    }
    if sc.mode == scenario::TimeMode::Realtime {
        let plant = run.last_health.get(&ServiceId::Plant);
        s.clock_slip_s = Some(plant.map_or(0.0, |h| h.extra as f64 * 1e-9));
    }
    for p in &mut run.procs {
        let id = p.id;
        let h = run.last_health.get(&id).copied().unwrap_or_default();
        let exit = match p.poll() {
            Some(st) if st.success() => "ok".to_string(),
            Some(st) if flight.gone.contains(&id) || flight.player.killed(id) => {
                format!("killed by the scenario's fault ({st})")
            }
            Some(st) => {
                // The recorder's end is the recording's: judged there, not a run failure.
                if id != ServiceId::Recorder {
                    failures.push(format!("process {} exited with {st}", id.name()));
                }
                st.to_string()
            }
            None => "running".into(),
        };
        let cpu_s = cpu.get(&id).copied().unwrap_or(0.0);
        s.services
            .insert(id.name().into(), figures(&h, cpu_s, wall_s, exit));
    }
    if let Some(path) = &run.recording {
        let h = run
            .last_health
            .get(&ServiceId::Recorder)
            .copied()
            .unwrap_or_default();
        let exited_ok = run
            .procs
            .iter_mut()
            .find(|p| p.id == ServiceId::Recorder)
            .and_then(|p| p.poll())
            .is_some_and(|st| st.success());
        s.recording = Some(path.display().to_string());
        s.recording_complete = Some(exited_ok && h.state == service_state::STOPPING);
        s.recording_gaps = Some(h.extra);
        s.recording_messages = Some(h.steps);
    }
    if let Some(b) = &run.bridge {
        s.bridge = std::fs::read(&b.report)
            .ok()
            .and_then(|bytes| serde_json::from_slice(&bytes).ok());
        if s.bridge.is_none() {
            failures.push(format!(
                "the bridge wrote no report ({}): it did not end cleanly",
                b.report.display()
            ));
        }
    }
    if let Some(report) = &run.mavlink {
        s.mavlink = std::fs::read(report)
            .ok()
            .and_then(|bytes| serde_json::from_slice(&bytes).ok());
        if s.mavlink.is_none() {
            failures.push(format!(
                "the MAVLink endpoint wrote no report ({}): it did not end cleanly",
                report.display()
            ));
        }
    }
    for (id, endpoint) in &run.remote {
        s.remote.insert(id.name().into(), endpoint.clone());
        // Its last health as it came over the link; its CPU is another host's.
        let h = run.last_health.get(id).copied().unwrap_or_default();
        let exit = format!("remote, on {endpoint}");
        s.services
            .insert(id.name().into(), figures(&h, 0.0, wall_s, exit));
    }
    if let Some((_, report)) = &run.live {
        // Written by the recorder as it ends; missing when it did not end cleanly.
        s.live = std::fs::read(report)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
    }
    drop(run);
    failures.sort();
    failures.dedup();
    s.run_failed = !failures.is_empty();
    s.failures = failures;
    Ok(s)
}

/// Stops upstream first; keeps draining so no publisher is held on a full queue. A flight
/// process that does not stop on SIGTERM is a failure of the run.
fn stop_all(run: &mut Run, failures: &mut Vec<String>, observer: &mut dyn Observer) -> Result<()> {
    for id in ServiceId::ALL {
        let Some(p) = run.procs.iter_mut().find(|p| p.id == id) else {
            continue;
        };
        // The run has ended: what still arrives is drained, not evaluated.
        let mut ignore = true;
        let (ports, watch, last_health) = (&run.ports, &mut run.watch, &mut run.last_health);
        let clean = p.stop(Duration::from_secs(3), || {
            let _ = drain(ports, watch, &mut ignore, last_health, &mut *observer);
        });
        if !clean && id != ServiceId::Recorder {
            failures.push(format!(
                "process {} did not stop on SIGTERM within 3 s and was killed",
                id.name()
            ));
        }
    }
    let mut ignore = true;
    drain(
        &run.ports,
        &mut run.watch,
        &mut ignore,
        &mut run.last_health,
        observer,
    )
}

/// A service's figures from its last health.
fn figures(h: &ipc_types::Health, cpu_s: f64, wall_s: f64, exit: String) -> ServiceFigures {
    ServiceFigures {
        steps: h.steps,
        mean_step_us: if h.steps > 0 {
            h.step_wall_ns_total as f64 / h.steps as f64 * 1e-3
        } else {
            0.0
        },
        max_step_us: h.step_wall_ns_max as f64 * 1e-3,
        rejected_inputs: h.rejected_inputs,
        deadline_misses: h.deadline_misses,
        limit_events: h.limit_events,
        cpu_s,
        cpu_share: cpu_s / wall_s.max(1e-9),
        exit,
    }
}

/// The upper median and the largest of a histogram of counts.
fn median_max(h: &std::collections::BTreeMap<u32, u64>) -> (u64, u64) {
    let n: u64 = h.values().sum();
    let mut seen = 0;
    let p50 = h
        .iter()
        .find(|&(_, &c)| {
            seen += c;
            seen > n / 2
        })
        .map_or(0, |(&k, _)| u64::from(k));
    (p50, h.keys().last().map_or(0, |&k| u64::from(k)))
}

fn guidance_figures(g: &mut super::watch::GuidanceWatch) -> GuidanceFigures {
    let (iterations_p50, iterations_max) = median_max(&g.iterations);
    let (qp_iterations_p50, qp_iterations_max) = median_max(&g.qp_iterations);
    let rti = g.prepare.len() > 0;
    GuidanceFigures {
        plans: g.plans,
        converged: g.converged,
        degraded: g.degraded,
        previous_shifted: g.previous_shifted,
        no_plan: g.no_plan,
        solve_ms: g.solve.percentiles_ms(),
        iterations_p50,
        iterations_max,
        qp_iterations_p50,
        qp_iterations_max,
        prepare_ms: rti.then(|| g.prepare.percentiles_ms()),
        step_ms: rti.then(|| g.step.percentiles_ms()),
        max_predicted_spin_radps: g.max_predicted_spin,
        max_intersample_spin_radps: g.max_intersample_spin,
        statuses: std::mem::take(&mut g.statuses),
    }
}
