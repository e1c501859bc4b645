//! `[model]`: the vehicle as the services believe it, apart from the plant's truth.
//!
//! `[vehicle]` is the airframe the plant flies. `[model]` holds any of the same kind's keys
//! (sub-tables such as `battery` or `actuator-limits` key by key), laid over `[vehicle]`,
//! and what results is the vehicle the controller, the mixer, the guidance, the estimator and
//! the ground-station endpoints fly on. Without `[model]` the two are one. A model keeps the
//! vehicle's kind and its topics (a battery it has or has not): what it changes is numbers.

use super::airframe::vehicle;
use crate::check::Checker;
use crate::raw;
use crate::{ScenarioError, VehicleConfig};
use ipc_types::Topic;
use toml::{Table, Value};

/// The services' vehicle: `truth` itself without a `[model]`, else `[vehicle]` with the
/// model's keys laid over it, checked as a vehicle. Also the dotted keys the model sets.
pub(super) fn model(
    c: &Checker,
    r: &raw::RawScenario,
    truth: &VehicleConfig,
) -> Result<(VehicleConfig, Vec<String>), ScenarioError> {
    let Some(over) = &r.model else {
        return Ok((*truth, Vec::new()));
    };
    if over.contains_key("kind") {
        return Err(c.fail(
            "model.kind",
            "a model is of the vehicle's own kind: give only the keys that differ",
        ));
    }
    let mut keys = Vec::new();
    let mut merged = r.vehicle.clone();
    lay_over(&mut merged, over, "", &mut keys);
    let model = raw::vehicle(c.file, merged)
        .and_then(|v| vehicle(c, v, &r.controller, &r.mixer))
        .map_err(to_model)?;
    for t in [Topic::PlantBattery, Topic::CommanderReference] {
        if model.has_topic(t) != truth.has_topic(t) {
            return Err(c.fail(
                "model",
                format!(
                    "the model {} {} that the vehicle {}: a model changes numbers, not what the plant publishes",
                    if model.has_topic(t) { "has" } else { "lacks" },
                    t.path(),
                    if truth.has_topic(t) { "has" } else { "lacks" },
                ),
            ));
        }
    }
    Ok((model, keys))
}

/// Lays `over` onto `base`: a table onto a table key by key, anything else replaced. Pushes
/// the dotted key of every value laid.
fn lay_over(base: &mut Table, over: &Table, at: &str, keys: &mut Vec<String>) {
    for (k, v) in over {
        let key = if at.is_empty() {
            k.clone()
        } else {
            format!("{at}.{k}")
        };
        match (base.get_mut(k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => lay_over(b, o, &key, keys),
            _ => {
                base.insert(k.clone(), v.clone());
                keys.push(key);
            }
        }
    }
}

/// An error about the merged vehicle, named as the model's key.
fn to_model(e: ScenarioError) -> ScenarioError {
    let rename = |key: String| match key.strip_prefix("vehicle") {
        Some(rest) => format!("model{rest}"),
        None => key,
    };
    match e {
        ScenarioError::Parse { file, key, reason } => ScenarioError::Parse {
            file,
            key: rename(key),
            reason,
        },
        ScenarioError::Invalid { file, key, reason } => ScenarioError::Invalid {
            file,
            key: rename(key),
            reason,
        },
        e => e,
    }
}
