//! [`Scenario`]: a whole scenario, typed and validated, and how it is loaded.

use crate::{
    BridgeConfig, EndCondition, EstimatorMode, Expectations, GuidanceConfig, MissionItem,
    PlantConfig, RealtimeSetting, ServiceId, TimeMode, VehicleConfig, Waypoint, Wayset, faults,
    quad_x, sensors, units,
};
use std::path::PathBuf;
use vehicle::tilt_quad::Gains;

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
    /// The vehicle: the airframe the plant flies (`[vehicle]`, the truth).
    pub vehicle: VehicleConfig,
    /// The vehicle as the services believe it: the controller, the mixer, the guidance, the
    /// estimator and the ground-station endpoints fly on it. `[vehicle]` with `[model]`'s keys
    /// laid over it; the vehicle itself without a `[model]`.
    pub model: VehicleConfig,
    /// The dotted keys `[model]` sets (`mass-kg`, `battery.k1v`), none without one.
    pub model_keys: Vec<String>,
    /// Initial state x(t_0), eq. (14).
    pub initial: [f64; 12],
    /// A ground start (`[initial] on-ground`): at rest on the ground, motors stopped.
    pub on_ground: bool,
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
    /// Mode `complementary`: the IMU calibration at rest before the flight (ns), 0 for none.
    pub calibration_ns: u64,
    /// The estimator's filter gains (mode `filter`).
    pub filter: sensors::FilterConfig,
    /// The simulated sensors.
    pub sensors: sensors::SensorConfig,
    /// Injected faults, in file order.
    pub faults: Vec<faults::Fault>,
    /// Services played by other programs (`[external.<service>]`): the command of each.
    pub external: std::collections::BTreeMap<ServiceId, Vec<String>>,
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
    /// The MAVLink endpoint, when the run has one.
    pub mavlink: Option<crate::mavlink::MavlinkConfig>,
    /// Who may command the run besides its mission, and how the commander flies their
    /// requests (`[commander]`; its defaults without one).
    pub commander: crate::commander::CommanderConfig,
    /// The load-cell experiment (`[load-cell]`): the body held, one rotor on the cell.
    pub load_cell: Option<crate::load_cell::LoadCellConfig>,
}

impl Scenario {
    /// Whether the run publishes topic `t`: the vehicle's ([`VehicleConfig::has_topic`]),
    /// and `plant/load-cell` in a load-cell experiment.
    pub fn has_topic(&self, t: ipc_types::Topic) -> bool {
        match t {
            ipc_types::Topic::PlantLoadCell => self.load_cell.is_some(),
            t => self.vehicle.has_topic(t),
        }
    }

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

    /// How the flight ends: the route, the wayset held, the time limit (the rule the plant
    /// and the launcher judge by), at the start of the flight.
    pub fn end_condition(&self) -> EndCondition {
        let window_end_ns = match (&self.vehicle, &self.trajectory) {
            (VehicleConfig::QuadX(_), Some(t)) => t.end_ns(),
            _ => 0,
        };
        EndCondition::new(
            self.route(),
            self.wayset,
            self.hold_ns,
            self.time_limit_ns,
            window_end_ns,
        )
    }
}
