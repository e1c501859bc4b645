//! The summary of a run: what a person reads, and the JSON a script reads.

use serde::Serialize;
use std::collections::BTreeMap;

/// Per-service figures from its final `health/<service>`.
#[derive(Debug, Clone, Serialize, Default)]
pub struct ServiceFigures {
    /// Steps (outputs) computed.
    pub steps: u64,
    /// Mean wall time of one step, input to published output (us).
    pub mean_step_us: f64,
    /// Largest wall time of one step (us).
    pub max_step_us: f64,
    /// Inputs rejected.
    pub rejected_inputs: u64,
    /// Deadlines missed.
    pub deadline_misses: u64,
    /// Steps on which a limit was active.
    pub limit_events: u64,
    /// CPU time the process used until the end of the flight (s).
    pub cpu_s: f64,
    /// That CPU time over the flight's wall time: the share of one core it took.
    pub cpu_share: f64,
    /// Exit status of the process.
    pub exit: String,
}

/// The `q` quantile of a sorted sample by nearest rank; zero when empty (the exact reference
/// the histograms of [`crate::dist::Dist`] are tested against).
#[cfg(test)]
fn nearest_rank(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// p50, p90, p99 and max of a sample.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// p50, p90, p99, p99.9 and max of a sample, for timing figures.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Percentiles5 {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    #[serde(rename = "p99.9")]
    pub p99_9: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles5 {
    /// Of an unsorted sample (nearest rank); zeros when empty.
    #[cfg(test)]
    pub fn of(sample: &[f64]) -> Self {
        let mut v = sample.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q| nearest_rank(&v, q);
        Self {
            p50: at(0.5),
            p90: at(0.9),
            p99: at(0.99),
            p99_9: at(0.999),
            max: at(1.0),
        }
    }
}

/// The timing of a realtime run (`launcher timing`), from the message headers.
#[derive(Debug, Clone, Serialize, Default)]
pub struct TimingFigures {
    /// Competing busy processes.
    pub load: usize,
    /// The sensor message that starts the chain: `plant/imu` (filter) or `plant/truth`.
    pub trigger: String,
    /// Ticks whose chain (sensor, estimate, wrench, actuators) completed.
    pub samples: u64,
    /// Ticks whose chain did not complete (a stage skipped or coalesced).
    pub incomplete_chains: u64,
    /// From the sensor sample's publish to the actuator command's publish into the plant's
    /// queue (us).
    pub e2e_latency_us: Percentiles5,
    /// Sensor sample to estimate (transport, wakeup, estimator step) (us).
    pub hop_plant_estimator_us: Percentiles5,
    /// Estimate to wrench (us).
    pub hop_estimator_controller_us: Percentiles5,
    /// Wrench to actuator command (us).
    pub hop_controller_mixer_us: Percentiles5,
    /// Lateness of each tick's truth publish against the plant's absolute 1 kHz schedule (us).
    pub tick_error_us: Percentiles5,
    /// Actuator commands not in by the next tick (the plant's count).
    pub late_commands: u64,
    /// Ticks simulated.
    pub ticks: u64,
    /// Guidance solves over their wall-clock budget.
    pub guidance_deadline_misses: u64,
    /// Guidance solve times (ms).
    pub guidance_solve_ms: Percentiles5,
    /// The plant-to-estimator hop alone over iceoryx2: publish stamp to the receiver's
    /// wakeup with the message (us).
    pub iceoryx2_hop_us: Percentiles5,
    /// The same hop over a Unix datagram socket, in the same run (us).
    pub uds_hop_us: Percentiles5,
    /// Unix socket over iceoryx2, at the median and at p99 (above 1: iceoryx2 is faster).
    pub uds_over_iceoryx2_p50: f64,
    /// The same ratio at p99.
    pub uds_over_iceoryx2_p99: f64,
}

/// What the guidance did over a run, from its `guidance/plan` messages.
#[derive(Debug, Clone, Serialize, Default)]
pub struct GuidanceFigures {
    /// Plans received.
    pub plans: u64,
    /// Plans whose SQP converged.
    pub converged: u64,
    /// Plans stopped early at an acceptable iterate.
    pub degraded: u64,
    /// Samples that fell back to the previous plan shifted.
    pub previous_shifted: u64,
    /// Samples past the guidance's no-plan timeout, which the controller did not fly.
    pub no_plan: u64,
    /// Wall time of a solve (ms).
    pub solve_ms: Percentiles,
    /// Median SQP iterations.
    pub iterations_p50: u64,
    /// Most SQP iterations.
    pub iterations_max: u64,
    /// Median and most interior-point iterations of a plan's QPs, in all.
    pub qp_iterations_p50: u64,
    pub qp_iterations_max: u64,
    /// The real-time iterations' preparation phases and whole steps (preparation and
    /// feedback; the feedback is `solve_ms`) (ms); absent for the SQP.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prepare_ms: Option<Percentiles>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_ms: Option<Percentiles>,
    /// Largest rotor spin any plan predicted (rad/s).
    pub max_predicted_spin_radps: f64,
    /// Largest spin any plan's flight law demanded between its samples, on the prediction
    /// model (rad/s).
    pub max_intersample_spin_radps: f64,
    /// One letter per sample in time order: C converged, D degraded (stopped early at an
    /// acceptable iterate), P the previous plan shifted, N no plan (past the no-plan timeout).
    pub statuses: String,
}

/// One waypoint of the route and when it was reached.
#[derive(Debug, Clone, Serialize, Default)]
pub struct WaypointTime {
    /// Centre position (m).
    pub center_position_m: [f64; 3],
    /// Simulated time the true state reached it (s), its hold not included.
    pub reached_s: Option<f64>,
}

/// RMS of the estimate's errors against `plant/truth`, over every tick both exist for.
#[derive(Debug, Clone, Serialize, Default)]
pub struct EstimationRms {
    /// `filter` or `truth` (where every error is zero by construction).
    pub mode: String,
    /// Ticks compared.
    pub samples: u64,
    /// |r_est - r| (m).
    pub position_m: f64,
    /// |v_est - v| (m/s).
    pub velocity_mps: f64,
    /// Angle of the error rotation q^-1 q_est (rad).
    pub attitude_rad: f64,
    /// |omega_est - omega| (rad/s).
    pub body_rates_radps: f64,
    /// Largest |r_est - r| (m).
    pub max_position_m: f64,
    /// Ticks whose estimate was flagged stale (motion capture or range) or rejected input.
    pub degraded_ticks: u64,
}

/// One event of the run (`launcher/events`).
#[derive(Debug, Clone, Serialize, Default)]
pub struct EventRecord {
    /// Simulated time (s).
    pub t_s: f64,
    /// What happened: `fault-injected`, `process-exited`, `heartbeat-lost`, ...
    pub kind: String,
    /// The service concerned (empty: the vehicle or the run).
    pub service: String,
    /// Details.
    pub detail: String,
}

/// The true state's extremes over the run.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Envelope {
    /// Smallest position per axis (m).
    pub min_position_m: [f64; 3],
    /// Largest position per axis (m).
    pub max_position_m: [f64; 3],
    /// Largest tilt of the body z axis from the vertical (rad).
    pub max_tilt_rad: f64,
    /// Times the vehicle came down on the ground plane z = 0.
    pub ground_contacts: u32,
    /// The first of them (s).
    pub first_ground_contact_s: Option<f64>,
    /// The largest speed it hit the ground with (m/s): the speed of the last state before
    /// each contact.
    pub max_impact_speed_mps: f64,
}

