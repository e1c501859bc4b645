//! Scenario files (`scenarios/*.toml`), read in three stages: [`file`] reads the TOML and
//! resolves `extends`, [`raw`] is what serde reads (unknown keys refused, kebab-case, closed
//! choices as enums, durations as nanoseconds, defaults documented with units), and
//! [`validate`] checks every value against its physical range into the typed [`Scenario`].
//! Every error names the file, the key and the reason.
//!
//! The launcher validates a scenario before anything starts; each service loads the same
//! file and uses only its own table (and the shared `[vehicle]`).

mod check;
mod decode;
pub mod faults;
pub mod file;
pub mod quad_plus;
pub mod quad_x;
pub mod raw;
pub mod sensors;
pub mod set;
pub mod units;
pub mod validate;

pub use ipc_types::ServiceId;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use vehicle::tilt_quad::{Gains, VehicleParams};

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

/// How simulated time advances, `[run] mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeMode {
    /// The plant advances a tick only once the mixer's command for it has arrived:
    /// deterministic, as fast as the processes allow.
    #[default]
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

/// The kinds of vehicle a scenario can fly, `[vehicle] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VehicleKind {
    /// The thrust-vectoring quadrotor of seed 000.
    TiltQuad,
    /// The conventional X quadrotor of seed 002.
    QuadX,
    /// The "+" quadcopter of seed 003.
    QuadPlus,
}

impl VehicleKind {
    /// The name in scenario files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::TiltQuad => "tilt-quad",
            Self::QuadX => "quad-x",
            Self::QuadPlus => "quad-plus",
        }
    }
}

/// The thrust-vectoring quadrotor of seed 000: `[vehicle] kind = "tilt-quad"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltQuadConfig {
    /// Its parameters (seed 000 section 4).
    pub params: VehicleParams,
    /// Whether the bounds are enforced (mixer allocates inside them, plant clamps).
    pub actuator_limits: bool,
}

/// The vehicle of a scenario, one variant a kind. Each service chooses its part of the
/// vehicle (airframe, flight law, allocation, prediction model) from it once.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)] // chosen once per process
pub enum VehicleConfig {
    /// `kind = "tilt-quad"`.
    TiltQuad(TiltQuadConfig),
    /// `kind = "quad-x"`.
    QuadX(quad_x::QuadXConfig),
    /// `kind = "quad-plus"`.
    QuadPlus(quad_plus::QuadPlusConfig),
}

impl VehicleConfig {
    /// The kind.
    pub const fn kind(&self) -> VehicleKind {
        match self {
            Self::TiltQuad(_) => VehicleKind::TiltQuad,
            Self::QuadX(_) => VehicleKind::QuadX,
            Self::QuadPlus(_) => VehicleKind::QuadPlus,
        }
    }

    /// Local gravity g (m/s^2): every kind has one.
    pub const fn gravity_mps2(&self) -> f64 {
        match self {
            Self::TiltQuad(t) => t.params.gravity_mps2,
            Self::QuadX(q) => q.params.gravity_mps2,
            Self::QuadPlus(q) => q.params.gravity_mps2,
        }
    }

    /// Total mass m (kg).
    pub const fn mass_kg(&self) -> f64 {
        match self {
            Self::TiltQuad(t) => t.params.mass_kg,
            Self::QuadX(q) => q.params.mass_kg,
            Self::QuadPlus(q) => q.params.mass_kg,
        }
    }

    /// Whether the actuator bounds are enforced (a `quad-x`'s are physical: always).
    pub const fn actuator_limits(&self) -> bool {
        match self {
            Self::TiltQuad(t) => t.actuator_limits,
            Self::QuadX(_) | Self::QuadPlus(_) => true,
        }
    }

    /// Whether a run of this vehicle has topic `t` (the battery and the reference only for
    /// the vehicles that have them).
    pub fn has_topic(&self, t: ipc_types::Topic) -> bool {
        use ipc_types::Topic;
        match (self, t) {
            (Self::QuadX(q), Topic::PlantBattery) => q.params.battery.is_some(),
            (Self::QuadX(_), Topic::CommanderReference) => true,
            (_, Topic::PlantBattery | Topic::CommanderReference) => false,
            _ => true,
        }
    }
}

/// What a vehicle's rotors may do: the bounds the report draws and counts violations of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorLimits {
    /// Spin rate bounds (rad/s).
    pub spin_radps: (f64, f64),
    /// Bounds of the two tilt angles (eps, eta) (rad); `None` for rotors that do not tilt.
    pub tilts_rad: Option<[(f64, f64); 2]>,
    /// Thrust bounds of one rotor (N), at the voltage its map was identified at.
    pub thrust_n: (f64, f64),
}

/// One rotor's thrust as the 3D view draws it, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorThrust {
    /// Where it acts (m).
    pub at_m: [f64; 3],
    /// The force (N).
    pub force_n: [f64; 3],
}

impl VehicleConfig {
    /// Why the vehicle cannot hover at attitude `euler` (rad) within its rotor limits, or
    /// `None` when it can.
    pub fn hover_refusal(&self, euler: [f64; 3]) -> Option<String> {
        match self {
            Self::TiltQuad(tq) => {
                vehicle::tilt_quad::rotor::hover_at(&tq.params, euler)
                    .err()
                    .map(|(k, r)| {
                        format!(
                            "is an attitude the rotor limits cannot hover at: rotor {} would need spin {:.1} rad/s, eps {:.3} rad, eta {:.3} rad",
                            k + 1,
                            r.spin_radps,
                            r.eps_rad,
                            r.eta_rad
                        )
                    })
            }
            Self::QuadX(_) | Self::QuadPlus(_) => {
                (euler[0].abs() > 1e-9 || euler[1].abs() > 1e-9).then(|| {
                    format!(
                        "is a tilted attitude (roll {}, pitch {} rad): a {} hovers level only",
                        euler[0],
                        euler[1],
                        self.kind().name()
                    )
                })
            }
        }
    }

