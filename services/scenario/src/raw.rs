//! What serde reads from a scenario file, and its validation into a [`Scenario`].
//!
//! Every table refuses unknown keys. Defaults, where a key may be left out, are stated on
//! the field.

use crate::faults::{
    ExpectedFallback, FAULT_TOPICS, FallbackConfig, Fault, FaultKind, MixerFailsafe,
    PROCESS_SERVICES, RESTARTABLE,
};
use crate::sensors::{
    FilterConfig, ImuConfig, MocapConfig, RangeConfig, SensorConfig, SensorFaultKind, SensorKind,
};
use crate::{
    EstimatorMode, Expectations, GuidanceConfig, MissionItem, PlantConfig, Scenario, ScenarioError,
    TimeMode, Wayset,
};
use serde::Deserialize;
use std::path::Path;
use vehicle::{Gains, VehicleParams};

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawScenario {
    /// `[run]`.
    pub run: RawRun,
    /// `[vehicle]`.
    pub vehicle: RawVehicle,
    /// `[initial]`.
    pub initial: RawInitial,
    /// `[wayset]`.
    pub wayset: RawWayset,
    /// `[[mission]]`: at least one item, unless `[guidance]` flies the vehicle.
    #[serde(default)]
    pub mission: Vec<RawMissionItem>,
    /// `[end]`.
    pub end: RawEnd,
    /// `[plant]`; all defaults when left out.
    #[serde(default)]
    pub plant: RawPlant,
    /// `[estimator]`; all defaults when left out.
    #[serde(default)]
    pub estimator: RawEstimator,
    /// `[controller]`; the paper's gains when left out.
    #[serde(default)]
    pub controller: RawController,
    /// `[expect]`; nothing expected when left out.
    #[serde(default)]
    pub expect: RawExpect,
    /// `[guidance]`; no guidance when left out (the mission goes to the controller).
    pub guidance: Option<RawGuidance>,
    /// `[sensors]`; the defaults of [`crate::sensors::SensorConfig`] when left out.
    #[serde(default)]
    pub sensors: RawSensors,
    /// `[[faults]]`: injected faults, each at a simulated time.
    #[serde(default)]
    pub faults: Vec<RawFault>,
    /// `[realtime.<service>]`: core and SCHED_FIFO priority of a service.
    #[serde(default)]
    pub realtime: std::collections::BTreeMap<String, RawRealtime>,
    /// `[restart.<service>]`: restart policies; never restart when left out.
    #[serde(default)]
    pub restart: std::collections::BTreeMap<String, RawRestart>,
    /// `[mixer]`; all defaults when left out.
    #[serde(default)]
    pub mixer: RawMixer,
}

/// `[realtime.<service>]`, `<service>` one of plant, estimator, controller, mixer, guidance,
/// recorder. The launcher applies it to every thread of the process once it is READY.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRealtime {
    /// The core to pin the process to.
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority, 1 to 99. Left out: the default policy.
    pub priority: Option<i32>,
}

/// `[sensors]`: the simulated sensors. Every key defaults to
/// [`crate::sensors::SensorConfig::default`].
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawSensors {
    /// `[sensors.imu]`.
    #[serde(default)]
    pub imu: RawImu,
    /// `[sensors.mocap]`.
    #[serde(default)]
    pub mocap: RawMocap,
    /// `[sensors.range]`.
    #[serde(default)]
    pub range: RawRange,
}

/// `[sensors.imu]`, 1 kHz.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawImu {
    /// Gyro white noise per sample (rad/s). Default 0.005.
    pub gyro_noise_radps: Option<f64>,
    /// Gyro bias at t = 0, body axes (rad/s). Default [0.01, -0.015, 0.005].
    pub gyro_bias_radps: Option<[f64; 3]>,
    /// Gyro bias random walk (rad/s per sqrt s). Default 1e-4.
    pub gyro_bias_walk: Option<f64>,
    /// Accelerometer white noise per sample (m/s^2). Default 0.05.
    pub accel_noise_mps2: Option<f64>,
    /// Accelerometer bias at t = 0, body axes (m/s^2). Default [0.05, -0.03, 0.08].
    pub accel_bias_mps2: Option<[f64; 3]>,
    /// Accelerometer bias random walk (m/s^2 per sqrt s). Default 1e-3.
    pub accel_bias_walk: Option<f64>,
}

/// `[sensors.mocap]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMocap {
    /// Samples per second, a divisor of 1000. Default 100.
    pub rate_hz: Option<u32>,
    /// Latency from sample to arrival (s), a multiple of 1 ms, below 0.05. Default 0.01.
    pub latency_s: Option<f64>,
    /// Position noise per axis (m). Default 0.001.
    pub position_noise_m: Option<f64>,
    /// Attitude noise per axis (rad). Default 0.0035.
    pub attitude_noise_rad: Option<f64>,
}

/// `[sensors.range]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRange {
    /// Samples per second, a divisor of 1000. Default 50.
    pub rate_hz: Option<u32>,
    /// Noise (m). Default 0.01.
    pub noise_m: Option<f64>,
    /// Shortest distance measured (m). Default 0.05.
    pub min_m: Option<f64>,
    /// Longest distance measured (m). Default 4.
    pub max_m: Option<f64>,
    /// Probability that a sample is lost. Default 0.02.
    pub dropout_probability: Option<f64>,
}

/// `[[faults]]`: one injected fault. Which keys a kind takes is stated on the key; a key
/// the kind does not take is refused.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawFault {
    /// One of `kill`, `stall`, `sensor-dropout`, `sensor-corrupt`, `sensor-freeze`,
    /// `topic-drop`, `topic-delay`, `topic-corrupt`, `wind-gust`, `force-torque`,
    /// `rotor-stuck`, `rotor-lost`.
    pub kind: String,
    /// Start (s of simulated time).
    pub at_s: f64,
    /// Length (s). Required but for `kill` (refused), `stall`, `rotor-stuck` and
    /// `rotor-lost` (to the end when left out).
    pub duration_s: Option<f64>,
    /// `kill`, `stall`: the service.
    pub service: Option<String>,
    /// `sensor-*`: `"imu"`, `"mocap"` or `"range"`.
    pub sensor: Option<String>,
    /// `topic-*`: one of `estimator/state`, `controller/wrench`, `mixer/actuators`,
    /// `guidance/plan`.
    pub topic: Option<String>,
    /// `topic-delay`: the delay (s), a whole number of ticks.
    pub delay_s: Option<f64>,
    /// `topic-corrupt`: `"nan"` (default) or `"out-of-range"`.
    pub value: Option<String>,
    /// `wind-gust`, `force-torque`: peak force, ground frame (N). Default zero.
    pub force_n: Option<[f64; 3]>,
    /// `wind-gust`, `force-torque`: peak torque, body frame (N m). Default zero.
    pub torque_nm: Option<[f64; 3]>,
    /// `rotor-stuck`, `rotor-lost`: the rotor, 1 to 4.
    pub rotor: Option<usize>,
    /// `kill`, `stall`, lockstep: land in the middle of a tick's work, as a real crash
    /// would, instead of at a breakpoint where the plant holds (then the run is not
    /// reproducible). Default false.
    pub mid_tick: Option<bool>,
}