/// How the stack answered the scenario's faults, from the first fault's start.
#[derive(Debug, Clone, Serialize, Default)]
pub struct FaultResponse {
    /// Start of the first fault (s).
    pub first_fault_s: f64,
    /// First sign that a service noticed (a mode, failsafe or state change, a rejected
    /// input, a lost heartbeat, an exit) (s).
    pub detected_at_s: Option<f64>,
    /// ... after the fault's start (s).
    pub detect_after_s: Option<f64>,
    /// The fallback the scenario expects.
    pub fallback: Option<String>,
    /// When it engaged (s).
    pub fallback_at_s: Option<f64>,
    /// ... after the fault's start (s).
    pub fallback_after_s: Option<f64>,
}

/// The step response of an attitude reference (seed 003's roll step).
#[derive(Debug, Clone, Serialize, Default)]
pub struct StepResponse {
    /// `roll`, `pitch` or `yaw`.
    pub axis: String,
    /// The reference before the step (rad).
    pub from_rad: f64,
    /// ... and after it (rad).
    pub to_rad: f64,
    /// When it steps (s).
    pub at_s: f64,
    /// From 10 % to 90 % of the step (s); none if it never got there.
    pub rise_time_s: Option<f64>,
    /// Beyond the step, in % of it.
    pub overshoot_pct: f64,
    /// From the step until it stays within 2 % of it (s); none if it is never outside.
    pub settling_time_s: Option<f64>,
    /// The reference less the mean angle over the response's last 0.5 s (rad).
    pub steady_state_error_rad: f64,
    /// The stepped axis's loop as designed, from its discrete frequency response
    /// (`vehicle::quad_plus::tune::margins`).
    pub design: LoopMargins,
}