    /// The rotors' bounds.
    pub fn rotor_limits(&self) -> RotorLimits {
        match self {
            Self::TiltQuad(t) => {
                let p = &t.params;
                RotorLimits {
                    spin_radps: (p.spin_min_radps, p.spin_max_radps),
                    tilts_rad: Some([
                        (p.eps_min_rad, p.eps_max_rad),
                        (p.eta_min_rad, p.eta_max_rad),
                    ]),
                    thrust_n: (0.0, p.kf * p.spin_max_radps * p.spin_max_radps),
                }
            }
            Self::QuadX(q) => {
                let [lo, hi] = q.params.thrust_range_n();
                RotorLimits {
                    spin_radps: (0.0, 0.0),
                    tilts_rad: None,
                    thrust_n: (lo, hi),
                }
            }
            Self::QuadPlus(q) => {
                let w = q.params.speed_max_radps();
                RotorLimits {
                    spin_radps: (0.0, w),
                    tilts_rad: None,
                    thrust_n: (0.0, q.params.k * w * w),
                }
            }
        }
    }

    /// Each rotor's thrust at the rotor state of a truth message.
    pub fn rotor_thrusts(&self, t: &ipc_types::Truth) -> Vec<RotorThrust> {
        match self {
            Self::TiltQuad(tq) => {
                use vehicle::tilt_quad::rotor::{
                    RotorState, arm_vector, rotor_frame, thrust_vector,
                };
                (0..4)
                    .map(|k| {
                        let r = RotorState {
                            spin_radps: t.spin_radps[k],
                            eps_rad: t.tilt_eps_rad[k],
                            eta_rad: t.tilt_eta_rad[k],
                        };
                        let f = rotor_frame(k + 1) * thrust_vector(&tq.params, &r);
                        RotorThrust {
                            at_m: arm_vector(&tq.params, k + 1).into(),
                            force_n: f.into(),
                        }
                    })
                    .collect()
            }
            Self::QuadX(q) => {
                // Seed 002 Fig. 2: rotors at (+-l/sqrt2, +-l/sqrt2), 1 front left, 2 front
                // right, 3 rear right, 4 rear left; thrust along body z.
                let s = q.params.arm_m * std::f64::consts::FRAC_1_SQRT_2;
                let at = [[s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0]];
                (0..4)
                    .map(|k| RotorThrust {
                        at_m: at[k],
                        force_n: [0.0, 0.0, t.rotor_thrust_n[k]],
                    })
                    .collect()
            }
            Self::QuadPlus(q) => (0..4)
                .map(|k| RotorThrust {
                    at_m: vehicle::quad_plus::model::motor_position(&q.params, k).into(),
                    force_n: [0.0, 0.0, q.params.k * t.spin_radps[k] * t.spin_radps[k]],
                })
                .collect(),
        }
    }

    /// One rotor's share of the weight (N): the thrust of each rotor in a level hover.
    pub fn hover_thrust_per_rotor_n(&self) -> f64 {
        match self {
            Self::TiltQuad(t) => t.params.weight_n() / 4.0,
            Self::QuadX(q) => q.params.weight_n() / 4.0,
            Self::QuadPlus(q) => q.params.weight_n() / 4.0,
        }
    }
}

/// One mission item: the output command y_bar from a simulated time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    /// Simulated time from which it holds (ns).
    pub t_ns: u64,
    /// Commanded position (m).
    pub position_m: [f64; 3],
    /// Commanded Euler angles 1-2-3 (rad).
    pub euler_rad: [f64; 3],
    /// Seed 003's square signal for identification (a `quad-plus`): the amplitude (N m) of
    /// a roll torque of 1 s period added to the controller's, `+` for the first half period
    /// from the item's time.
    pub identify_roll_torque_nm: Option<f64>,
    /// Seed 003's manual mode (a `quad-plus`): each motor's 0-100 throttle instead of the
    /// PIDs.
    pub manual_throttle: Option<[f64; 4]>,
}

impl MissionItem {
    /// The identification torque about roll at `t_ns` (N m), 0 without one.
    pub fn identify_torque_nm(&self, t_ns: u64) -> f64 {
        let Some(a) = self.identify_roll_torque_nm else {
            return 0.0;
        };
        let phase = t_ns.saturating_sub(self.t_ns) % 1_000_000_000;
        if phase < 500_000_000 { a } else { -a }
    }
}

/// The step of a mission's attitude reference: the item whose attitude changes most from the
/// one before (seed 003's roll-step experiments), on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeStep {
    /// 0 roll, 1 pitch, 2 yaw.
    pub axis: usize,
    /// When it steps (ns).
    pub at_ns: u64,
    /// When the next item holds (ns), or `u64::MAX`.
    pub until_ns: u64,
    /// The reference before (rad).
    pub from_rad: f64,
    /// ... and after (rad).
    pub to_rad: f64,
}

impl AttitudeStep {
    /// The step of `mission` (sorted by time), if its attitude reference changes.
    pub fn of(mission: &[MissionItem]) -> Option<Self> {
        let mut best: Option<(f64, usize, usize)> = None;
        for k in 1..mission.len() {
            for axis in 0..3 {
                let d = (mission[k].euler_rad[axis] - mission[k - 1].euler_rad[axis]).abs();
                if d > 1e-9 && best.is_none_or(|b| d > b.0) {
                    best = Some((d, k, axis));
                }
            }
        }
        let (_, k, axis) = best?;
        Some(Self {
            axis,
            at_ns: mission[k].t_ns,
            until_ns: mission.get(k + 1).map_or(u64::MAX, |m| m.t_ns),
            from_rad: mission[k - 1].euler_rad[axis],
            to_rad: mission[k].euler_rad[axis],
        })
    }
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

/// `[plant]`: plant options.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantConfig {
    /// First-order spin time constant (s); `None` (the default): the commanded spin applies
    /// at once, as in the paper.
    pub spin_time_constant_s: Option<f64>,
    /// Largest tilt rate (rad/s); `None` (the default): tilts follow the command at once.
    pub tilt_rate_max_radps: Option<f64>,
    /// Realtime only: sleep until this long before each tick's deadline, then spin to it
    /// (us, below 1000): the timer's wakeup latency no longer delays the tick, at the cost
    /// of that much CPU per tick. Default 0 (sleep to the deadline).
    pub deadline_spin_us: u64,
}

