//! What a service in Python reads of its scenario: the file validated as every Rust
//! service loads it (its `extends` resolved, its defaults applied, the launcher's mode),
//! as JSON.

use scenario::{EstimatorMode, Scenario, TimeMode, VehicleConfig};
use serde_json::{Value, json};
use std::path::Path;

/// The scenario at `path` with `mode` (`lockstep` or `realtime`) when given.
pub fn json(path: &Path, mode: Option<&str>) -> Result<String, String> {
    let mut sc = Scenario::load(path).map_err(|e| e.to_string())?;
    match mode {
        None => {}
        Some("lockstep") => sc.mode = TimeMode::Lockstep,
        Some("realtime") => sc.mode = TimeMode::Realtime,
        Some(other) => {
            return Err(format!(
                "mode must be \"lockstep\" or \"realtime\", got \"{other}\""
            ));
        }
    }
    Ok(of(&sc).to_string())
}

/// The scenario as JSON; `vehicle` is the model the services fly on (`[vehicle]` with
/// `[model]` laid over it), `model_keys` the keys the model sets.
fn of(sc: &Scenario) -> Value {
    let vehicle = match &sc.model {
        VehicleConfig::TiltQuad(t) => {
            let p = &t.params;
            json!({
                "kind": "tilt-quad",
                "mass_kg": p.mass_kg,
                "inertia_kgm2": p.inertia_kgm2,
                "arm_m": p.arm_m,
                "kf": p.kf,
                "ktau": p.ktau,
                "gravity_mps2": p.gravity_mps2,
                "spin_min_radps": p.spin_min_radps,
                "spin_max_radps": p.spin_max_radps,
            })
        }
        v => json!({ "kind": v.kind().name(), "gravity_mps2": v.gravity_mps2() }),
    };
    let mission: Vec<Value> = sc
        .mission
        .iter()
        .map(|m| {
            json!({
                "t_ns": m.t_ns,
                "position_m": m.position_m,
                "euler_rad": m.euler_rad,
                "idle": m.idle,
            })
        })
        .collect();
    let guidance = sc.guidance.as_ref().map(|g| {
        json!({ "sample_time_ns": g.sample_time_ns, "delay_ns": g.delay_ns, "horizon": g.horizon })
    });
    let g = &sc.gains;
    json!({
        "file": sc.file,
        "name": sc.name,
        "mode": sc.mode.name(),
        "seed": sc.seed,
        "tick_ns": ipc_types::TICK_NS,
        "vehicle": vehicle,
        "model_keys": sc.model_keys,
        "initial": sc.initial,
        "on_ground": sc.on_ground,
        "mission": mission,
        "gains": { "k1": g.k1, "k2": g.k2, "k3": g.k3, "k4": g.k4 },
        "guidance": guidance,
        "estimator": {
            "mode": match sc.estimator {
                EstimatorMode::Truth => "truth",
                EstimatorMode::Filter => "filter",
                EstimatorMode::Complementary => "complementary",
            },
            "complementary_tau_s": sc.complementary_tau_s,
            "calibration_ns": sc.calibration_ns,
        },
        "fallbacks": {
            "state_timeout_ns": sc.fallbacks.state_timeout_ns,
            "lockstep_grace_s": sc.fallbacks.lockstep_grace.as_secs_f64(),
        },
        "time_limit_ns": sc.time_limit_ns,
    })
}