/// A loop's crossover and margins.
#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct LoopMargins {
    /// `tune` or `poles`.
    pub method: &'static str,
    /// Where |L| falls through 1 (rad/s).
    pub crossover_radps: f64,
    /// 180 + arg L there (degrees).
    pub phase_margin_deg: f64,
    /// 1 / |L| where the phase falls through -180 above the crossover (dB); null when it
    /// does not below the Nyquist frequency.
    pub gain_margin_db: Option<f64>,
    /// |L| (dB) where the phase rises through -180 below the crossover (the gain reduction
    /// margin of a loop with three integrators); null when it does not.
    pub lower_gain_margin_db: Option<f64>,
}

/// How a trajectory was tracked.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Tracking {
    /// The scoring window, [from, to] (s).
    pub window_s: [f64; 2],
    /// Ticks scored.
    pub samples: u64,
    /// RMS of the 3D position error (m).
    pub position_rms_m: f64,
    /// Its largest value (m).
    pub position_max_m: f64,
    /// The altitude error at the window's end, true less reference (m).
    pub end_altitude_error_m: f64,
}

/// The summary of one run.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Summary {
    /// The run's id (its namespace).
    pub run_id: String,
    /// Scenario name.
    pub scenario: String,
    /// Scenario file.
    pub scenario_file: String,
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// The keys of `[vehicle]` the services' model sets apart from the plant's truth
    /// (`[model]`); left out when the two are one.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub model_keys: Vec<String>,
    /// Whether the true state entered the wayset and stayed for the hold time.
    pub reached_wayset: bool,
    /// Simulated time at which the final stay inside the wayset began (s).
    pub time_to_wayset_s: Option<f64>,
    /// The guidance's `[[guidance.waypoints]]`, in order, each with the simulated time the
    /// true state reached it (s; `null` when it never did), the end wayset not included.
    pub waypoints: Vec<WaypointTime>,
    /// Simulated time at the end of the run (s).
    pub sim_time_s: f64,
    /// Wall time from the plant's start to the end (s).
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
    /// Largest spin rate the allocation demanded, unconstrained (rad/s).
    pub max_spin_demand_radps: f64,
    /// Largest spin rate the plant applied (rad/s).
    pub max_spin_applied_radps: f64,
    /// Largest rotor tilt |eps| or |eta| the plant applied (rad); `null` for a vehicle
    /// whose rotors do not tilt.
    pub max_tilt_rad: Option<f64>,
    /// Largest rotor tilt the allocation demanded (rad); `null` likewise.
    pub max_tilt_demand_rad: Option<f64>,
    /// Largest distance of the true position from the waypoint after entering the wayset (m).
    pub max_position_error_after_entry_m: Option<f64>,
    /// Mixer commands with some saturation (demand outside the bounds).
    pub saturated_commands: u64,
    /// Trajectory tracking (a trajectory-tracking vehicle): the true position against the
    /// reference over the scoring window.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<Tracking>,
    /// RMS angle between the true attitude and the reference's (with the vehicle's drag)
    /// over the scoring window (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attitude_error_rms_rad: Option<f64>,
    /// Mixer commands whose unsaturated rotor thrusts left the range (a quad-x: the ticks
    /// Algorithm 1 or clipping acted on).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub saturated_ticks: Option<u64>,
    /// The lowest battery voltage measured (V).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub battery_min_v: Option<f64>,
    /// The step response of the mission's attitude step (a `quad-plus`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_response: Option<StepResponse>,
    /// Actuator values the plant clamped.
    pub plant_clamps: u64,
    /// Actuator commands late for their tick (realtime).
    pub late_commands: u64,
    /// `plant/truth` messages received by the launcher.
    pub truth_messages: u64,
    /// Gaps in the `plant/truth` sequence numbers seen by the launcher.
    pub truth_gaps: u64,
    /// FNV-1a digest of every `plant/truth` payload up to the end (the wall-clock stamp
    /// excluded): equal digests mean identical truth sequences.
    pub truth_digest: String,
    /// The estimate's errors against the truth.
    pub estimation_rms: EstimationRms,
    /// Cores and priorities applied (or refused), per service of `[realtime]`.
    pub realtime_settings: Vec<String>,
    /// Realtime: the wall time (s) by which the plant's schedule slipped, having fallen
    /// more than 20 ms behind it (a stall), instead of flying the missed ticks back to
    /// back; `null` in lockstep.
    pub clock_slip_s: Option<f64>,
    /// The timing figures (`launcher timing` only).
    pub timing: Option<TimingFigures>,
    /// Guidance solves that hit their wall-clock budget (`null` without guidance).
    pub guidance_deadline_misses: Option<u64>,
    /// The guidance's figures (`null` without guidance).
    pub guidance: Option<GuidanceFigures>,
    /// The MCAP file of the run (`null` with `--no-record`).
    pub recording: Option<String>,
    /// Whether the recorder finished the file (summary and index written).
    pub recording_complete: Option<bool>,
    /// Sequence gaps the recorder saw over every topic.
    pub recording_gaps: Option<u64>,
    /// Messages recorded.
    pub recording_messages: Option<u64>,
    /// What the live view served each client (`null` without `--live`, or when the recorder
    /// did not end cleanly).
    pub live: Option<recorder::live::LiveReport>,
    /// What the run's bridge carried, its link's cuts and the remote plans' delay (`null`
    /// without a bridge, or when it did not end cleanly).
    pub bridge: Option<bridge::report::Report>,
    /// What the run's MAVLink endpoint received (by outcome) and sent (`null` without one,
    /// or when it did not end cleanly).
    pub mavlink: Option<mavlink_endpoint::Report>,
    /// Services on other hosts, with the endpoint they were reached at.
    pub remote: BTreeMap<String, String>,
    /// Per service.
    pub services: BTreeMap<String, ServiceFigures>,
    /// The faults of the scenario, by kind, in file order.
    pub faults: Vec<String>,
    /// How the stack answered them (`null` without faults).
    pub fault_response: Option<FaultResponse>,
    /// Process restarts made by the scenario's policy.
    pub restarts: u32,
    /// The true position's and tilt's extremes.
    pub envelope: Envelope,
    /// The run's events, oldest first (at most 400; all are in the recording).
    pub events: Vec<EventRecord>,
    /// Events beyond those listed.
    pub events_unlisted: u64,
    /// Whether every expectation of the scenario held.
    pub expectations_met: bool,
    /// Whether the run itself failed (a process died, stalled or did not stop; an
    /// interrupt): exit 3.
    pub run_failed: bool,
    /// What failed: expectations, processes.
    pub failures: Vec<String>,
}