/// `[realtime.<service>]`: where and how a service runs in realtime mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeSetting {
    /// The service.
    pub service: ServiceId,
    /// The core it is pinned to.
    pub cpu: Option<usize>,
    /// Its SCHED_FIFO priority.
    pub priority: Option<i32>,
}

/// `[estimator] mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorMode {
    /// The state taken from `plant/truth`.
    Truth,
    /// The complementary and Kalman filters on the simulated sensors (the default).
    #[default]
    Filter,
    /// Seed 003's complementary filter of gyro and accelerometer for roll and pitch, the gyro
    /// for yaw, the range sensor for altitude (a vehicle flown on attitude and altitude).
    Complementary,
}

/// `[expect]`: what the run must show for `launcher start` to exit 0; nothing expected when
/// left out.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct Expectations {
    /// The wayset is reached and held.
    pub reached_wayset: Option<bool>,
    /// ... within this simulated time (`wayset-within-s`, read as ns).
    #[serde(rename = "wayset-within-s", with = "units::opt_seconds")]
    pub wayset_within_ns: Option<u64>,
    /// At most this many actuator commands whose demand left the rotor bounds.
    pub saturated_commands_at_most: Option<u64>,
    /// At most this many ticks at which the plant clamped a command to its bounds.
    pub plant_clamps_at_most: Option<u64>,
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
    pub fallback: Option<faults::ExpectedFallback>,
    /// ... within this time of the first fault's start (`fallback-within-s`, read as ns).
    #[serde(rename = "fallback-within-s", with = "units::opt_seconds")]
    pub fallback_within_ns: Option<u64>,
    /// The true position stays above this corner of a box (m).
    pub envelope_min_position_m: Option<[f64; 3]>,
    /// ... and below this one (m).
    pub envelope_max_position_m: Option<[f64; 3]>,
    /// The true tilt (angle between the body z axis and the vertical) stays below this (rad).
    pub envelope_max_tilt_rad: Option<f64>,
    /// The vehicle comes down on the ground plane z = 0 at most this many times (0: the
    /// flight never touches it).
    pub ground_contacts_at_most: Option<u32>,
    /// The recording closes complete, every topic without a sequence gap but those the
    /// faults made.
    pub recording_complete: Option<bool>,
    /// Exactly this many process restarts happen.
    pub restarts: Option<u32>,
    /// Trajectory tracking: the RMS of the 3D position error over the scoring window is
    /// at most this (m).
    pub tracking_rms_at_most_m: Option<f64>,
    /// ... and its largest value at most this (m).
    pub tracking_max_at_most_m: Option<f64>,
    /// The RMS angle between the true attitude and the reference's (with the drag) over
    /// the scoring window is at most this (rad).
    pub attitude_error_rms_at_most_rad: Option<f64>,
    /// At least this many mixer commands saturate (a scenario made to saturate).
    pub saturated_ticks_at_least: Option<u64>,
    /// The battery's lowest measured voltage is at most this (V): the pack discharged.
    pub battery_min_at_most_v: Option<f64>,
    /// The altitude error at the end of the scoring window is at most this, in magnitude (m).
    pub end_altitude_error_at_most_m: Option<f64>,
    /// The attitude step's steady-state error (over the flight's last 0.5 s) is at most
    /// this, in magnitude (rad).
    pub step_error_at_most_rad: Option<f64>,
    /// Not a key: whether the faults drop messages (a complete recording may then have
    /// sequence gaps), set by validation.
    #[serde(skip)]
    pub gaps_allowed: bool,
}

/// A change of the guidance's solve budget, `[[guidance.budget-changes]]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct BudgetChange {
    /// Simulated time of the change (`t-s`, read as ns).
    #[serde(rename = "t-s", with = "units::seconds")]
    pub t_ns: u64,
    /// The new budget (ms).
    pub budget_ms: f64,
}

/// `[guidance]`: the NMPC guidance of seed 000 section 3, defaults from its section 4.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GuidanceConfig {
    /// Sampling time t_s (`sample-time-s`, read as ns), a whole number of ticks. Default
    /// 0.1 s.
    #[serde(rename = "sample-time-s", with = "units::seconds")]
    pub sample_time_ns: u64,
    /// Horizon N. Default 20.
    pub horizon: usize,
    /// Effort weight rho of (23). Default 0.01.
    pub rho: f64,
    /// Wall-clock budget of one solve (ms). Default 80 (80% of t_s).
    pub budget_ms: f64,
    /// Lockstep delay d from the sample to the plan taking effect (`delay-s`, read as ns),
    /// a whole number of ticks. Default 0 (the paper).
    #[serde(rename = "delay-s", with = "units::seconds")]
    pub delay_ns: u64,
    /// RK4 substeps of the prediction model per sample. Default 10.
    pub substeps: usize,
    /// KKT tolerance. Default 1e-6.
    pub kkt_tol: f64,
    /// Largest SQP iterations per solve. Default 30.
    pub max_iterations: usize,
    /// Lockstep only: the nominal wall cost of one SQP iteration (ms); a lockstep solve may
    /// take budget-ms / lockstep-iteration-ms iterations. Default 4 (an SQP iteration of
    /// scenario A costs ~3 ms on 2 cores: `cargo bench -p guidance --bench closed_loop`).
    pub lockstep_iteration_ms: f64,
    /// Changes of the budget during the run, in time order (for deadline tests).
    pub budget_changes: Vec<BudgetChange>,
    /// L1 weight of the terminal set's slacks (per unit of violation): the exact penalty of
    /// (28). Default 30: above scenario A's terminal multipliers (the largest, of the
    /// position's lower bound in x, is 27.6), so scenario A is the paper's problem exactly
    /// (the same plans as at 1000); a wayset whose multipliers exceed it is met with a small
    /// violation, a farther one flown toward with the least weighted violation the horizon
    /// allows. A larger weight makes the solves toward far waysets slower to converge.
    pub terminal_weight: f64,
    /// The fraction of omega^max the plans leave free (`spin-margin`), for the spin the
    /// 1 kHz loop demands between samples. Default 0.05 (716 rad/s of 754).
    pub spin_margin: f64,
    /// The farthest the NLP's target is put from a vehicle at rest (`reach-m`): a wayset
    /// farther away is aimed at through an intermediate target on the straight line, this
    /// far ahead plus `reach-per-speed-s` times the speed. Default 1.25 m (scenario A's
    /// 1 m step is within reach of the 2 s horizon).
    pub reach_m: f64,
    /// How much farther the intermediate target is put per m/s of speed (s). Default 1 s.
    pub reach_per_speed_s: f64,
    /// Time without an accepted plan (converged or degraded) after which the guidance says
    /// why on its health and marks its plans `no plan`, which the controller does not fly
    /// (it goes down its ladder: the last plan flown, shifted by time, then hold)
    /// (`no-plan-timeout-s`, read as ns). Default 1 s.
    #[serde(rename = "no-plan-timeout-s", with = "units::seconds")]
    pub no_plan_timeout_ns: u64,
    /// `[[guidance.waypoints]]`: waysets flown in order before `[wayset]`, which stays the
    /// end condition.
    pub waypoints: Vec<WaypointItem>,
}