/// `[restart.<service>]`: what the launcher does when the service's process exits during
/// a run.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRestart {
    /// `"never"` (the default for every service: the run fails) or `"on-failure"`.
    pub policy: String,
    /// `on-failure`: at most this many restarts in the run. Default 3.
    pub max_restarts: Option<u32>,
}

/// `[mixer]`: the link-loss failsafe.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMixer {
    /// `"motors-off"` (default, seed 003) or `"descend"`.
    pub failsafe: Option<String>,
    /// Wrench age beyond which the link is lost (s). Default 0.03.
    pub link_timeout_s: Option<f64>,
    /// `descend`: collective thrust as a share of the weight, in (0, 1). Default 0.9.
    pub descend_thrust_ratio: Option<f64>,
    /// Rotor fault detection: a spin (rad/s) and a tilt (rad) disagreement between a
    /// rotor's telemetry and its command that counts, and how long it must last (s, whole
    /// ticks). Defaults 30 rad/s, 0.05 rad, 0.02 s. Raise them for a plant with slow rotor
    /// dynamics (`[plant] spin-time-constant-s`, `tilt-rate-max-radps`).
    pub rotor_fault_spin_radps: Option<f64>,
    /// See `rotor-fault-spin-radps`.
    pub rotor_fault_tilt_rad: Option<f64>,
    /// See `rotor-fault-spin-radps`.
    pub rotor_fault_s: Option<f64>,
}

/// `[guidance]`: the NMPC of seed 000 section 3, defaults from its section 4.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawGuidance {
    /// Sampling time t_s (s). Default 0.1.
    pub sample_time_s: Option<f64>,
    /// Horizon N. Default 20.
    pub horizon: Option<usize>,
    /// Effort weight rho. Default 0.01.
    pub rho: Option<f64>,
    /// Wall-clock budget of one solve (ms). Default 80 (80% of t_s).
    pub budget_ms: Option<f64>,
    /// Lockstep delay d from the sample to the plan taking effect (s), a multiple of the
    /// 1 ms tick. Default 0 (the paper).
    pub delay_s: Option<f64>,
    /// RK4 substeps of the prediction model per sample. Default 10.
    pub substeps: Option<usize>,
    /// KKT tolerance. Default 1e-6.
    pub kkt_tol: Option<f64>,
    /// Largest SQP iterations per solve. Default 30.
    pub max_iterations: Option<usize>,
    /// Lockstep only: the nominal wall cost of one SQP iteration (ms); a lockstep solve may
    /// take budget-ms / lockstep-iteration-ms iterations. Default 4 (an SQP iteration of scenario A costs ~3 ms on 2 cores: `cargo bench -p guidance --bench closed_loop`).
    pub lockstep_iteration_ms: Option<f64>,
    /// Changes of the budget during the run, in time order (for deadline tests).
    #[serde(default)]
    pub budget_changes: Vec<RawBudgetChange>,
}

/// `[[guidance.budget-changes]]`: from `t-s` on, the solve budget is `budget-ms`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBudgetChange {
    /// Simulated time of the change (s).
    pub t_s: f64,
    /// The new budget (ms).
    pub budget_ms: f64,
}

/// `[run]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawRun {
    /// Short name, `[a-z0-9-]`.
    pub name: String,
    /// `"lockstep"` or `"realtime"`. Default `"lockstep"`.
    #[serde(default = "default_mode")]
    pub mode: String,
    /// Seed of the run's random generators. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Lockstep: wall seconds a consumer waits for a tick's input before it serves the
    /// tick from its fallback. Default 1.
    pub lockstep_grace_s: Option<f64>,
}

fn default_mode() -> String {
    "lockstep".into()
}

/// `[vehicle]`: the parameters of seed 000 section 4.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawVehicle {
    /// m (kg).
    pub mass_kg: f64,
    /// diag(J_b) (kg m^2).
    pub inertia_kgm2: [f64; 3],
    /// l (m).
    pub arm_length_m: f64,
    /// k^f (kg m).
    pub kf: f64,
    /// k^tau (kg m^2).
    pub ktau: f64,
    /// g (m/s^2). Default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity_mps2: f64,
    /// omega^min (rad/s).
    pub spin_min_radps: f64,
    /// omega^max (rad/s).
    pub spin_max_radps: f64,
    /// epsilon^min (rad).
    pub eps_min_rad: f64,
    /// epsilon^max (rad).
    pub eps_max_rad: f64,
    /// eta^min (rad).
    pub eta_min_rad: f64,
    /// eta^max (rad).
    pub eta_max_rad: f64,
    /// Whether the bounds are enforced: the mixer allocates inside them and the plant clamps
    /// to them. `false` reproduces the paper's scenario B, which applies the demand.
    pub actuator_limits: bool,
}

fn default_gravity() -> f64 {
    9.81
}

/// `[initial]`: x(t_0).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawInitial {
    /// r_g (m).
    pub position_m: [f64; 3],
    /// Euler 1-2-3 (rad). Default level.
    #[serde(default)]
    pub euler_rad: [f64; 3],
    /// v_g (m/s). Default at rest.
    #[serde(default)]
    pub velocity_mps: [f64; 3],
    /// omega_b (rad/s). Default at rest.
    #[serde(default)]
    pub body_rates_radps: [f64; 3],
}

/// `[wayset]`: the box W centred on w. The centre's velocity and body rates are zero.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawWayset {
    /// Centre position (m).
    pub center_position_m: [f64; 3],
    /// Centre attitude (rad). Default level.
    #[serde(default)]
    pub center_euler_rad: [f64; 3],
    /// Half-widths of the position (m).
    pub half_width_position_m: [f64; 3],
    /// Half-widths of the attitude (rad).
    pub half_width_euler_rad: [f64; 3],
    /// Half-widths of the velocity (m/s).
    pub half_width_velocity_mps: [f64; 3],
    /// Half-widths of the body rates (rad/s).
    pub half_width_body_rates_radps: [f64; 3],
}

/// `[[mission]]`: one output command.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMissionItem {
    /// From this simulated time on (s).
    pub t_s: f64,
    /// r_bar (m).
    pub position_m: [f64; 3],
    /// alpha_bar (rad). Default level.
    #[serde(default)]
    pub euler_rad: [f64; 3],
}

/// `[end]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawEnd {
    /// Time the true state must stay in the wayset (s).
    pub hold_s: f64,
    /// Largest simulated time (s).
    pub time_limit_s: f64,
}

