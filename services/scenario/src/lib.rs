//! Scenario files (`scenarios/*.toml`), read in two stages: [`raw`] is what serde reads
//! (unknown keys refused, kebab-case, defaults documented with units), [`Scenario`] is the
//! validated, typed scenario. Every error names the file, the key and the reason.
//!
//! The launcher validates a scenario before anything starts; each service loads the same
//! file and uses only its own table (and the shared `[vehicle]`).

pub mod faults;
pub mod raw;
pub mod sensors;

use std::path::{Path, PathBuf};
use vehicle::{Gains, VehicleParams};

/// A scenario file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or does not have the scenario's shape (unknown key,
    /// missing key, wrong type).
    #[error("{file}: key `{key}`: {reason}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// Dotted path of the key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A value that parses but is impossible (negative mass, empty wayset, ...).
    #[error("{file}: key `{key}`: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path of the key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

impl ScenarioError {
    /// The dotted key the error is about.
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Io { .. } => None,
            Self::Parse { key, .. } | Self::Invalid { key, .. } => Some(key),
        }
    }
}

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeMode {
    /// The plant advances a tick only once the mixer's command for it has arrived:
    /// deterministic, as fast as the processes allow.
    Lockstep,
    /// The plant ticks on the wall clock with absolute deadlines; late commands are counted.
    Realtime,
}

impl TimeMode {
    /// The name used in scenario files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// One mission item: the output command y_bar from a simulated time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    /// Simulated time from which it holds (s).
    pub t_s: f64,
    /// Commanded position (m).
    pub position_m: [f64; 3],
    /// Commanded Euler angles 1-2-3 (rad).
    pub euler_rad: [f64; 3],
}

/// The wayset W of seed 000 section 2.3: a box centred on the waypoint w.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wayset {
    /// The waypoint w as x of eq. (14).
    pub center: [f64; 12],
    /// Half-widths per component of x (all positive).
    pub half_width: [f64; 12],
}

impl Wayset {
    /// Whether a state x lies inside the wayset (the attitude difference is wrapped).
    pub fn contains(&self, x: &[f64; 12]) -> bool {
        (0..12).all(|k| {
            let mut d = x[k] - self.center[k];
            if (3..6).contains(&k) {
                d = vehicle::rotation::wrap_angle(d);
            }
            d.abs() <= self.half_width[k]
        })
    }
}

/// Plant options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// First-order spin time constant (s); `None`: the commanded spin applies at once.
    pub spin_time_constant_s: Option<f64>,
    /// Largest tilt rate (rad/s); `None`: tilts follow the command at once.
    pub tilt_rate_max_radps: Option<f64>,
    /// Realtime: the plant sleeps until this long before each tick's deadline and spins the
    /// rest (us); 0: it sleeps to the deadline.
    pub deadline_spin_us: u64,
}

/// `[realtime.<service>]`: where and how a service runs in realtime mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeSetting {
    /// The service's name.
    pub service: String,
    /// The core it is pinned to.
    pub cpu: Option<usize>,
    /// Its SCHED_FIFO priority.
    pub priority: Option<i32>,
}

/// Estimator options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorMode {
    /// The state taken from `plant/truth`.
    Truth,
    /// The complementary and Kalman filters on the simulated sensors.
    Filter,
}

/// What the run must show for `launcher start` to exit 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expectations {
    /// Whether the wayset must be reached (and held).
    pub reached_wayset: Option<bool>,
    /// The largest demanded spin must exceed this (rad/s).
    pub max_spin_demand_above_radps: Option<f64>,
    /// The largest applied spin must not exceed this (rad/s).
    pub max_spin_applied_at_most_radps: Option<f64>,
    /// The largest applied rotor tilt must not exceed this (rad).
    pub max_tilt_at_most_rad: Option<f64>,
    /// At most this many guidance solves may miss their budget.
    pub guidance_deadline_misses_at_most: Option<u64>,
    /// Largest RMS position error of the estimate (m).
    pub estimation_position_rms_at_most_m: Option<f64>,
    /// Largest RMS attitude error of the estimate (rad).
    pub estimation_attitude_rms_at_most_rad: Option<f64>,
    /// Largest position error of the estimate at any tick (m).
    pub estimation_position_max_at_most_m: Option<f64>,
    /// The fallback the faults must engage.
    pub fallback: Option<faults::ExpectedFallback>,
    /// ... within this time of the first fault (s).
    pub fallback_within_s: Option<f64>,
    /// Lower corner of the position envelope (m).
    pub envelope_min_position_m: Option<[f64; 3]>,
    /// Upper corner of the position envelope (m).
    pub envelope_max_position_m: Option<[f64; 3]>,
    /// Largest tilt of the true attitude (rad).
    pub envelope_max_tilt_rad: Option<f64>,
    /// Whether the recording must close complete.
    pub recording_complete: Option<bool>,
    /// The number of process restarts.
    pub restarts: Option<u32>,
}