/// `[[guidance.waypoints]]`: one wayset of a route. Half-widths left out are `[wayset]`'s.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct WaypointItem {
    /// Centre position (m).
    pub center_position_m: [f64; 3],
    /// Centre attitude (rad). Default level.
    #[serde(default)]
    pub center_euler_rad: [f64; 3],
    /// Half-widths of the position (m).
    pub half_width_position_m: Option<[f64; 3]>,
    /// Half-widths of the attitude (rad).
    pub half_width_euler_rad: Option<[f64; 3]>,
    /// Half-widths of the velocity (m/s).
    pub half_width_velocity_mps: Option<[f64; 3]>,
    /// Half-widths of the body rates (rad/s).
    pub half_width_body_rates_radps: Option<[f64; 3]>,
    /// Time to stay inside before the next waypoint (`hold-s`). Default 0.
    #[serde(default, rename = "hold-s", with = "units::seconds")]
    pub hold_ns: u64,
    /// Fly through: reached when the position is inside its half-widths, whatever the
    /// velocity and attitude. Default false.
    #[serde(default)]
    pub pass: bool,
}

/// One wayset of the route the guidance flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// The wayset.
    pub wayset: Wayset,
    /// Time to stay inside before the next one.
    pub hold_ns: u64,
    /// Reached on its position alone.
    pub pass: bool,
}

/// Progress along a route of waypoints, by the one rule the guidance (at its samples, on
/// the estimate) and the launcher (every tick, on the truth) both apply: past each waypoint
/// but the last once the state has reached it ([`Waypoint::reached`]) and stayed for its
/// hold time. The last is the end condition, judged apart.
#[derive(Debug, Clone)]
pub struct RouteProgress {
    route: Vec<Waypoint>,
    index: usize,
    /// Since when the state has been at the current waypoint.
    since_ns: Option<u64>,
}

impl RouteProgress {
    /// At the start of `route` (at least one waypoint: [`Scenario::route`]).
    pub fn new(route: Vec<Waypoint>) -> Self {
        assert!(!route.is_empty(), "a route ends in the wayset");
        Self {
            route,
            index: 0,
            since_ns: None,
        }
    }

    /// The waypoints, in order.
    pub fn waypoints(&self) -> &[Waypoint] {
        &self.route
    }

    /// The index of the waypoint flown to.
    pub fn index(&self) -> usize {
        self.index
    }

    /// The waypoint flown to.
    pub fn current(&self) -> &Waypoint {
        &self.route[self.index]
    }

    /// Whether only the last waypoint (the end condition) is left.
    pub fn at_last(&self) -> bool {
        self.index + 1 == self.route.len()
    }

    /// Moves on from state `x` at `t_ns`; the waypoints passed, each with the time the state
    /// reached it.
    pub fn advance(&mut self, t_ns: u64, x: &[f64; 12]) -> Vec<(usize, u64)> {
        let mut passed = Vec::new();
        while !self.at_last() {
            let wp = &self.route[self.index];
            if !wp.reached(x) {
                self.since_ns = None;
                break;
            }
            let since = *self.since_ns.get_or_insert(t_ns);
            if t_ns - since < wp.hold_ns {
                break;
            }
            passed.push((self.index, since));
            self.index += 1;
            self.since_ns = None;
        }
        passed
    }
}

/// The end of a flight, judged tick by tick on the true state: the route's waypoints in
/// order ([`RouteProgress`]), then the wayset held for `[end] hold-s` (a quad-x trajectory's
/// only once its window is over), or the time limit. One rule for the plant, which in lockstep
/// holds after the tick it is met at, so every run of a scenario ends on the same tick and
/// its recording with it, and for the launcher, which judges the flight by it.
#[derive(Debug, Clone)]
pub struct EndCondition {
    /// The route, the wayset last.
    pub route: RouteProgress,
    wayset: Wayset,
    hold_ns: u64,
    time_limit_ns: u64,
    /// A trajectory is scored over its window: the wayset counts only after it.
    window_end_ns: u64,
    /// Since when the state has been in the wayset (the route done), while it is.
    pub entered_ns: Option<u64>,
    /// The wayset was held for the hold time.
    pub reached: bool,
}

/// What one tick did to an [`EndCondition`].
#[derive(Debug, Default, PartialEq)]
pub struct EndTick {
    /// The waypoints passed at this tick, each with the time the state reached it.
    pub passed: Vec<(usize, u64)>,
    /// Once the route is done (and a trajectory's window over): whether the state is in the
    /// wayset; `None` before.
    pub in_wayset: Option<bool>,
    /// The flight ends at this tick: the wayset held, or the time limit.
    pub done: bool,
}

