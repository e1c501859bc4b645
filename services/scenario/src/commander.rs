//! `[commander]`: who may command a run besides its mission, and what the commander does
//! with their requests (take-off altitude, speeds, the link-lost failsafe).

use crate::ScenarioError;
use crate::check::Checker;
use serde::Deserialize;

/// `[commander]` as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawCommander {
    /// The sources that may take command from the mission: `["mavlink"]`. Default: the
    /// ground link when the run has one (`[mavlink]` or `launcher start --mavlink`).
    pub accept: Option<Vec<String>>,
    /// The altitude a take-off without one climbs to (m above the start). Default 1.0.
    pub takeoff_altitude_m: Option<f64>,
    /// The climb speed of a take-off (m/s). Default 0.5.
    pub climb_speed_mps: Option<f64>,
    /// The descent speed of a landing (m/s). Default 0.3.
    pub descent_speed_mps: Option<f64>,
    /// The largest speed to a commanded position and of a return (m/s). Default 1.0.
    pub speed_mps: Option<f64>,
    /// The commanding source's link is lost once its newest heartbeat is older than this
    /// (s, simulated time). Default 3.0 (seed 003 checks every 5 data sets; MAVLink
    /// ground stations beat at 1 Hz).
    pub link_timeout_s: Option<f64>,
    /// What the vehicle does when the link is lost in the air: `"land"` (default),
    /// `"hold"`, `"return"` or `"motors-off"` (seed 003's failsafe).
    pub link_lost: Option<String>,
    /// The geofence, a box of the ground frame: its lowest corner (m). With
    /// `geofence-max-m`; none when left out.
    pub geofence_min_m: Option<[f64; 3]>,
    /// Its highest corner (m).
    pub geofence_max_m: Option<[f64; 3]>,
    /// What the vehicle does when it leaves the box: `"hold"` (default), `"land"`,
    /// `"return"` or `"motors-off"`. Targets outside it are refused.
    pub geofence_action: Option<String>,
    /// An uploaded mission's waypoint is reached within this distance (m). Default 0.15.
    pub acceptance_radius_m: Option<f64>,
}

/// A failsafe's action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailsafeAction {
    /// Land where the vehicle is.
    Land,
    /// Hold the position.
    Hold,
    /// Return to the launch position, then land.
    Return,
    /// Every motor off at once.
    MotorsOff,
}

impl FailsafeAction {
    /// Every action, with its name in scenario files.
    pub const ALL: [(&str, Self); 4] = [
        ("land", Self::Land),
        ("hold", Self::Hold),
        ("return", Self::Return),
        ("motors-off", Self::MotorsOff),
    ];

    /// The name in scenario files.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, a)| *a == self)
            .map_or("", |(n, _)| n)
    }
}

/// A source other than the mission that may command a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandSource {
    /// The ground link (the `mavlink` service).
    Mavlink,
    /// A ROS 2 peer's goals (`[bridge.ros2]`).
    Ros2,
    /// A Foxglove client of the live view (`launcher start --live`): the poses its 3D panel
    /// publishes. Never a default: a scenario names it.
    Foxglove,
}

impl CommandSource {
    /// Every source, with its name.
    pub const ALL: [(&str, Self); 3] = [
        ("mavlink", Self::Mavlink),
        ("ros2", Self::Ros2),
        ("foxglove", Self::Foxglove),
    ];

    /// Its number on the wire, `ipc_types::command_source`.
    pub fn wire(self) -> u32 {
        match self {
            Self::Mavlink => ipc_types::command_source::MAVLINK,
            Self::Ros2 => ipc_types::command_source::ROS2,
            Self::Foxglove => ipc_types::command_source::FOXGLOVE,
        }
    }
}

/// `[commander]` checked.
#[derive(Debug, Clone, PartialEq)]
pub struct CommanderConfig {
    /// The sources that may take command.
    pub accept: Vec<CommandSource>,
    /// Take-off altitude (m).
    pub takeoff_altitude_m: f64,
    /// Climb speed (m/s).
    pub climb_speed_mps: f64,
    /// Descent speed (m/s).
    pub descent_speed_mps: f64,
    /// Speed to a position (m/s).
    pub speed_mps: f64,
    /// Link timeout (ns).
    pub link_timeout_ns: u64,
    /// The link-lost failsafe.
    pub link_lost: FailsafeAction,
    /// The geofence (lowest and highest corner, m) and its action.
    pub geofence: Option<([f64; 3], [f64; 3], FailsafeAction)>,
    /// A waypoint's acceptance radius (m).
    pub acceptance_radius_m: f64,
}

impl Default for CommanderConfig {
    fn default() -> Self {
        Self {
            accept: Vec::new(),
            takeoff_altitude_m: 1.0,
            climb_speed_mps: 0.5,
            descent_speed_mps: 0.3,
            speed_mps: 1.0,
            link_timeout_ns: 3_000_000_000,
            link_lost: FailsafeAction::Land,
            geofence: None,
            acceptance_radius_m: 0.15,
        }
    }
}