/// `[plant]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawPlant {
    /// First-order spin time constant (s). Default: none (the paper's instant spin).
    pub spin_time_constant_s: Option<f64>,
    /// Largest tilt rate (rad/s). Default: none (the paper's instant tilt).
    pub tilt_rate_max_radps: Option<f64>,
    /// Realtime only: sleep until this long before each tick's deadline, then spin to it
    /// (us, below 1000): the timer's wakeup latency no longer delays the tick, at the cost
    /// of that much CPU per tick. Default 0 (sleep to the deadline).
    pub deadline_spin_us: Option<u64>,
}

/// `[estimator]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawEstimator {
    /// `"filter"` (default): the complementary and Kalman filters on the simulated sensors;
    /// `"truth"`: the state from `plant/truth`, for the exact reproduction of the paper.
    pub mode: Option<String>,
    /// Attitude correction gain k_P (1/s). Default 10.
    pub attitude_gain_per_s: Option<f64>,
    /// Gyro-bias gain k_I (1/s^2). Default 9: with k_P = 10 the error poles are at 1 and 9
    /// 1/s (the bias settles in ~1 s; a larger k_I passes more motion-capture noise into
    /// the bias, and the attitude drifts faster when motion capture is lost).
    pub bias_gain_per_s2: Option<f64>,
    /// Innovation gate (chi-square). Default 16.3.
    pub gate_chi2: Option<f64>,
}

/// `[controller]`: gains of (29)-(30).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawController {
    /// k1 (s^-2). Default 225.
    pub k1: Option<f64>,
    /// k2 (s^-1). Default 30.
    pub k2: Option<f64>,
    /// k3 (s^-2). Default 225.
    pub k3: Option<f64>,
    /// k4 (s^-1). Default 30.
    pub k4: Option<f64>,
    /// State-estimate age beyond which the controller dead-reckons and descends (s).
    /// Default 0.02.
    pub state_timeout_s: Option<f64>,
    /// Descent rate of that fallback (m/s). Default 0.5.
    pub descent_rate_mps: Option<f64>,
}

/// `[expect]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawExpect {
    /// The wayset is reached and held.
    pub reached_wayset: Option<bool>,
    /// The largest demanded spin exceeds this (rad/s).
    pub max_spin_demand_above_radps: Option<f64>,
    /// The largest applied spin is at most this (rad/s).
    pub max_spin_applied_at_most_radps: Option<f64>,
    /// The largest applied rotor tilt is at most this (rad).
    pub max_tilt_at_most_rad: Option<f64>,
    /// At most this many guidance solves miss their budget.
    pub guidance_deadline_misses_at_most: Option<u64>,
    /// The estimate's RMS position error is at most this (m).
    pub estimation_position_rms_at_most_m: Option<f64>,
    /// The estimate's RMS attitude error is at most this (rad).
    pub estimation_attitude_rms_at_most_rad: Option<f64>,
    /// The estimate's largest position error is at most this (m).
    pub estimation_position_max_at_most_m: Option<f64>,
    /// The fallback the faults must engage: one of `mixer-failsafe`, `controller-descent`,
    /// `controller-hold`, `stale-plan`, `estimator-rejects`, `controller-rejects`,
    /// `mixer-rejects`, `restart`, `rotor-reallocation`.
    pub fallback: Option<String>,
    /// ... within this time of the first fault's start (s of simulated time).
    pub fallback_within_s: Option<f64>,
    /// The true position stays above this corner of a box (m).
    pub envelope_min_position_m: Option<[f64; 3]>,
    /// ... and below this one (m).
    pub envelope_max_position_m: Option<[f64; 3]>,
    /// The true tilt (angle between the body z axis and the vertical) stays below this (rad).
    pub envelope_max_tilt_rad: Option<f64>,
    /// The recording closes complete, every topic without a sequence gap but those the
    /// faults made.
    pub recording_complete: Option<bool>,
    /// Exactly this many process restarts happen.
    pub restarts: Option<u32>,
}

/// Parses the text, naming the dotted key of any error.
pub fn parse(path: &Path, text: &str) -> Result<RawScenario, ScenarioError> {
    let de = toml::Deserializer::parse(text).map_err(|e| ScenarioError::Parse {
        file: path.into(),
        key: "(file)".into(),
        reason: e.message().trim().to_string(),
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = match e.path().to_string() {
            k if k == "." => "(top level)".to_string(),
            k => k,
        };
        let inner = e.into_inner();
        ScenarioError::Parse {
            file: path.into(),
            key,
            reason: inner.message().trim().to_string(),
        }
    })
}

struct Checker<'a> {
    file: &'a Path,
}