mod text;

/// The figure at `path` (names joined by dots, `tracking.position_rms_m`) of a summary as
/// JSON: a number, or a boolean as 0 or 1; `None` where the run has none (`null`, absent).
pub fn figure(summary: &serde_json::Value, path: &str) -> Option<f64> {
    let mut v = summary;
    for name in path.split('.') {
        v = v.get(name)?;
    }
    match v {
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// Every figure a summary can have (its numbers and booleans, under every table a run of
/// some kind fills, per service): what a campaign may collect.
pub fn figure_paths() -> std::collections::BTreeSet<String> {
    let mut s = Summary {
        time_to_wayset_s: Some(0.0),
        max_tilt_rad: Some(0.0),
        max_tilt_demand_rad: Some(0.0),
        max_position_error_after_entry_m: Some(0.0),
        tracking: Some(Tracking::default()),
        attitude_error_rms_rad: Some(0.0),
        saturated_ticks: Some(0),
        battery_min_v: Some(0.0),
        step_response: Some(StepResponse::default()),
        clock_slip_s: Some(0.0),
        timing: Some(TimingFigures::default()),
        guidance_deadline_misses: Some(0),
        guidance: Some(GuidanceFigures::default()),
        recording_complete: Some(false),
        recording_gaps: Some(0),
        recording_messages: Some(0),
        live: Some(Default::default()),
        bridge: Some(Default::default()),
        mavlink: Some(Default::default()),
        fault_response: Some(FaultResponse::default()),
        ..Summary::default()
    };
    for id in ipc_types::ServiceId::ALL {
        s.services
            .insert(id.name().to_string(), ServiceFigures::default());
    }
    fn walk(v: &serde_json::Value, at: &str, out: &mut std::collections::BTreeSet<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let p = if at.is_empty() {
                        k.clone()
                    } else {
                        format!("{at}.{k}")
                    };
                    walk(x, &p, out);
                }
            }
            serde_json::Value::Number(_) | serde_json::Value::Bool(_) | serde_json::Value::Null => {
                out.insert(at.to_string());
            }
            _ => {}
        }
    }
    let mut out = std::collections::BTreeSet::new();
    if let Ok(v) = serde_json::to_value(&s) {
        walk(&v, "", &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures a campaign may name: those of a real summary's kind among them, a
    /// figure read from JSON by its path, a boolean as 0/1, a missing one `None`.
    #[test]
    fn figures_by_their_path() {
        let paths = figure_paths();
        for p in [
            "tracking.position_rms_m",
            "time_to_wayset_s",
            "expectations_met",
            "services.controller.cpu_share",
            "guidance_deadline_misses",
            "estimation_rms.position_m",
            "envelope.max_tilt_rad",
        ] {
            assert!(paths.contains(p), "{p}");
        }
        assert!(!paths.contains("tracking"), "a table is no figure");
        assert!(!paths.contains("run_id"), "nor a string");
        let s = serde_json::json!({"a": {"b": 2.5}, "ok": true, "none": null, "t": "x"});
        assert_eq!(figure(&s, "a.b"), Some(2.5));
        assert_eq!(figure(&s, "ok"), Some(1.0));
        assert_eq!(figure(&s, "none"), None);
        assert_eq!(figure(&s, "t"), None);
        assert_eq!(figure(&s, "a.c"), None);
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let p = Percentiles5::of(&v);
        assert_eq!(
            (p.p50, p.p90, p.p99, p.p99_9, p.max),
            (50.0, 90.0, 99.0, 100.0, 100.0)
        );
        assert_eq!(Percentiles5::of(&[]).max, 0.0);
    }
}