impl EndCondition {
    /// The end condition of `sc`, at the start of the flight.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            route: RouteProgress::new(sc.route()),
            wayset: sc.wayset,
            hold_ns: sc.hold_ns,
            time_limit_ns: sc.time_limit_ns,
            window_end_ns: match (&sc.vehicle, &sc.trajectory) {
                (VehicleConfig::QuadX(_), Some(t)) => t.end_ns(),
                _ => 0,
            },
            entered_ns: None,
            reached: false,
        }
    }

    /// The true state `x` at `t_ns`.
    pub fn tick(&mut self, t_ns: u64, x: &[f64; 12]) -> EndTick {
        let mut out = EndTick {
            done: t_ns >= self.time_limit_ns || self.reached,
            ..EndTick::default()
        };
        if self.reached || t_ns < self.window_end_ns {
            return out;
        }
        out.passed = self.route.advance(t_ns, x);
        if !self.route.at_last() {
            return out;
        }
        out.in_wayset = Some(self.wayset.contains(x));
        if self.wayset.contains(x) {
            let entered = *self.entered_ns.get_or_insert(t_ns);
            if t_ns - entered >= self.hold_ns {
                self.reached = true;
                out.done = true;
            }
        } else {
            self.entered_ns = None;
        }
        out
    }
}

impl Waypoint {
    /// Whether state `x` has reached this waypoint.
    pub fn reached(&self, x: &[f64; 12]) -> bool {
        if self.pass {
            (0..3).all(|k| (x[k] - self.wayset.center[k]).abs() <= self.wayset.half_width[k])
        } else {
            self.wayset.contains(x)
        }
    }
}

impl Default for GuidanceConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl GuidanceConfig {
    /// Seed 000 section 4: t_s = 0.1 s, N = 20, rho = 0.01; budget 80 ms, d = 0.
    pub const fn paper() -> Self {
        Self {
            sample_time_ns: 100_000_000,
            horizon: 20,
            rho: 0.01,
            budget_ms: 80.0,
            delay_ns: 0,
            substeps: 10,
            kkt_tol: 1e-6,
            max_iterations: 30,
            lockstep_iteration_ms: 4.0,
            budget_changes: Vec::new(),
            terminal_weight: 30.0,
            spin_margin: 0.05,
            reach_m: 1.25,
            reach_per_speed_s: 1.0,
            no_plan_timeout_ns: 1_000_000_000,
            waypoints: Vec::new(),
        }
    }

    /// The waysets of `[[guidance.waypoints]]`, with `defaults`' half-widths where an item
    /// leaves them out.
    pub fn waypoints(&self, defaults: &Wayset) -> Vec<Waypoint> {
        let hw = |v: Option<[f64; 3]>, k: usize| {
            v.unwrap_or(std::array::from_fn(|i| defaults.half_width[3 * k + i]))
        };
        self.waypoints
            .iter()
            .map(|w| Waypoint {
                wayset: Wayset {
                    center: validate::cat4(
                        w.center_position_m,
                        w.center_euler_rad,
                        [0.0; 3],
                        [0.0; 3],
                    ),
                    half_width: validate::cat4(
                        hw(w.half_width_position_m, 0),
                        hw(w.half_width_euler_rad, 1),
                        hw(w.half_width_velocity_mps, 2),
                        hw(w.half_width_body_rates_radps, 3),
                    ),
                },
                hold_ns: w.hold_ns,
                pass: w.pass,
            })
            .collect()
    }

    /// The sampling time t_s (s).
    pub fn sample_time_s(&self) -> f64 {
        units::secs(self.sample_time_ns)
    }

    /// The sampling instant after a sample taken at `t_ns`.
    pub fn next_sample_ns(&self, t_ns: u64) -> u64 {
        (t_ns / self.sample_time_ns + 1) * self.sample_time_ns
    }

    /// The sampling instants from `next_ns` (the one due) up to a sample taken at `t_ns`
    /// that had no solve: deadlines missed, counted the same by the guidance and the
    /// launcher.
    pub fn samples_skipped(&self, next_ns: u64, t_ns: u64) -> u64 {
        t_ns.saturating_sub(next_ns) / self.sample_time_ns
    }

    /// The solve budget in force at simulated time `t_ns` (ms).
    pub fn budget_at(&self, t_ns: u64) -> f64 {
        self.budget_changes
            .iter()
            .rev()
            .find(|b| b.t_ns <= t_ns)
            .map_or(self.budget_ms, |b| b.budget_ms)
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
    pub vehicle: VehicleConfig,
    /// Initial state x(t_0), eq. (14).
    pub initial: [f64; 12],
    /// The wayset.
    pub wayset: Wayset,
    /// Time the true state must stay inside the wayset to end the run (ns).
    pub hold_ns: u64,
    /// Largest simulated time of the run (ns).
    pub time_limit_ns: u64,
    /// The mission, sorted by time.
    pub mission: Vec<MissionItem>,
    /// Plant options.
    pub plant: PlantConfig,
    /// Estimator mode.
    pub estimator: EstimatorMode,
    /// Mode `complementary`: the blend's time constant (s).
    pub complementary_tau_s: f64,
    /// The estimator's filter gains (mode `filter`).
    pub filter: sensors::FilterConfig,
    /// The simulated sensors.
    pub sensors: sensors::SensorConfig,
    /// Injected faults, in file order.
    pub faults: Vec<faults::Fault>,
    /// Services restarted when their process exits, with their largest number of restarts.
    pub restart: std::collections::BTreeMap<ServiceId, u32>,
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
    /// The reference trajectory, for a trajectory-tracking vehicle (`quad-x`).
    pub trajectory: Option<quad_x::TrajectoryConfig>,
    /// The Zenoh bridge, when the run carries topics to or from other hosts.
    pub bridge: Option<BridgeConfig>,
}

/// `[bridge]`: what the run's bridge carries between its shared memory and Zenoh.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BridgeConfig {
    /// Topics to Zenoh.
    pub export: Vec<ipc_types::Topic>,
    /// Topics from Zenoh.
    pub import: Vec<ipc_types::Topic>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Simulated time starts once every exported topic has a subscriber on Zenoh.
    pub wait_for_subscribers: bool,
}