impl Checker<'_> {
    fn fail(&self, key: &str, reason: String) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.into(),
            key: key.into(),
            reason,
        }
    }

    fn finite(&self, key: &str, v: &[f64]) -> Result<(), ScenarioError> {
        match v.iter().find(|x| !x.is_finite()) {
            Some(x) => Err(self.fail(key, format!("must be finite, got {x}"))),
            None => Ok(()),
        }
    }

    fn positive(&self, key: &str, v: &[f64]) -> Result<(), ScenarioError> {
        self.finite(key, v)?;
        match v.iter().find(|x| **x <= 0.0) {
            Some(x) => Err(self.fail(key, format!("must be positive, got {x}"))),
            None => Ok(()),
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<(), ScenarioError> {
        self.finite(key, &[v])?;
        if v < 0.0 {
            return Err(self.fail(key, format!("must not be negative, got {v}")));
        }
        Ok(())
    }

    fn tilt_bounds(&self, table: &str, name: &str, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        let half_pi = std::f64::consts::FRAC_PI_2 + 1e-12;
        let lo_key = format!("{table}.{name}-min-rad");
        let hi_key = format!("{table}.{name}-max-rad");
        self.finite(&lo_key, &[lo])?;
        self.finite(&hi_key, &[hi])?;
        if !(-half_pi..=0.0).contains(&lo) {
            return Err(self.fail(
                &lo_key,
                format!(
                    "must lie in [-pi/2, 0] (the non-vectored rotor must be admissible), got {lo}"
                ),
            ));
        }
        if !(0.0..=half_pi).contains(&hi) {
            return Err(self.fail(
                &hi_key,
                format!(
                    "must lie in [0, pi/2] (the non-vectored rotor must be admissible), got {hi}"
                ),
            ));
        }
        Ok(())
    }
}

/// Checks every value and builds the typed scenario.
pub fn validate(path: &Path, r: RawScenario) -> Result<Scenario, ScenarioError> {
    let c = Checker { file: path };

    if r.run.name.is_empty()
        || !r
            .run
            .name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
        || r.run.name.len() > 24
    {
        return Err(c.fail(
            "run.name",
            format!(
                "must be 1 to 24 characters of a-z, 0-9 and '-', got '{}'",
                r.run.name
            ),
        ));
    }
    let mode = match r.run.mode.as_str() {
        "lockstep" => TimeMode::Lockstep,
        "realtime" => TimeMode::Realtime,
        m => {
            return Err(c.fail(
                "run.mode",
                format!("must be \"lockstep\" or \"realtime\", got \"{m}\""),
            ));
        }
    };

    let v = &r.vehicle;
    c.positive("vehicle.mass-kg", &[v.mass_kg])?;
    c.positive("vehicle.inertia-kgm2", &v.inertia_kgm2)?;
    c.positive("vehicle.arm-length-m", &[v.arm_length_m])?;
    c.positive("vehicle.kf", &[v.kf])?;
    c.non_negative("vehicle.ktau", v.ktau)?;
    c.positive("vehicle.gravity-mps2", &[v.gravity_mps2])?;
    c.non_negative("vehicle.spin-min-radps", v.spin_min_radps)?;
    c.positive("vehicle.spin-max-radps", &[v.spin_max_radps])?;
    if v.spin_min_radps >= v.spin_max_radps {
        return Err(c.fail(
            "vehicle.spin-min-radps",
            format!(
                "must be below spin-max-radps ({}), got {}",
                v.spin_max_radps, v.spin_min_radps
            ),
        ));
    }
    c.tilt_bounds("vehicle", "eps", v.eps_min_rad, v.eps_max_rad)?;
    c.tilt_bounds("vehicle", "eta", v.eta_min_rad, v.eta_max_rad)?;
    let vehicle = VehicleParams {
        mass_kg: v.mass_kg,
        inertia_kgm2: v.inertia_kgm2,
        arm_m: v.arm_length_m,
        kf: v.kf,
        ktau: v.ktau,
        gravity_mps2: v.gravity_mps2,
        spin_min_radps: v.spin_min_radps,
        spin_max_radps: v.spin_max_radps,
        eps_min_rad: v.eps_min_rad,
        eps_max_rad: v.eps_max_rad,
        eta_min_rad: v.eta_min_rad,
        eta_max_rad: v.eta_max_rad,
    };
    let hover = vehicle.hover_spin_radps();
    if hover > vehicle.spin_max_radps {
        return Err(c.fail(
            "vehicle.spin-max-radps",
            format!("the hover spin rate sqrt(m g / (4 kf)) = {hover:.1} rad/s is above spin-max-radps = {}: the vehicle cannot hover", vehicle.spin_max_radps),
        ));
    }
    if hover < vehicle.spin_min_radps {
        return Err(c.fail(
            "vehicle.spin-min-radps",
            format!(
                "the hover spin rate {hover:.1} rad/s is below spin-min-radps = {}",
                vehicle.spin_min_radps
            ),
        ));
    }

    let i = &r.initial;
    c.finite("initial.position-m", &i.position_m)?;
    c.finite("initial.euler-rad", &i.euler_rad)?;
    c.finite("initial.velocity-mps", &i.velocity_mps)?;
    c.finite("initial.body-rates-radps", &i.body_rates_radps)?;
    if i.euler_rad[1].abs() >= 1.5 {
        return Err(c.fail(
            "initial.euler-rad",
            format!(
                "theta must be within +-1.5 rad (Euler 1-2-3 is singular at +-pi/2), got {}",
                i.euler_rad[1]
            ),
        ));
    }
    let initial = cat4(
        i.position_m,
        i.euler_rad,
        i.velocity_mps,
        i.body_rates_radps,
    );

    let w = &r.wayset;
    c.finite("wayset.center-position-m", &w.center_position_m)?;
    c.finite("wayset.center-euler-rad", &w.center_euler_rad)?;
    c.positive("wayset.half-width-position-m", &w.half_width_position_m)?;
    c.positive("wayset.half-width-euler-rad", &w.half_width_euler_rad)?;
    c.positive("wayset.half-width-velocity-mps", &w.half_width_velocity_mps)?;
    c.positive(
        "wayset.half-width-body-rates-radps",
        &w.half_width_body_rates_radps,
    )?;
    let wayset = Wayset {
        center: cat4(w.center_position_m, w.center_euler_rad, [0.0; 3], [0.0; 3]),
        half_width: cat4(
            w.half_width_position_m,
            w.half_width_euler_rad,
            w.half_width_velocity_mps,
            w.half_width_body_rates_radps,
        ),
    };

    if r.mission.is_empty() && r.guidance.is_none() {
        return Err(c.fail(
            "mission",
            "needs at least one [[mission]] item (or a [guidance] table)".into(),
        ));
    }
    let mut last = f64::NEG_INFINITY;
    let mut mission = Vec::with_capacity(r.mission.len());
    for (k, m) in r.mission.iter().enumerate() {
        let key = |f: &str| format!("mission[{k}].{f}");
        c.non_negative(&key("t-s"), m.t_s)?;
        if m.t_s <= last {
            return Err(c.fail(
                &key("t-s"),
                format!(
                    "mission items must be in increasing time, got {} after {last}",
                    m.t_s
                ),
            ));
        }
        last = m.t_s;
        c.finite(&key("position-m"), &m.position_m)?;
        c.finite(&key("euler-rad"), &m.euler_rad)?;
        mission.push(MissionItem {
            t_s: m.t_s,
            position_m: m.position_m,
            euler_rad: m.euler_rad,
        });
    }
    if mission.len() > 64 {
        return Err(c.fail(
            "mission",
            format!("at most 64 items, got {}", mission.len()),
        ));
    }

    c.non_negative("end.hold-s", r.end.hold_s)?;
    c.positive("end.time-limit-s", &[r.end.time_limit_s])?;
    if r.end.time_limit_s > 3600.0 {
        return Err(c.fail(
            "end.time-limit-s",
            format!("at most 3600 s, got {}", r.end.time_limit_s),
        ));
    }

    if let Some(t) = r.plant.spin_time_constant_s {
        c.positive("plant.spin-time-constant-s", &[t])?;
    }
    if let Some(us) = r.plant.deadline_spin_us
        && us >= 1000
    {
        return Err(c.fail(
            "plant.deadline-spin-us",
            format!("must be below the 1000 us tick, got {us}"),
        ));
    }
    if let Some(t) = r.plant.tilt_rate_max_radps {
        c.positive("plant.tilt-rate-max-radps", &[t])?;
    }
    let estimator = match r.estimator.mode.as_deref() {
        Some("truth") => EstimatorMode::Truth,
        None | Some("filter") => EstimatorMode::Filter,
        Some(m) => {
            return Err(c.fail(
                "estimator.mode",
                format!("must be \"filter\" or \"truth\", got \"{m}\""),
            ));
        }
    };
    let fd = FilterConfig::default();
    let filter = FilterConfig {
        attitude_gain_per_s: r
            .estimator
            .attitude_gain_per_s
            .unwrap_or(fd.attitude_gain_per_s),
        bias_gain_per_s2: r.estimator.bias_gain_per_s2.unwrap_or(fd.bias_gain_per_s2),
        gate_chi2: r.estimator.gate_chi2.unwrap_or(fd.gate_chi2),
    };
    c.positive(
        "estimator.attitude-gain-per-s",
        &[filter.attitude_gain_per_s],
    )?;
    c.non_negative("estimator.bias-gain-per-s2", filter.bias_gain_per_s2)?;
    c.positive("estimator.gate-chi2", &[filter.gate_chi2])?;
    let sensors = validate_sensors(&c, &r.sensors)?;
    if filter.attitude_gain_per_s / f64::from(sensors.mocap.rate_hz) >= 1.0 {
        return Err(c.fail(
            "estimator.attitude-gain-per-s",
            format!(
                "times the motion-capture period must stay below 1 (a stable correction), got {} at {} Hz",
                filter.attitude_gain_per_s, sensors.mocap.rate_hz
            ),
        ));
    }
    let mut realtime = Vec::new();
    for (name, rt) in &r.realtime {
        if !PROCESS_SERVICES.contains(&name.as_str()) {
            return Err(c.fail(
                &format!("realtime.{name}"),
                format!("must name a service, one of {PROCESS_SERVICES:?}"),
            ));
        }
        if let Some(p) = rt.priority
            && !(1..=99).contains(&p)
        {
            return Err(c.fail(
                &format!("realtime.{name}.priority"),
                format!("a SCHED_FIFO priority lies in 1..=99, got {p}"),
            ));
        }
        if let Some(cpu) = rt.cpu
            && cpu >= 1024
        {
            return Err(c.fail(
                &format!("realtime.{name}.cpu"),
                format!("must be below 1024, got {cpu}"),
            ));
        }
        realtime.push(crate::RealtimeSetting {
            service: name.clone(),
            cpu: rt.cpu,
            priority: rt.priority,
        });
    }
    let faults = r
        .faults
        .iter()
        .enumerate()
        .map(|(i, f)| validate_fault(&c, i, f))
        .collect::<Result<Vec<_>, _>>()?;
    if mode == TimeMode::Lockstep
        && let Some(i) = faults
            .iter()
            .position(|f| matches!(f.kind, FaultKind::TopicDelay { .. }))
    {
        return Err(c.fail(
            &format!("faults[{i}].kind"),
            "a \"topic-delay\" needs run.mode = \"realtime\": in lockstep the consumer waits out its wall-clock grace for the held message, then serves the ticks on the clock while the delayed producer falls behind, so the outcome depends on process speed".into(),
        ));
    }
    if mode == TimeMode::Lockstep
        && let Some(i) = faults.iter().position(
            |f| matches!(&f.kind, FaultKind::TopicDrop { topic } if topic == "mixer/actuators"),
        )
    {
        return Err(c.fail(
            &format!("faults[{i}].topic"),
            "a \"topic-drop\" of mixer/actuators needs run.mode = \"realtime\": the lockstep plant advances a tick only on that tick's command, so a dropped one would stop simulated time (in realtime the plant holds the previous command and counts it late)".into(),
        ));
    }
    let restart = validate_restarts(&c, &r.restart)?;
    let fallbacks = validate_fallbacks(&c, &r)?;
    let fallback = match r.expect.fallback.as_deref() {
        None => None,
        Some(n) => Some(ExpectedFallback::from_name(n).ok_or_else(|| {
            c.fail(
                "expect.fallback",
                format!("must be one of {:?}, got \"{n}\"", ExpectedFallback::NAMES),
            )
        })?),
    };
    if let Some(w) = r.expect.fallback_within_s {
        c.positive("expect.fallback-within-s", &[w])?;
        if fallback.is_none() || faults.is_empty() {
            return Err(c.fail(
                "expect.fallback-within-s",
                "needs expect.fallback and at least one [[faults]] item (the time runs from the first fault)".into(),
            ));
        }
    }
    if let Some(p) = r.expect.envelope_min_position_m {
        c.finite("expect.envelope-min-position-m", &p)?;
    }
    if let Some(p) = r.expect.envelope_max_position_m {
        c.finite("expect.envelope-max-position-m", &p)?;
        if let Some(lo) = r.expect.envelope_min_position_m
            && (0..3).any(|k| lo[k] >= p[k])
        {
            return Err(c.fail(
                "expect.envelope-max-position-m",
                format!("must lie above envelope-min-position-m {lo:?} on every axis, got {p:?}"),
            ));
        }
    }
    if let Some(t) = r.expect.envelope_max_tilt_rad {
        c.positive("expect.envelope-max-tilt-rad", &[t])?;
    }
    let p = Gains::paper();
    let gains = Gains {
        k1: r.controller.k1.unwrap_or(p.k1),
        k2: r.controller.k2.unwrap_or(p.k2),
        k3: r.controller.k3.unwrap_or(p.k3),
        k4: r.controller.k4.unwrap_or(p.k4),
    };
    for (key, g) in [
        ("controller.k1", gains.k1),
        ("controller.k2", gains.k2),
        ("controller.k3", gains.k3),
        ("controller.k4", gains.k4),
    ] {
        c.positive(key, &[g])?;
    }
    if let Some(s) = r.expect.max_spin_demand_above_radps {
        c.non_negative("expect.max-spin-demand-above-radps", s)?;
    }
    if let Some(s) = r.expect.max_spin_applied_at_most_radps {
        c.positive("expect.max-spin-applied-at-most-radps", &[s])?;
    }

    let guidance = match &r.guidance {
        None => None,
        Some(g) => {
            let d = GuidanceConfig::paper();
            let cfg = GuidanceConfig {
                sample_time_s: g.sample_time_s.unwrap_or(d.sample_time_s),
                horizon: g.horizon.unwrap_or(d.horizon),
                rho: g.rho.unwrap_or(d.rho),
                budget_ms: g.budget_ms.unwrap_or(d.budget_ms),
                delay_s: g.delay_s.unwrap_or(d.delay_s),
                substeps: g.substeps.unwrap_or(d.substeps),
                kkt_tol: g.kkt_tol.unwrap_or(d.kkt_tol),
                max_iterations: g.max_iterations.unwrap_or(d.max_iterations),
                lockstep_iteration_ms: g.lockstep_iteration_ms.unwrap_or(d.lockstep_iteration_ms),
                budget_changes: g
                    .budget_changes
                    .iter()
                    .map(|b| (b.t_s, b.budget_ms))
                    .collect(),
            };
            let mut last = f64::NEG_INFINITY;
            for (k, (t, ms)) in cfg.budget_changes.iter().enumerate() {
                c.non_negative(&format!("guidance.budget-changes[{k}].t-s"), *t)?;
                if *t <= last {
                    return Err(c.fail(
                        &format!("guidance.budget-changes[{k}].t-s"),
                        format!("must increase, got {t} after {last}"),
                    ));
                }
                last = *t;
                c.positive(&format!("guidance.budget-changes[{k}].budget-ms"), &[*ms])?;
            }
            c.positive("guidance.sample-time-s", &[cfg.sample_time_s])?;
            let ticks = cfg.sample_time_s * 1e3;
            if (ticks - ticks.round()).abs() > 1e-9 {
                return Err(c.fail(
                    "guidance.sample-time-s",
                    format!(
                        "must be a whole number of 1 ms ticks, got {}",
                        cfg.sample_time_s
                    ),
                ));
            }
            if !(1..=32).contains(&cfg.horizon) {
                return Err(c.fail(
                    "guidance.horizon",
                    format!("must be 1 to 32, got {}", cfg.horizon),
                ));
            }
            c.non_negative("guidance.rho", cfg.rho)?;
            c.positive("guidance.budget-ms", &[cfg.budget_ms])?;
            c.non_negative("guidance.delay-s", cfg.delay_s)?;
            let dt = cfg.delay_s * 1e3;
            if (dt - dt.round()).abs() > 1e-9 || cfg.delay_s >= cfg.sample_time_s {
                return Err(c.fail(
                    "guidance.delay-s",
                    format!(
                        "must be a whole number of 1 ms ticks below the sample time, got {}",
                        cfg.delay_s
                    ),
                ));
            }
            if !(1..=1000).contains(&cfg.substeps) {
                return Err(c.fail(
                    "guidance.substeps",
                    format!("must be 1 to 1000, got {}", cfg.substeps),
                ));
            }
            c.positive("guidance.kkt-tol", &[cfg.kkt_tol])?;
            c.positive(
                "guidance.lockstep-iteration-ms",
                &[cfg.lockstep_iteration_ms],
            )?;
            if cfg.max_iterations == 0 {
                return Err(c.fail("guidance.max-iterations", "must be at least 1".into()));
            }
            Some(cfg)
        }
    };
    if let Some(t) = r.expect.max_tilt_at_most_rad {
        c.positive("expect.max-tilt-at-most-rad", &[t])?;
    }
    for (key, v) in [
        (
            "expect.estimation-position-rms-at-most-m",
            r.expect.estimation_position_rms_at_most_m,
        ),
        (
            "expect.estimation-attitude-rms-at-most-rad",
            r.expect.estimation_attitude_rms_at_most_rad,
        ),
        (
            "expect.estimation-position-max-at-most-m",
            r.expect.estimation_position_max_at_most_m,
        ),
    ] {
        if let Some(v) = v {
            c.positive(key, &[v])?;
        }
    }

    Ok(Scenario {
        guidance,
        file: path.into(),
        name: r.run.name,
        mode,
        seed: r.run.seed,
        vehicle,
        actuator_limits: v.actuator_limits,
        initial,
        wayset,
        hold_s: r.end.hold_s,
        time_limit_s: r.end.time_limit_s,
        mission,
        plant: PlantConfig {
            spin_time_constant_s: r.plant.spin_time_constant_s,
            tilt_rate_max_radps: r.plant.tilt_rate_max_radps,
            deadline_spin_us: r.plant.deadline_spin_us.unwrap_or(0),
        },
        estimator,
        filter,
        sensors,
        faults,
        restart,
        fallbacks,
        realtime,
        gains,
        expect: Expectations {
            reached_wayset: r.expect.reached_wayset,
            max_spin_demand_above_radps: r.expect.max_spin_demand_above_radps,
            max_spin_applied_at_most_radps: r.expect.max_spin_applied_at_most_radps,
            max_tilt_at_most_rad: r.expect.max_tilt_at_most_rad,
            guidance_deadline_misses_at_most: r.expect.guidance_deadline_misses_at_most,
            estimation_position_rms_at_most_m: r.expect.estimation_position_rms_at_most_m,
            estimation_attitude_rms_at_most_rad: r.expect.estimation_attitude_rms_at_most_rad,
            estimation_position_max_at_most_m: r.expect.estimation_position_max_at_most_m,
            fallback,
            fallback_within_s: r.expect.fallback_within_s,
            envelope_min_position_m: r.expect.envelope_min_position_m,
            envelope_max_position_m: r.expect.envelope_max_position_m,
            envelope_max_tilt_rad: r.expect.envelope_max_tilt_rad,
            recording_complete: r.expect.recording_complete,
            restarts: r.expect.restarts,
        },
    })
}

/// A rate that divides the 1 kHz tick.
fn check_rate(c: &Checker, key: &str, hz: u32) -> Result<(), ScenarioError> {
    if hz == 0 || 1000 % hz != 0 {
        return Err(c.fail(
            key,
            format!("must divide 1000 (a whole number of ticks), got {hz}"),
        ));
    }
    Ok(())
}

fn validate_sensors(c: &Checker, r: &RawSensors) -> Result<SensorConfig, ScenarioError> {
    let d = SensorConfig::default();
    let imu = ImuConfig {
        gyro_noise_radps: r.imu.gyro_noise_radps.unwrap_or(d.imu.gyro_noise_radps),
        gyro_bias_radps: r.imu.gyro_bias_radps.unwrap_or(d.imu.gyro_bias_radps),
        gyro_bias_walk: r.imu.gyro_bias_walk.unwrap_or(d.imu.gyro_bias_walk),
        accel_noise_mps2: r.imu.accel_noise_mps2.unwrap_or(d.imu.accel_noise_mps2),
        accel_bias_mps2: r.imu.accel_bias_mps2.unwrap_or(d.imu.accel_bias_mps2),
        accel_bias_walk: r.imu.accel_bias_walk.unwrap_or(d.imu.accel_bias_walk),
    };
    c.non_negative("sensors.imu.gyro-noise-radps", imu.gyro_noise_radps)?;
    c.finite("sensors.imu.gyro-bias-radps", &imu.gyro_bias_radps)?;
    c.non_negative("sensors.imu.gyro-bias-walk", imu.gyro_bias_walk)?;
    c.non_negative("sensors.imu.accel-noise-mps2", imu.accel_noise_mps2)?;
    c.finite("sensors.imu.accel-bias-mps2", &imu.accel_bias_mps2)?;
    c.non_negative("sensors.imu.accel-bias-walk", imu.accel_bias_walk)?;
    let mocap = MocapConfig {
        rate_hz: r.mocap.rate_hz.unwrap_or(d.mocap.rate_hz),
        latency_s: r.mocap.latency_s.unwrap_or(d.mocap.latency_s),
        position_noise_m: r.mocap.position_noise_m.unwrap_or(d.mocap.position_noise_m),
        attitude_noise_rad: r
            .mocap
            .attitude_noise_rad
            .unwrap_or(d.mocap.attitude_noise_rad),
    };
    check_rate(c, "sensors.mocap.rate-hz", mocap.rate_hz)?;
    c.non_negative("sensors.mocap.latency-s", mocap.latency_s)?;
    let ticks = mocap.latency_s * 1e3;
    if (ticks - ticks.round()).abs() > 1e-9 || mocap.latency_s >= 0.05 {
        return Err(c.fail(
            "sensors.mocap.latency-s",
            format!(
                "must be a multiple of the 1 ms tick below 0.05 s (the filter keeps 50 ms of history), got {}",
                mocap.latency_s
            ),
        ));
    }
    c.non_negative("sensors.mocap.position-noise-m", mocap.position_noise_m)?;
    c.non_negative("sensors.mocap.attitude-noise-rad", mocap.attitude_noise_rad)?;
    let range = RangeConfig {
        rate_hz: r.range.rate_hz.unwrap_or(d.range.rate_hz),
        noise_m: r.range.noise_m.unwrap_or(d.range.noise_m),
        min_m: r.range.min_m.unwrap_or(d.range.min_m),
        max_m: r.range.max_m.unwrap_or(d.range.max_m),
        dropout_probability: r
            .range
            .dropout_probability
            .unwrap_or(d.range.dropout_probability),
    };
    check_rate(c, "sensors.range.rate-hz", range.rate_hz)?;
    c.non_negative("sensors.range.noise-m", range.noise_m)?;
    c.non_negative("sensors.range.min-m", range.min_m)?;
    c.positive("sensors.range.max-m", &[range.max_m])?;
    if range.max_m <= range.min_m {
        return Err(c.fail(
            "sensors.range.max-m",
            format!("must exceed min-m ({}), got {}", range.min_m, range.max_m),
        ));
    }
    if !(0.0..1.0).contains(&range.dropout_probability) {
        return Err(c.fail(
            "sensors.range.dropout-probability",
            format!("must lie in [0, 1), got {}", range.dropout_probability),
        ));
    }
    Ok(SensorConfig { imu, mocap, range })
}

fn validate_fault(c: &Checker, i: usize, f: &RawFault) -> Result<Fault, ScenarioError> {
    let key = |k: &str| format!("faults[{i}].{k}");
    const KINDS: [&str; 12] = [
        "kill",
        "stall",
        "sensor-dropout",
        "sensor-corrupt",
        "sensor-freeze",
        "topic-drop",
        "topic-delay",
        "topic-corrupt",
        "wind-gust",
        "force-torque",
        "rotor-stuck",
        "rotor-lost",
    ];
    let kind = f.kind.as_str();
    if !KINDS.contains(&kind) {
        return Err(c.fail(
            &key("kind"),
            format!("must be one of {KINDS:?}, got \"{kind}\""),
        ));
    }
    // Which optional keys each kind takes; any other one present is refused.
    let takes: &[&str] = match kind {
        "kill" => &["service", "mid-tick"],
        "stall" => &["service", "duration-s", "mid-tick"],
        "sensor-dropout" | "sensor-corrupt" | "sensor-freeze" => &["sensor", "duration-s"],
        "topic-drop" => &["topic", "duration-s"],
        "topic-delay" => &["topic", "duration-s", "delay-s"],
        "topic-corrupt" => &["topic", "duration-s", "value"],
        "wind-gust" | "force-torque" => &["duration-s", "force-n", "torque-nm"],
        _ => &["rotor", "duration-s"],
    };
    for (name, present) in [
        ("duration-s", f.duration_s.is_some()),
        ("service", f.service.is_some()),
        ("sensor", f.sensor.is_some()),
        ("topic", f.topic.is_some()),
        ("delay-s", f.delay_s.is_some()),
        ("value", f.value.is_some()),
        ("force-n", f.force_n.is_some()),
        ("torque-nm", f.torque_nm.is_some()),
        ("rotor", f.rotor.is_some()),
        ("mid-tick", f.mid_tick.is_some()),
    ] {
        if present && !takes.contains(&name) {
            return Err(c.fail(
                &key(name),
                format!("a \"{kind}\" fault takes no {name} (it takes {takes:?})"),
            ));
        }
    }
    c.non_negative(&key("at-s"), f.at_s)?;
    if let Some(d) = f.duration_s {
        c.positive(&key("duration-s"), &[d])?;
    }
    let required_duration = !matches!(kind, "kill" | "stall" | "rotor-stuck" | "rotor-lost");
    if required_duration && f.duration_s.is_none() {
        return Err(c.fail(
            &key("duration-s"),
            format!("a \"{kind}\" fault needs its length"),
        ));
    }
    let need = |name: &str, v: Option<&String>| -> Result<String, ScenarioError> {
        v.cloned()
            .ok_or_else(|| c.fail(&key(name), format!("a \"{kind}\" fault needs its {name}")))
    };
    let service = |v: Option<&String>| -> Result<String, ScenarioError> {
        let s = need("service", v)?;
        if !PROCESS_SERVICES.contains(&s.as_str()) {
            return Err(c.fail(
                &key("service"),
                format!("must be one of {PROCESS_SERVICES:?}, got \"{s}\""),
            ));
        }
        Ok(s)
    };
    let topic = |v: Option<&String>| -> Result<String, ScenarioError> {
        let t = need("topic", v)?;
        if !FAULT_TOPICS.contains(&t.as_str()) {
            return Err(c.fail(
                &key("topic"),
                format!(
                    "must be one of {FAULT_TOPICS:?} (sensors have the sensor-* kinds), got \"{t}\""
                ),
            ));
        }
        Ok(t)
    };
    let fault_kind = match kind {
        "kill" => FaultKind::Kill {
            service: service(f.service.as_ref())?,
            mid_tick: f.mid_tick.unwrap_or(false),
        },
        "stall" => FaultKind::Stall {
            service: service(f.service.as_ref())?,
            mid_tick: f.mid_tick.unwrap_or(false),
        },
        "sensor-dropout" | "sensor-corrupt" | "sensor-freeze" => {
            let name = need("sensor", f.sensor.as_ref())?;
            let sensor = match name.as_str() {
                "imu" => SensorKind::Imu,
                "mocap" => SensorKind::Mocap,
                "range" => SensorKind::Range,
                s => {
                    return Err(c.fail(
                        &key("sensor"),
                        format!("must be \"imu\", \"mocap\" or \"range\", got \"{s}\""),
                    ));
                }
            };
            let sk = match kind {
                "sensor-dropout" => SensorFaultKind::Dropout,
                "sensor-corrupt" => SensorFaultKind::Corrupt,
                _ => SensorFaultKind::Freeze,
            };
            if sensor == SensorKind::Imu && sk == SensorFaultKind::Dropout {
                return Err(c.fail(
                    &key("kind"),
                    "an IMU dropout is not supported: the IMU is the vehicle's clock (use \"sensor-corrupt\" or \"sensor-freeze\", which the estimator rejects or propagates through)".into(),
                ));
            }
            FaultKind::Sensor { sensor, kind: sk }
        }
        "topic-drop" => FaultKind::TopicDrop {
            topic: topic(f.topic.as_ref())?,
        },
        "topic-delay" => {
            let d = f.delay_s.ok_or_else(|| {
                c.fail(
                    &key("delay-s"),
                    "a \"topic-delay\" fault needs its delay".into(),
                )
            })?;
            c.positive(&key("delay-s"), &[d])?;
            let ticks = d * 1e3;
            if (ticks - ticks.round()).abs() > 1e-9 || d > 1.0 {
                return Err(c.fail(
                    &key("delay-s"),
                    format!("must be a whole number of 1 ms ticks, at most 1 s, got {d}"),
                ));
            }
            FaultKind::TopicDelay {
                topic: topic(f.topic.as_ref())?,
                delay_s: d,
            }
        }
        "topic-corrupt" => FaultKind::TopicCorrupt {
            topic: topic(f.topic.as_ref())?,
            nan: match f.value.as_deref() {
                None | Some("nan") => true,
                Some("out-of-range") => false,
                Some(v) => {
                    return Err(c.fail(
                        &key("value"),
                        format!("must be \"nan\" or \"out-of-range\", got \"{v}\""),
                    ));
                }
            },
        },
        "wind-gust" | "force-torque" => {
            let force_g_n = f.force_n.unwrap_or([0.0; 3]);
            let torque_b_nm = f.torque_nm.unwrap_or([0.0; 3]);
            c.finite(&key("force-n"), &force_g_n)?;
            c.finite(&key("torque-nm"), &torque_b_nm)?;
            FaultKind::Perturbation {
                force_g_n,
                torque_b_nm,
                gust: kind == "wind-gust",
            }
        }
        _ => {
            let rotor = f.rotor.ok_or_else(|| {
                c.fail(&key("rotor"), format!("a \"{kind}\" fault needs its rotor"))
            })?;
            if !(1..=4).contains(&rotor) {
                return Err(c.fail(&key("rotor"), format!("must be 1 to 4, got {rotor}")));
            }
            FaultKind::Rotor {
                rotor,
                lost: kind == "rotor-lost",
            }
        }
    };
    Ok(Fault {
        at_s: f.at_s,
        duration_s: f.duration_s,
        kind: fault_kind,
    })
}

fn validate_restarts(
    c: &Checker,
    r: &std::collections::BTreeMap<String, RawRestart>,
) -> Result<std::collections::BTreeMap<String, u32>, ScenarioError> {
    let mut out = std::collections::BTreeMap::new();
    for (name, rs) in r {
        let key = |k: &str| format!("restart.{name}.{k}");
        if !RESTARTABLE.contains(&name.as_str()) {
            return Err(c.fail(
                &format!("restart.{name}"),
                if PROCESS_SERVICES.contains(&name.as_str()) {
                    format!("the {name} cannot be restarted (only {RESTARTABLE:?}): it owns the run's simulated time or its recording")
                } else {
                    format!("must name a service, one of {RESTARTABLE:?}")
                },
            ));
        }
        match rs.policy.as_str() {
            "never" => {
                if rs.max_restarts.is_some() {
                    return Err(c.fail(
                        &key("max-restarts"),
                        "policy \"never\" takes no max-restarts".into(),
                    ));
                }
            }
            "on-failure" => {
                let n = rs.max_restarts.unwrap_or(3);
                if n == 0 || n > 100 {
                    return Err(c.fail(&key("max-restarts"), format!("must be 1 to 100, got {n}")));
                }
                out.insert(name.clone(), n);
            }
            p => {
                return Err(c.fail(
                    &key("policy"),
                    format!("must be \"never\" or \"on-failure\", got \"{p}\""),
                ));
            }
        }
    }
    Ok(out)
}

fn validate_fallbacks(c: &Checker, r: &RawScenario) -> Result<FallbackConfig, ScenarioError> {
    let d = FallbackConfig::default();
    let f = FallbackConfig {
        lockstep_grace_s: r.run.lockstep_grace_s.unwrap_or(d.lockstep_grace_s),
        link_timeout_s: r.mixer.link_timeout_s.unwrap_or(d.link_timeout_s),
        mixer_failsafe: match r.mixer.failsafe.as_deref() {
            None | Some("motors-off") => MixerFailsafe::MotorsOff,
            Some("descend") => MixerFailsafe::Descend,
            Some(m) => {
                return Err(c.fail(
                    "mixer.failsafe",
                    format!("must be \"motors-off\" or \"descend\", got \"{m}\""),
                ));
            }
        },
        descend_thrust_ratio: r
            .mixer
            .descend_thrust_ratio
            .unwrap_or(d.descend_thrust_ratio),
        state_timeout_s: r.controller.state_timeout_s.unwrap_or(d.state_timeout_s),
        descent_rate_mps: r.controller.descent_rate_mps.unwrap_or(d.descent_rate_mps),
        rotor_fault_spin_radps: r
            .mixer
            .rotor_fault_spin_radps
            .unwrap_or(d.rotor_fault_spin_radps),
        rotor_fault_tilt_rad: r
            .mixer
            .rotor_fault_tilt_rad
            .unwrap_or(d.rotor_fault_tilt_rad),
        rotor_fault_s: r.mixer.rotor_fault_s.unwrap_or(d.rotor_fault_s),
    };
    c.positive("run.lockstep-grace-s", &[f.lockstep_grace_s])?;
    if f.lockstep_grace_s > 60.0 {
        return Err(c.fail(
            "run.lockstep-grace-s",
            format!("at most 60 s, got {}", f.lockstep_grace_s),
        ));
    }
    for (key, v) in [
        ("mixer.link-timeout-s", f.link_timeout_s),
        ("controller.state-timeout-s", f.state_timeout_s),
    ] {
        c.positive(key, &[v])?;
        if !(0.002..=1.0).contains(&v) {
            return Err(c.fail(
                key,
                format!("must lie in [0.002, 1] s (at least two ticks), got {v}"),
            ));
        }
    }
    c.positive("mixer.descend-thrust-ratio", &[f.descend_thrust_ratio])?;
    if f.descend_thrust_ratio >= 1.0 {
        return Err(c.fail(
            "mixer.descend-thrust-ratio",
            format!(
                "must be below 1 (a descent), got {}",
                f.descend_thrust_ratio
            ),
        ));
    }
    c.positive("controller.descent-rate-mps", &[f.descent_rate_mps])?;
    c.positive("mixer.rotor-fault-spin-radps", &[f.rotor_fault_spin_radps])?;
    c.positive("mixer.rotor-fault-tilt-rad", &[f.rotor_fault_tilt_rad])?;
    if !(0.002..=1.0).contains(&f.rotor_fault_s) {
        return Err(c.fail(
            "mixer.rotor-fault-s",
            format!(
                "must lie in [0.002, 1] s (at least two ticks), got {}",
                f.rotor_fault_s
            ),
        ));
    }
    Ok(f)
}

fn cat4(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> [f64; 12] {
    [
        a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], d[0], d[1], d[2],
    ]
}