/// The NMPC guidance of seed 000 section 3.
#[derive(Debug, Clone, PartialEq)]
pub struct GuidanceConfig {
    /// Sampling time t_s (s), a whole number of ticks.
    pub sample_time_s: f64,
    /// Horizon N.
    pub horizon: usize,
    /// Effort weight rho of (23).
    pub rho: f64,
    /// Wall-clock budget of one solve (ms).
    pub budget_ms: f64,
    /// Lockstep delay d (s).
    pub delay_s: f64,
    /// RK4 substeps of the model per sample.
    pub substeps: usize,
    /// KKT tolerance.
    pub kkt_tol: f64,
    /// Largest SQP iterations per solve.
    pub max_iterations: usize,
    /// Nominal wall cost of one SQP iteration, for lockstep budgets (ms).
    pub lockstep_iteration_ms: f64,
    /// `(t_s, budget_ms)`: from simulated time t_s on, the budget is budget_ms.
    pub budget_changes: Vec<(f64, f64)>,
}

impl GuidanceConfig {
    /// Seed 000 section 4: t_s = 0.1 s, N = 20, rho = 0.01; budget 80 ms, d = 0.
    pub const fn paper() -> Self {
        Self {
            sample_time_s: 0.1,
            horizon: 20,
            rho: 0.01,
            budget_ms: 80.0,
            delay_s: 0.0,
            substeps: 10,
            kkt_tol: 1e-6,
            max_iterations: 30,
            lockstep_iteration_ms: 4.0,
            budget_changes: Vec::new(),
        }
    }

    /// The solve budget in force at simulated time `t_s` (ms).
    pub fn budget_at(&self, t_s: f64) -> f64 {
        self.budget_changes
            .iter()
            .rev()
            .find(|(t, _)| *t <= t_s)
            .map_or(self.budget_ms, |(_, ms)| *ms)
    }
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file it came from.
    pub file: PathBuf,
    /// Short name of the scenario, used in run ids.
    pub name: String,
    /// Time mode.
    pub mode: TimeMode,
    /// Seed of every random generator of the run.
    pub seed: u64,
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Whether the actuator bounds are enforced (mixer allocates inside them, plant clamps).
    pub actuator_limits: bool,
    /// Initial state x(t_0), eq. (14).
    pub initial: [f64; 12],
    /// The wayset.
    pub wayset: Wayset,
    /// Time the true state must stay inside the wayset to end the run (s).
    pub hold_s: f64,
    /// Largest simulated time of the run (s).
    pub time_limit_s: f64,
    /// The mission, sorted by time.
    pub mission: Vec<MissionItem>,
    /// Plant options.
    pub plant: PlantConfig,
    /// Estimator mode.
    pub estimator: EstimatorMode,
    /// The estimator's filter gains (mode `filter`).
    pub filter: sensors::FilterConfig,
    /// The simulated sensors.
    pub sensors: sensors::SensorConfig,
    /// Injected faults, in file order.
    pub faults: Vec<faults::Fault>,
    /// Services restarted when their process exits, with their largest number of restarts.
    pub restart: std::collections::BTreeMap<String, u32>,
    /// The consumers' fallback parameters.
    pub fallbacks: faults::FallbackConfig,
    /// Cores and priorities of services.
    pub realtime: Vec<RealtimeSetting>,
    /// PD gains of (29)-(30).
    pub gains: Gains,
    /// Expectations.
    pub expect: Expectations,
    /// The guidance, when the scenario flies with it.
    pub guidance: Option<GuidanceConfig>,
}

impl Scenario {
    /// The sensor faults, for the plant's sensor models.
    pub fn sensor_faults(&self) -> Vec<sensors::SensorFault> {
        self.faults
            .iter()
            .filter_map(faults::Fault::as_sensor)
            .collect()
    }