impl Scenario {
    /// The sensor faults, for the plant's sensor models.
    pub fn sensor_faults(&self) -> Vec<sensors::SensorFault> {
        self.faults
            .iter()
            .filter_map(faults::Fault::as_sensor)
            .collect()
    }

    /// What the guidance flies to, in order: its waypoints, then `[wayset]`, the end
    /// condition (held for `[end] hold-s`, which the launcher judges).
    pub fn route(&self) -> Vec<Waypoint> {
        let mut route = self
            .guidance
            .as_ref()
            .map(|g| g.waypoints(&self.wayset))
            .unwrap_or_default();
        route.push(Waypoint {
            wayset: self.wayset,
            hold_ns: 0,
            pass: false,
        });
        route
    }

    /// The largest simulated time of the run (s).
    pub fn time_limit_s(&self) -> f64 {
        units::secs(self.time_limit_ns)
    }

    /// Reads and validates a scenario file (its `extends` chain resolved).
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::from_table(path, file::read(path)?)
    }

    /// Parses and validates scenario text; `path` names it in errors and anchors `extends`.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ScenarioError> {
        Self::from_table(path, file::resolve(path, text)?)
    }

    /// Validates a resolved TOML table; `path` names it in errors.
    pub fn from_table(path: &Path, table: toml::Table) -> Result<Self, ScenarioError> {
        validate::validate(path, raw::parse(path, table)?)
    }
}