/// Checks `[commander]`; `ground_link` is whether the run has a MAVLink endpoint and
/// `ros2` whether it takes goals from ROS 2 (`[bridge.ros2]`): the default `accept` is
/// each of those.
pub(crate) fn validate(
    c: &Checker,
    r: RawCommander,
    ground_link: bool,
    ros2: bool,
) -> Result<CommanderConfig, ScenarioError> {
    let mut m = CommanderConfig::default();
    match &r.accept {
        None => {
            if ground_link {
                m.accept.push(CommandSource::Mavlink);
            }
            if ros2 {
                m.accept.push(CommandSource::Ros2);
            }
        }
        Some(names) => {
            for (i, n) in names.iter().enumerate() {
                let key = format!("commander.accept[{i}]");
                let Some((_, s)) = CommandSource::ALL.iter().find(|(name, _)| name == n) else {
                    return Err(c.fail(
                        &key,
                        format!(
                            "'{n}' is no command source (one of: {})",
                            CommandSource::ALL.map(|s| s.0).join(", ")
                        ),
                    ));
                };
                if *s == CommandSource::Mavlink && !ground_link {
                    return Err(c.fail(
                        &key,
                        "the run has no MAVLink endpoint ([mavlink] or launcher start --mavlink)",
                    ));
                }
                if *s == CommandSource::Ros2 && !ros2 {
                    return Err(c.fail(
                        &key,
                        "the run takes no goals from ROS 2 ([bridge.ros2] with goals = true)",
                    ));
                }
                if !m.accept.contains(s) {
                    m.accept.push(*s);
                }
            }
        }
    }
    if let Some(v) = r.takeoff_altitude_m {
        c.positive("commander.takeoff-altitude-m", &[v], 100.0)?;
        m.takeoff_altitude_m = v;
    }
    if let Some(v) = r.climb_speed_mps {
        c.positive("commander.climb-speed-mps", &[v], 20.0)?;
        m.climb_speed_mps = v;
    }
    if let Some(v) = r.descent_speed_mps {
        c.positive("commander.descent-speed-mps", &[v], 20.0)?;
        m.descent_speed_mps = v;
    }
    if let Some(v) = r.speed_mps {
        c.positive("commander.speed-mps", &[v], 50.0)?;
        m.speed_mps = v;
    }
    if let Some(v) = r.acceptance_radius_m {
        c.positive("commander.acceptance-radius-m", &[v], 100.0)?;
        m.acceptance_radius_m = v;
    }
    if let Some(v) = r.link_timeout_s {
        c.positive("commander.link-timeout-s", &[v], 3600.0)?;
        m.link_timeout_ns = (v * 1e9).round() as u64;
    }
    let action = |key: &str, a: &str| {
        FailsafeAction::ALL
            .iter()
            .find(|(n, _)| *n == a)
            .map(|(_, a)| *a)
            .ok_or_else(|| {
                c.fail(
                    key,
                    format!(
                        "'{a}' is no failsafe action (one of: {})",
                        FailsafeAction::ALL.map(|s| s.0).join(", ")
                    ),
                )
            })
    };
    if let Some(a) = &r.link_lost {
        m.link_lost = action("commander.link-lost", a)?;
    }
    match (r.geofence_min_m, r.geofence_max_m) {
        (None, None) => {
            if r.geofence_action.is_some() {
                return Err(c.fail(
                    "commander.geofence-action",
                    "no geofence: give geofence-min-m and geofence-max-m",
                ));
            }
        }
        (Some(lo), Some(hi)) => {
            c.within("commander.geofence-min-m", &lo, -1e4, 1e4)?;
            c.within("commander.geofence-max-m", &hi, -1e4, 1e4)?;
            if let Some(i) = (0..3).find(|&i| lo[i] >= hi[i]) {
                return Err(c.fail(
                    &format!("commander.geofence-max-m[{i}]"),
                    format!("{} is not above geofence-min-m[{i}] = {}", hi[i], lo[i]),
                ));
            }
            let a = match &r.geofence_action {
                Some(a) => action("commander.geofence-action", a)?,
                None => FailsafeAction::Hold,
            };
            m.geofence = Some((lo, hi, a));
        }
        (Some(_), None) => {
            return Err(c.fail(
                "commander.geofence-max-m",
                "missing: the box needs both corners",
            ));
        }
        (None, Some(_)) => {
            return Err(c.fail(
                "commander.geofence-min-m",
                "missing: the box needs both corners",
            ));
        }
    }
    Ok(m)
}

/// A parameter's type on the wire: PX4 sends integers bytewise in PARAM_VALUE's float.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    /// A 32-bit float.
    Real32,
    /// A 32-bit integer (an enumeration).
    Int32,
}

/// The commander's parameters as a ground station lists, reads and sets them, under PX4's
/// names (so QGroundControl and MAVSDK find theirs, `MIS_TAKEOFF_ALT` for MAVSDK's
/// `set_takeoff_altitude`), in this order.
pub const PARAMS: [(&str, ParamType); 8] = [
    ("MIS_TAKEOFF_ALT", ParamType::Real32),
    ("MPC_Z_VEL_MAX_UP", ParamType::Real32),
    ("MPC_LAND_SPEED", ParamType::Real32),
    ("MPC_XY_CRUISE", ParamType::Real32),
    ("COM_DL_LOSS_T", ParamType::Real32),
    ("NAV_DLL_ACT", ParamType::Int32),
    ("GF_ACTION", ParamType::Int32),
    ("NAV_ACC_RAD", ParamType::Real32),
];

