//! A finished run's recording read back for the figures of `launcher report` and the
//! deviations of `launcher compare` and `fault-table`: its truth, its commands (plans or
//! setpoints), its reference, battery and motor inputs, and the scenario it stores.

use ipc_types::{Battery, Plan, Reference, Setpoint, Truth};
use scenario::Scenario;
use std::path::Path;

/// What one recording gives the report and `compare`.
pub struct Run {
    /// Label: the scenario name, or the file name.
    pub label: String,
    /// The scenario as recorded.
    pub scenario: Option<Scenario>,
    /// Truth messages.
    pub truth: Vec<Truth>,
    /// Commands (t, y_bar) from plans or setpoints.
    pub commands: Vec<(f64, [f64; 6])>,
    /// The reference of a trajectory flight (`commander/reference`).
    pub reference: Vec<Reference>,
    /// The battery (`plant/battery`).
    pub battery: Vec<Battery>,
    /// The motor commands (t s, the 0-100 throttles or motor inputs of `mixer/actuators`).
    pub motor_inputs: Vec<(f64, [f64; 4])>,
}

/// Reads a recording (up to its last readable message).
pub fn load(path: &Path) -> Result<Run, String> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let stream =
        mcap::MessageStream::new(&bytes).map_err(|e| format!("{name}: not an MCAP file: {e}"))?;
    let mut run = Run {
        label: name.clone(),
        scenario: None,
        truth: Vec::new(),
        commands: Vec::new(),
        reference: Vec::new(),
        battery: Vec::new(),
        motor_inputs: Vec::new(),
    };
    for m in stream {
        let Ok(m) = m else { break };
        match m.channel.topic.as_str() {
            "/plant/truth" => run.truth.extend(recorder::read::decode::<Truth>(&m).ok()),
            "/commander/reference" => run
                .reference
                .extend(recorder::read::decode::<Reference>(&m).ok()),
            "/plant/battery" => run
                .battery
                .extend(recorder::read::decode::<Battery>(&m).ok()),
            "/mixer/actuators" => {
                if let Ok(a) = recorder::read::decode::<ipc_types::Actuators>(&m) {
                    run.motor_inputs
                        .push((a.header.sim_time_ns as f64 * 1e-9, a.motor_input));
                }
            }
            "/guidance/plan" => {
                if let Ok(p) = recorder::read::decode::<Plan>(&m) {
                    run.commands
                        .push((p.header.sim_time_ns as f64 * 1e-9, p.y_bar[0]));
                }
            }
            "/commander/setpoint" => {
                if let Ok(s) = recorder::read::decode::<Setpoint>(&m) {
                    let y = [
                        s.pos_g_m[0],
                        s.pos_g_m[1],
                        s.pos_g_m[2],
                        s.euler_rad[0],
                        s.euler_rad[1],
                        s.euler_rad[2],
                    ];
                    run.commands.push((s.valid_from_ns as f64 * 1e-9, y));
                }
            }
            _ => {}
        }
    }
    run.scenario = stored_scenario(&bytes).and_then(Result::ok);
    if let Some(sc) = &run.scenario {
        run.label = sc.name.clone();
    }
    if run.truth.is_empty() {
        return Err(format!("{name}: no plant/truth messages"));
    }
    run.commands.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(run)
}

/// The scenario a recording stores (its `scenario.toml` attachment): `None` without one,
/// Err when it does not read as a scenario.
pub fn stored_scenario(bytes: &[u8]) -> Option<Result<Scenario, String>> {
    let summary = mcap::Summary::read(bytes).ok()??;
    let idx = summary
        .attachment_indexes
        .iter()
        .find(|i| i.name == "scenario.toml")?;
    let a = mcap::read::attachment(bytes, idx).ok()?;
    let text = String::from_utf8_lossy(&a.data);
    Some(Scenario::parse(Path::new("scenario.toml"), &text).map_err(|e| e.to_string()))
}

/// What a commanded session's recording holds of its commands' effects, in the order sent:
/// what a re-flight (`launcher start --from`) applies at their ticks.
#[derive(Debug, Default)]
pub struct Commanded {
    /// The run-time targets (`commander/target`).
    pub targets: Vec<ipc_types::Target>,
    /// The flight-law gains set in flight (`commander/param`).
    pub gains: Vec<ipc_types::Param>,
}

impl Commanded {
    /// Whether the session commanded nothing.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty() && self.gains.is_empty()
    }
}

/// The targets and gains a recording holds.
pub fn commanded(path: &Path) -> Result<Commanded, String> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let stream =
        mcap::MessageStream::new(&bytes).map_err(|e| format!("{name}: not an MCAP file: {e}"))?;
    let mut out = Commanded::default();
    for m in stream {
        let Ok(m) = m else { break };
        match m.channel.topic.as_str() {
            "/commander/target" => out.targets.push(
                recorder::read::decode::<ipc_types::Target>(&m)
                    .map_err(|e| format!("{name}: a commander/target it holds: {e}"))?,
            ),
            "/commander/param" => out.gains.push(
                recorder::read::decode::<ipc_types::Param>(&m)
                    .map_err(|e| format!("{name}: a commander/param it holds: {e}"))?,
            ),
            _ => {}
        }
    }
    Ok(out)
}