/// The scenario of `path` as one TOML text, its `extends` chain resolved: what
/// `launcher check --print` shows, what a recording stores, and what derived scenarios
/// (the timing run's, the fault table's clean twin) start from.
pub fn resolved_text(path: &Path) -> Result<String, ScenarioError> {
    let table = file::read(path)?;
    toml::to_string(&table).map_err(|e| ScenarioError::Parse {
        file: path.into(),
        key: "(file)".into(),
        reason: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A route worked by hand: a waypoint held for 0.2 s, one flown through (`pass`), then
    /// the wayset. State x = (position, attitude, velocity, body rates).
    #[test]
    fn a_route_holds_where_it_must_and_flies_through_where_it_may() {
        let at = |p: [f64; 3], v: f64| {
            let mut x = [0.0; 12];
            x[..3].copy_from_slice(&p);
            x[6] = v;
            x
        };
        let box_at = |p: [f64; 3]| Wayset {
            center: at(p, 0.0),
            half_width: [
                0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
            ],
        };
        let ms = 1_000_000u64;
        let mut r = RouteProgress::new(vec![
            Waypoint {
                wayset: box_at([1.0, 0.0, 1.0]),
                hold_ns: 200 * ms,
                pass: false,
            },
            Waypoint {
                wayset: box_at([2.0, 0.0, 1.0]),
                hold_ns: 0,
                pass: true,
            },
            Waypoint {
                wayset: box_at([3.0, 0.0, 1.0]),
                hold_ns: 0,
                pass: false,
            },
        ]);
        // At the first waypoint's position, too fast for its velocity half-width: not there.
        assert!(r.advance(0, &at([1.0, 0.0, 1.0], 0.5)).is_empty());
        // Inside from 1 s: held until 1.2 s, then passed, reached at 1 s.
        assert!(r.advance(1000 * ms, &at([1.0, 0.0, 1.0], 0.0)).is_empty());
        assert!(r.advance(1150 * ms, &at([1.02, 0.0, 1.0], 0.0)).is_empty());
        // Out for a tick: the hold starts again.
        assert!(r.advance(1160 * ms, &at([1.2, 0.0, 1.0], 0.0)).is_empty());
        assert!(r.advance(1170 * ms, &at([1.0, 0.0, 1.0], 0.0)).is_empty());
        assert!(r.advance(1369 * ms, &at([1.0, 0.0, 1.0], 0.0)).is_empty());
        assert_eq!(
            r.advance(1370 * ms, &at([1.0, 0.0, 1.0], 0.0)),
            vec![(0, 1170 * ms)]
        );
        assert_eq!(r.index(), 1);
        // The second is flown through: its position at 2 m/s reaches it, without a hold.
        assert_eq!(
            r.advance(2000 * ms, &at([2.0, 0.0, 1.0], 2.0)),
            vec![(1, 2000 * ms)]
        );
        // The wayset is the end condition's: the route stops before it.
        assert!(r.at_last());
        assert!(r.advance(3000 * ms, &at([3.0, 0.0, 1.0], 0.0)).is_empty());
        assert_eq!(r.index(), 2);
        // Without `pass`, the same fly-through does not reach the second.
        let mut strict = RouteProgress::new(vec![
            Waypoint {
                wayset: box_at([2.0, 0.0, 1.0]),
                hold_ns: 0,
                pass: false,
            },
            Waypoint {
                wayset: box_at([3.0, 0.0, 1.0]),
                hold_ns: 0,
                pass: false,
            },
        ]);
        assert!(strict.advance(0, &at([2.0, 0.0, 1.0], 2.0)).is_empty());
    }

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

    /// paper-b's end: the wayset (x = 1, z = 1 m, +-5 cm) held 0.5 s, or 10 s. By hand, ticks
    /// of 1 ms: in at 1.000 s, out at 1.200 s (the hold starts over), in again at 1.300 s,
    /// held from then: the flight ends at 1.800 s exactly; a flight that never gets there ends
    /// at the time limit.
    #[test]
    fn the_end_condition_is_the_wayset_held_or_the_time_limit() {
        let sc = Scenario::load(&scenarios_dir().join("paper-b.toml")).expect("paper-b");
        let (inside, outside) = (
            [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1.2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
        let mut end = EndCondition::new(&sc);
        let mut done_at = None;
        for ms in 0..3000u64 {
            let x = match ms {
                1000..1200 | 1300.. => &inside,
                _ => &outside,
            };
            let tick = end.tick(ms * 1_000_000, x);
            assert_eq!(tick.in_wayset, Some(std::ptr::eq(x, &inside)));
            if tick.done {
                done_at = Some(ms);
                break;
            }
        }
        assert_eq!(done_at, Some(1800));
        assert!(end.reached);
        assert_eq!(end.entered_ns, Some(1_300_000_000));
        let mut never = EndCondition::new(&sc);
        assert!(!never.tick(9_999_000_000, &outside).done);
        let last = never.tick(10_000_000_000, &outside);
        assert!(last.done && !never.reached);
    }

    fn err(text: &str) -> ScenarioError {
        Scenario::parse(Path::new("test.toml"), text).expect_err("must be refused")
    }

    #[test]
    fn the_bridge_table_is_checked_and_all_expands_to_the_run_s_topics() {
        use ipc_types::Topic;
        let with = |table: &str| format!("{}\n[bridge]\n{table}\n", base());
        let sc = Scenario::parse(
            Path::new("test.toml"),
            &with("export = [\"all\"]\nimport = [\"guidance/plan\"]\nlisten = [\"tcp/127.0.0.1:7447\"]"),
        )
        .expect("valid");
        let b = sc.bridge.expect("a bridge");
        assert_eq!(b.import, vec![Topic::GuidancePlan]);
        // Every topic of paper-b's run (a tilt-quad without guidance), but what is imported,
        // the bridge's own health and the recorder's, the guidance's and what a tilt-quad has
        // not (a battery, a reference).
        assert_eq!(b.export[0], Topic::PlantTruth);
        assert!(!b.export.contains(&Topic::GuidancePlan));
        assert!(!b.export.contains(&Topic::PlantBattery));
        assert!(!b.export.contains(&Topic::Health(ServiceId::Bridge)));
        assert!(!b.export.contains(&Topic::Health(ServiceId::Guidance)));
        assert!(b.export.contains(&Topic::Health(ServiceId::Mixer)));
        assert_eq!(b.export.len(), 13 + 4, "{:?}", b.export);
        for (table, key, says) in [
            (
                "export = [\"plant/lidar\"]",
                "bridge.export[0]",
                "no topic of the stack",
            ),
            (
                "import = [\"plant/battery\"]",
                "bridge.import[0]",
                "has no plant/battery",
            ),
            (
                "export = [\"plant/truth\"]\nimport = [\"plant/truth\"]",
                "bridge.import",
                "one way",
            ),
            (
                "connect = [\"10.0.0.2:7447\"]",
                "bridge.connect[0]",
                "not a Zenoh endpoint",
            ),
            (
                "wait-for-subscribers = true",
                "bridge.wait-for-subscribers",
                "exports none",
            ),
            ("exports = []", "bridge.exports", "unknown field"),
        ] {
            let e = err(&with(table));
            assert_eq!(e.key(), Some(key), "{table}: {e}");
            assert!(e.to_string().contains(says), "{table}: {e}");
        }
        // Link faults are wall time: realtime only.
        let e = err(&format!(
            "{}\n[[faults]]\nkind = \"link-cut\"\nat-s = 1.0\nduration-s = 1.0\n",
            base()
        ));
        assert_eq!(e.key(), Some("faults[0].kind"), "{e}");
        assert!(e.to_string().contains("realtime"), "{e}");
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
                "whole number of 1 ms ticks",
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
                "unknown field",
            ),
            (
                "[[faults]]\nkind = \"topic-drop\"\ntopic = \"plant/imu\"\nat-s = 1.0\nduration-s = 1.0\n",
                "faults[0].topic",
                "sensor-*",
            ),
            (
                "[[faults]]\nkind = \"topic-drop\"\ntopic = \"controller/wrench\"\nat-s = 1.0\n",
                "faults[0].duration-s",
                "missing field",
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
                "[[faults]]\nkind = \"topic-pause\"\ntopic = \"mixer/actuators\"\nat-s = 1.0\nduration-s = 1.0\npause-s = 0.5\n",
                "faults[0].pause-s",
                "[0, 0.1]",
            ),
            (
                "[[faults]]\nkind = \"topic-pause\"\ntopic = \"plant/truth\"\nat-s = 1.0\nduration-s = 1.0\npause-s = 0.01\n",
                "faults[0].topic",
                "sensor-*",
            ),
            (
                "[[mission]]\nt-s = 50.0\nposition-m = [0.0, 0.0, 1.0]\nmanual-throttle = [50.0, 50.0, 50.0, 120.0]\n",
                "mission[1].manual-throttle",
                "[0, 100]",
            ),
            (
                "[[mission]]\nt-s = 50.0\nposition-m = [0.0, 0.0, 1.0]\nmanual-throttle = [50.0, 50.0, 50.0, 50.0]\n",
                "mission[1].manual-throttle",
                "quad-plus",
            ),
            (
                "[[mission]]\nt-s = 50.0\nposition-m = [0.0, 0.0, 1.0]\nidentify-roll-torque-nm = 0.05\n",
                "mission[1].identify-roll-torque-nm",
                "quad-plus",
            ),
            (
                "[[faults]]\nkind = \"commander-silence\"\nat-s = 1.0\n",
                "faults[0].kind",
                "commander-check-timeout-s",
            ),
            (
                "[mixer]\ncommander-check-timeout-s = 0.05\n",
                "mixer.commander-check-timeout-s",
                "two of the commander's check periods",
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
                "unknown field",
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
        assert_eq!(s.restart.get(&ServiceId::Controller), Some(&3));
        assert_eq!(s.fallbacks.mixer_failsafe, faults::MixerFailsafe::Descend);
        assert_eq!(s.fallbacks.link_timeout_ns, 30_000_000);
        assert_eq!(s.fallbacks.rotor_fault_spin_radps, 30.0);
        assert_eq!(s.fallbacks.rotor_fault_ns, 20_000_000);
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
            start_ns: 300_000_000,
            duration_ns: Some(100_000_000),
            kind: faults::FaultKind::TopicDrop {
                topic: ipc_types::Topic::ControllerWrench,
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
            start_ns: 1_000_000_000,
            duration_ns: Some(2_000_000_000),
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

    /// Every value of every shipped scenario, replaced in turn by NaN, infinities, huge,
    /// tiny, zero and negative numbers and a value of the wrong type: each mutant is
    /// refused naming the key (or a key of the same table, or the one it is checked
    /// against), or it validates into a scenario whose every number is finite.
    #[test]
    fn mutated_scenarios_are_refused_by_key_or_stay_finite() {
        use toml::Value;
        fn leaves(v: &Value, key: String, out: &mut Vec<(String, Vec<Leaf>)>, path: Vec<Leaf>) {
            match v {
                Value::Table(t) => {
                    for (k, v) in t {
                        let mut p = path.clone();
                        p.push(Leaf::Key(k.clone()));
                        let key = if key.is_empty() {
                            k.clone()
                        } else {
                            format!("{key}.{k}")
                        };
                        leaves(v, key, out, p);
                    }
                }
                Value::Array(a) if a.iter().all(Value::is_table) => {
                    for (i, v) in a.iter().enumerate() {
                        let mut p = path.clone();
                        p.push(Leaf::Index(i));
                        leaves(v, format!("{key}[{i}]"), out, p);
                    }
                }
                Value::Array(a) => {
                    for i in 0..a.len() {
                        let mut p = path.clone();
                        p.push(Leaf::Index(i));
                        out.push((key.clone(), p));
                    }
                }
                _ => out.push((key, path)),
            }
        }
        #[derive(Clone)]
        enum Leaf {
            Key(String),
            Index(usize),
        }
        fn at<'a>(v: &'a mut Value, path: &[Leaf]) -> &'a mut Value {
            path.iter().fold(v, |v, l| match (l, v) {
                (Leaf::Key(k), Value::Table(t)) => t.get_mut(k).expect("key"),
                (Leaf::Index(i), Value::Array(a)) => &mut a[*i],
                _ => panic!("path"),
            })
        }
        // Checks against another table's value.
        const CROSS: [(&str, &str); 3] = [
            ("sensors.mocap.rate-hz", "estimator.attitude-gain-per-s"),
            (
                "estimator.attitude-gain-per-s",
                "estimator.attitude-gain-per-s",
            ),
            ("guidance.sample-time-s", "guidance.delay-s"),
        ];
        let table_of = |k: &str| -> String {
            match k.rfind('.') {
                Some(i) => k[..i].to_string(),
                None => k.to_string(),
            }
        };
        let mut files = Vec::new();
        for dir in [scenarios_dir(), scenarios_dir().join("faults")] {
            for e in std::fs::read_dir(&dir).expect("scenarios/") {
                let p = e.expect("entry").path();
                if p.extension().is_some_and(|x| x == "toml") {
                    files.push(p);
                }
            }
        }
        files.sort();
        let values = [
            Value::Float(f64::NAN),
            Value::Float(f64::INFINITY),
            Value::Float(f64::NEG_INFINITY),
            Value::Float(1e308),
            Value::Float(-1e308),
            Value::Float(1e-320),
            Value::Float(0.0),
            Value::Float(-1.0),
            Value::Integer(i64::MAX),
            Value::Integer(-1),
            Value::String("x".into()),
            Value::Boolean(true),
        ];
        let (mut refused, mut finite) = (0, 0);
        for path in &files {
            let base = Value::Table(file::read(path).expect("readable"));
            let mut found = Vec::new();
            leaves(&base, String::new(), &mut found, Vec::new());
            for (key, leaf) in &found {
                for value in &values {
                    let mut m = base.clone();
                    let slot = at(&mut m, leaf);
                    if std::mem::discriminant(slot) == std::mem::discriminant(value)
                        && !matches!(value, Value::Float(_) | Value::Integer(_))
                    {
                        continue;
                    }
                    *slot = value.clone();
                    let Value::Table(t) = m else { unreachable!() };
                    let case = format!("{}: {key} = {value}", path.display());
                    match Scenario::from_table(path, t) {
                        Err(e) => {
                            let k = e.key().expect("a key").to_string();
                            let related = k == *key
                                || table_of(&k) == table_of(key)
                                || k.starts_with(&format!("{key}."))
                                || CROSS.iter().any(|(a, b)| a == key && *b == k)
                                // The vehicle decides which wayset attitudes it can hover at.
                                || (key.starts_with("vehicle.") && k.ends_with("center-euler-rad"))
                                // A quad-x's trajectory is checked against the vehicle (section
                                // 5.1) and starts at the initial position; its LQR and its hover
                                // at the empty battery's voltage depend on the vehicle's numbers.
                                || (key.starts_with("vehicle.")
                                    && ["trajectory", "vehicle.", "controller."].iter().any(|t| k.starts_with(t)))
                                || (key.starts_with("initial.") && k.starts_with("trajectory"))
                                || (key.starts_with("trajectory") && k.starts_with("trajectory"));
                            assert!(related, "{case}: refused on {k}: {e}");
                            refused += 1;
                        }
                        Ok(sc) => {
                            let text = format!("{sc:?}");
                            assert!(
                                !text.contains("NaN") && !text.contains("inf"),
                                "{case}: accepted with a non-finite value"
                            );
                            let extreme = matches!(value, Value::Float(v) if !v.is_finite() || v.abs() > 1e300)
                                || matches!(value, Value::Integer(i64::MAX));
                            assert!(!extreme || key == "run.seed", "{case}: accepted");
                            finite += 1;
                        }
                    }
                }
            }
        }
        eprintln!("{refused} refused, {finite} finite");
        // Today's shipped files and values give 38,306 refusals and 4,822 finite values: far
        // fewer means keys or files went untried.
        assert!(
            refused > 30_000 && finite > 4_000,
            "{refused} refused, {finite} finite"
        );
    }
}