    /// The faults on the topic of path `topic` (`controller/wrench`, ...).
    pub fn topic_faults(&self, topic: &str) -> Vec<faults::Fault> {
        self.faults
            .iter()
            .filter(|f| f.topic() == Some(topic))
            .cloned()
            .collect()
    }

    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.into(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Parses and validates scenario text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ScenarioError> {
        let raw = raw::parse(path, text)?;
        raw::validate(path, raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenarios_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
    }

    #[test]
    fn every_shipped_scenario_is_valid() {
        let mut n = 0;
        for dir in [scenarios_dir(), scenarios_dir().join("faults")] {
            for entry in std::fs::read_dir(&dir).expect("scenarios/ exists") {
                let path = entry.expect("entry").path();
                if path.extension().is_some_and(|e| e == "toml") {
                    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                    n += 1;
                }
            }
        }
        assert!(n >= 20, "expected the shipped scenarios, found {n}");
    }

    fn base() -> String {
        std::fs::read_to_string(scenarios_dir().join("paper-b.toml")).expect("paper-b.toml")
    }

    fn err(text: &str) -> ScenarioError {
        Scenario::parse(Path::new("test.toml"), text).expect_err("must be refused")
    }

    #[test]
    fn unknown_key_is_refused_with_its_path() {
        let e = err(&base().replace("[vehicle]", "[vehicle]\nwingspan-m = 3.0"));
        assert_eq!(e.key(), Some("vehicle.wingspan-m"), "{e}");
        assert!(
            e.to_string().contains("test.toml") && e.to_string().contains("unknown field"),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_is_refused_with_its_path() {
        let e = err(&base().replace("mass-kg = 2.132", "mass-kg = \"heavy\""));
        assert_eq!(e.key(), Some("vehicle.mass-kg"), "{e}");
        assert!(e.to_string().contains("invalid type"), "{e}");
    }

    #[test]
    fn negative_mass_is_refused() {
        let e = err(&base().replace("mass-kg = 2.132", "mass-kg = -2.132"));
        assert_eq!(e.key(), Some("vehicle.mass-kg"), "{e}");
        assert!(e.to_string().contains("positive"), "{e}");
    }

    #[test]
    fn negative_wayset_width_is_refused() {
        let e = err(&base().replace(
            "half-width-velocity-mps = [0.1, 0.1, 0.1]",
            "half-width-velocity-mps = [0.1, -0.1, 0.1]",
        ));
        assert_eq!(e.key(), Some("wayset.half-width-velocity-mps"), "{e}");
    }

    #[test]
    fn hover_above_the_spin_bound_is_refused() {
        let e = err(&base().replace("spin-max-radps = 754.0", "spin-max-radps = 400.0"));
        assert_eq!(e.key(), Some("vehicle.spin-max-radps"), "{e}");
        assert!(e.to_string().contains("hover"), "{e}");
    }

    #[test]
    fn missing_key_is_refused() {
        let e = err(&base().replace("mass-kg = 2.132\n", ""));
        assert!(e.to_string().contains("mass-kg"), "{e}");
    }

    #[test]
    fn sensor_and_estimator_errors_name_their_key() {
        let cases = [
            (
                "[estimator]\nmode = \"kalman\"\n",
                "estimator.mode",
                "filter",
            ),
            (
                "[sensors.mocap]\nrate-hz = 300\n",
                "sensors.mocap.rate-hz",
                "divide 1000",
            ),
            (
                "[sensors.mocap]\nlatency-s = 0.0105\n",
                "sensors.mocap.latency-s",
                "multiple",
            ),
            (
                "[sensors.range]\nmin-m = 5.0\n",
                "sensors.range.max-m",
                "exceed",
            ),
            (
                "[sensors.range]\ndropout-probability = 1.5\n",
                "sensors.range.dropout-probability",
                "[0, 1)",
            ),
            (
                "[sensors.imu]\ngyro-noise-radps = -1.0\n",
                "sensors.imu.gyro-noise-radps",
                "negative",
            ),
            (
                "[estimator]\nattitude-gain-per-s = 150.0\n",
                "estimator.attitude-gain-per-s",
                "stable",
            ),
            (
                "[plant]\ndeadline-spin-us = 1000\n",
                "plant.deadline-spin-us",
                "below",
            ),
            (
                "[[faults]]\nkind = \"sensor-melt\"\nsensor = \"mocap\"\nat-s = 1.0\nduration-s = 1.0\n",
                "faults[0].kind",
                "sensor-dropout",
            ),
            (
                "[[faults]]\nkind = \"sensor-dropout\"\nsensor = \"imu\"\nat-s = 1.0\nduration-s = 1.0\n",
                "faults[0].kind",
                "clock",
            ),
            (
                "[[faults]]\nkind = \"sensor-dropout\"\nsensor = \"lidar\"\nat-s = 1.0\nduration-s = 1.0\n",
                "faults[0].sensor",
                "mocap",
            ),
        ];
        // paper-b states its estimator mode; these cases bring their own table.
        let base = base().replace("[estimator]\nmode = \"truth\"", "");
        for (table, key, reason) in cases {
            let e = err(&format!("{base}\n{table}"));
            assert_eq!(e.key(), Some(key), "{e}");
            assert!(e.to_string().contains(reason), "{e}");
        }
        let ok = Scenario::parse(
            Path::new("t.toml"),
            &format!("{base}\n[estimator]\nmode = \"filter\"\n"),
        )
        .expect("valid");
        assert_eq!(ok.estimator, EstimatorMode::Filter);
        // Filter is the default; paper-b asks for the truth.
        let default = Scenario::parse(Path::new("t.toml"), &base).expect("valid");
        assert_eq!(default.estimator, EstimatorMode::Filter);
        let paper = Scenario::parse(Path::new("t.toml"), &super::tests::base()).expect("valid");
        assert_eq!(paper.estimator, EstimatorMode::Truth);
    }

    #[test]
    fn fault_restart_and_failsafe_errors_name_their_key() {
        let cases = [
            (
                "[[faults]]\nkind = \"kill\"\nservice = \"autopilot\"\nat-s = 1.0\n",
                "faults[0].service",
                "controller",
            ),
            (
                "[[faults]]\nkind = \"kill\"\nservice = \"mixer\"\nat-s = 1.0\nduration-s = 1.0\n",
                "faults[0].duration-s",
                "takes no",
            ),
            (
                "[[faults]]\nkind = \"topic-drop\"\ntopic = \"plant/imu\"\nat-s = 1.0\nduration-s = 1.0\n",
                "faults[0].topic",
                "sensor-*",
            ),
            (
                "[[faults]]\nkind = \"topic-drop\"\ntopic = \"controller/wrench\"\nat-s = 1.0\n",
                "faults[0].duration-s",
                "needs",
            ),
            (
                "[[faults]]\nkind = \"topic-delay\"\ntopic = \"controller/wrench\"\nat-s = 1.0\nduration-s = 1.0\ndelay-s = 0.01\n",
                "faults[0].kind",
                "realtime",
            ),
            (
                "[[faults]]\nkind = \"topic-drop\"\ntopic = \"mixer/actuators\"\nat-s = 1.0\nduration-s = 0.1\n",
                "faults[0].topic",
                "realtime",
            ),
            (
                "[[faults]]\nkind = \"topic-corrupt\"\ntopic = \"controller/wrench\"\nat-s = 1.0\nduration-s = 1.0\nvalue = \"huge\"\n",
                "faults[0].value",
                "out-of-range",
            ),
            (
                "[[faults]]\nkind = \"rotor-lost\"\nrotor = 5\nat-s = 1.0\n",
                "faults[0].rotor",
                "1 to 4",
            ),
            (
                "[[faults]]\nkind = \"wind-gust\"\nat-s = -1.0\nduration-s = 1.0\n",
                "faults[0].at-s",
                "negative",
            ),
            (
                "[[faults]]\nkind = \"wind-gust\"\nat-s = 1.0\nduration-s = 1.0\nmid-tick = true\n",
                "faults[0].mid-tick",
                "takes no",
            ),
            (
                "[restart.plant]\npolicy = \"on-failure\"\n",
                "restart.plant",
                "cannot be restarted",
            ),
            (
                "[restart.mixer]\npolicy = \"always\"\n",
                "restart.mixer.policy",
                "on-failure",
            ),
            (
                "[restart.mixer]\npolicy = \"on-failure\"\nmax-restarts = 0\n",
                "restart.mixer.max-restarts",
                "1 to 100",
            ),
            (
                "[mixer]\nfailsafe = \"glide\"\n",
                "mixer.failsafe",
                "descend",
            ),
            (
                "[mixer]\ndescend-thrust-ratio = 1.2\n",
                "mixer.descend-thrust-ratio",
                "below 1",
            ),
            (
                "[mixer]\nlink-timeout-s = 0.0005\n",
                "mixer.link-timeout-s",
                "two ticks",
            ),
            (
                "[mixer]\nrotor-fault-s = 0.0005\n",
                "mixer.rotor-fault-s",
                "two ticks",
            ),
            (
                "[mixer]\nrotor-fault-spin-radps = -1.0\n",
                "mixer.rotor-fault-spin-radps",
                "positive",
            ),
        ];
        for (table, key, reason) in cases {
            let e = err(&format!("{}\n{table}", base()));
            assert_eq!(e.key(), Some(key), "{e}");
            assert!(e.to_string().contains(reason), "{e}");
        }
        let s = Scenario::parse(
            Path::new("t.toml"),
            &format!(
                "{}\n[restart.controller]\npolicy = \"on-failure\"\n[mixer]\nfailsafe = \"descend\"\n",
                base()
            ),
        )
        .expect("valid");
        assert_eq!(s.restart.get("controller"), Some(&3));
        assert_eq!(s.fallbacks.mixer_failsafe, faults::MixerFailsafe::Descend);
        assert_eq!(s.fallbacks.link_timeout_s, 0.03);
        assert_eq!(s.fallbacks.rotor_fault_spin_radps, 30.0);
        assert_eq!(s.fallbacks.rotor_fault_s, 0.02);
    }

    /// A kill or stall holds the lockstep plant at the first tick at or after its start,
    /// unless it is to land mid-tick; other faults have no breakpoint.
    #[test]
    fn breakpoints_are_the_first_tick_at_or_after_the_start() {
        let s = Scenario::parse(
            Path::new("t.toml"),
            &format!(
                "{}\n[[faults]]\nkind = \"kill\"\nservice = \"mixer\"\nat-s = 2.0\n\
                 [[faults]]\nkind = \"stall\"\nservice = \"controller\"\nat-s = 0.0005\n\
                 [[faults]]\nkind = \"kill\"\nservice = \"estimator\"\nat-s = 1.0\nmid-tick = true\n\
                 [[faults]]\nkind = \"rotor-lost\"\nrotor = 1\nat-s = 1.0\n",
                base()
            ),
        )
        .expect("valid");
        let b: Vec<_> = s
            .faults
            .iter()
            .map(|f| f.breakpoint_ns(1_000_000))
            .collect();
        assert_eq!(b, [Some(2_000_000_000), Some(1_000_000), None, None]);
        // On at its start, off at its end, in whole nanoseconds.
        let f = faults::Fault {
            at_s: 0.3,
            duration_s: Some(0.1),
            kind: faults::FaultKind::TopicDrop {
                topic: "controller/wrench".into(),
            },
        };
        assert!(!f.active(299_999_999) && f.active(300_000_000));
        assert!(f.active(399_999_999) && !f.active(400_000_000));
    }

    /// The gust's 1 - cos profile: zero at both ends, the peak at the middle, and half the
    /// peak on average (the integral of (1 - cos 2 pi s) / 2 over [0, 1] is 1/2); a step is
    /// the peak throughout; nothing outside the window.
    #[test]
    fn gust_profile_by_hand() {
        let f = |gust| faults::Fault {
            at_s: 1.0,
            duration_s: Some(2.0),
            kind: faults::FaultKind::Perturbation {
                force_g_n: [0.0, 10.0, 0.0],
                torque_b_nm: [0.0, 0.0, 1.0],
                gust,
            },
        };
        let g = f(true);
        let at = |t_ms: u64| g.perturbation_at(t_ms * 1_000_000).expect("a perturbation");
        assert_eq!(at(999).0, [0.0; 3]);
        assert!(at(1000).0[1].abs() < 1e-12);
        assert!((at(2000).0[1] - 10.0).abs() < 1e-12 && (at(2000).1[2] - 1.0).abs() < 1e-12);
        assert!((at(1500).0[1] - 5.0).abs() < 1e-12);
        assert_eq!(at(3000).0, [0.0; 3]);
        let mean: f64 = (1000..3000).map(|t| at(t).0[1]).sum::<f64>() / 2000.0;
        assert!((mean - 5.0).abs() < 1e-9, "{mean}");
        let step = f(false);
        assert_eq!(
            step.perturbation_at(1_500_000_000).expect("step").0[1],
            10.0
        );
    }

    #[test]
    fn wayset_contains_its_centre_and_not_beyond() {
        let s = Scenario::parse(Path::new("paper-b.toml"), &base()).expect("valid");
        let mut x = s.wayset.center;
        assert!(s.wayset.contains(&x));
        x[0] += 0.049;
        assert!(s.wayset.contains(&x));
        x[0] += 0.002;
        assert!(!s.wayset.contains(&x));
    }
}