/// PX4's numbers of the link-lost actions (`NAV_DLL_ACT`) and of the geofence's
/// (`GF_ACTION`).
const NAV_DLL_ACT: [(i32, FailsafeAction); 4] = [
    (1, FailsafeAction::Hold),
    (2, FailsafeAction::Return),
    (3, FailsafeAction::Land),
    (5, FailsafeAction::MotorsOff),
];
const GF_ACTION: [(i32, FailsafeAction); 4] = [
    (2, FailsafeAction::Hold),
    (3, FailsafeAction::Return),
    (4, FailsafeAction::MotorsOff),
    (5, FailsafeAction::Land),
];

fn number_of(table: &[(i32, FailsafeAction)], a: FailsafeAction) -> f64 {
    table
        .iter()
        .find(|(_, x)| *x == a)
        .map_or(0.0, |(n, _)| *n as f64)
}

fn action_of(table: &[(i32, FailsafeAction)], v: f64) -> Option<FailsafeAction> {
    table.iter().find(|(n, _)| *n as f64 == v).map(|(_, a)| *a)
}

impl CommanderConfig {
    /// Parameter `i` of [`PARAMS`] (an integer's as its number), or `None` past the table.
    pub fn param(&self, i: usize) -> Option<f64> {
        Some(match i {
            0 => self.takeoff_altitude_m,
            1 => self.climb_speed_mps,
            2 => self.descent_speed_mps,
            3 => self.speed_mps,
            4 => self.link_timeout_ns as f64 * 1e-9,
            5 => number_of(&NAV_DLL_ACT, self.link_lost),
            6 => self.geofence.map_or(0.0, |g| number_of(&GF_ACTION, g.2)),
            7 => self.acceptance_radius_m,
            _ => return None,
        })
    }

    /// Sets parameter `i` of [`PARAMS`] to `v`, in the ranges a scenario file allows; Err
    /// says why not.
    pub fn set_param(&mut self, i: usize, v: f64) -> Result<(), String> {
        let name = PARAMS.get(i).map_or("?", |p| p.0);
        let positive = |hi: f64| {
            (v.is_finite() && v > 0.0 && v <= hi)
                .then_some(v)
                .ok_or_else(|| format!("{name} = {v}: not in (0, {hi}]"))
        };
        let choice = |table: &[(i32, FailsafeAction)]| {
            action_of(table, v).ok_or_else(|| {
                format!(
                    "{name} = {v}: not one of {:?}",
                    table.iter().map(|(n, _)| *n).collect::<Vec<_>>()
                )
            })
        };
        match i {
            0 => self.takeoff_altitude_m = positive(100.0)?,
            1 => self.climb_speed_mps = positive(20.0)?,
            2 => self.descent_speed_mps = positive(20.0)?,
            3 => self.speed_mps = positive(50.0)?,
            4 => self.link_timeout_ns = (positive(3600.0)? * 1e9).round() as u64,
            5 => self.link_lost = choice(&NAV_DLL_ACT)?,
            6 => {
                let a = choice(&GF_ACTION)?;
                match &mut self.geofence {
                    Some(g) => g.2 = a,
                    None => return Err(format!("{name}: the run has no geofence")),
                }
            }
            7 => self.acceptance_radius_m = positive(100.0)?,
            _ => return Err(format!("no parameter {i}")),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every parameter reads back what was set; out of range or not a choice, refused and
    /// unchanged.
    #[test]
    fn parameters_read_back_what_was_set() {
        let mut c = CommanderConfig::default();
        for (i, v) in [
            (0, 1.5),
            (1, 0.8),
            (2, 0.2),
            (3, 2.0),
            (4, 5.0),
            (5, 2.0),
            (7, 0.3),
        ] {
            c.set_param(i, v).expect("in range");
            assert_eq!(c.param(i), Some(v), "{}", PARAMS[i].0);
        }
        assert_eq!(c.link_lost, FailsafeAction::Return);
        assert_eq!(c.link_timeout_ns, 5_000_000_000);
        for (i, v) in [
            (0, 0.0),
            (0, f64::NAN),
            (1, 21.0),
            (5, 4.0),
            (6, 2.0),
            (7, -1.0),
            (8, 1.0),
        ] {
            let before = c.param(i);
            assert!(c.set_param(i, v).is_err(), "{i} = {v}");
            assert_eq!(c.param(i), before);
        }
        c.geofence = Some(([0.0; 3], [1.0; 3], FailsafeAction::Hold));
        c.set_param(6, 5.0).expect("land");
        assert_eq!(c.geofence.map(|g| g.2), Some(FailsafeAction::Land));
        assert_eq!(c.param(PARAMS.len()), None);
    }
}
