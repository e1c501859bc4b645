//! The services' own tables: `[plant]`, `[realtime.<service>]`, a service's name, the
//! controller's PD gains.

use super::ranges::*;
use crate::check::Checker;
use crate::raw::{self};
use crate::{PlantConfig, RealtimeSetting, ScenarioError, ServiceId};
use ::vehicle::tilt_quad::Gains;
use std::collections::BTreeMap;

pub(super) fn plant(
    c: &Checker,
    p: PlantConfig,
    kind: crate::VehicleKind,
) -> Result<PlantConfig, ScenarioError> {
    if let Some(t) = p.spin_time_constant_s {
        c.positive("plant.spin-time-constant-s", &[t], 10.0)?;
    }
    if p.deadline_spin_us >= 1000 {
        return Err(c.fail(
            "plant.deadline-spin-us",
            format!("must be below the 1000 us tick, got {}", p.deadline_spin_us),
        ));
    }
    if let Some(t) = p.tilt_rate_max_radps {
        c.positive("plant.tilt-rate-max-radps", &[t], 1e4)?;
    }
    if p.integrator == crate::Integrator::Euler && kind != crate::VehicleKind::TiltQuad {
        return Err(c.fail(
            "plant.integrator",
            format!(
                "\"euler\" reproduces seed 000's numerics and is for a tilt-quad; a {} integrates with \"rk4\"",
                kind.name()
            ),
        ));
    }
    Ok(p)
}

pub(super) fn service(
    c: &Checker,
    key: &str,
    name: &str,
    allowed: &[ServiceId],
) -> Result<ServiceId, ScenarioError> {
    match ServiceId::from_name(name) {
        Some(s) if allowed.contains(&s) => Ok(s),
        _ => Err(c.fail(
            key,
            format!(
                "must name a service, one of {:?}",
                allowed.iter().map(|s| s.name()).collect::<Vec<_>>()
            ),
        )),
    }
}

/// `[external.<service>]`: the services another program may play, each with a command.
pub(super) fn external(
    c: &Checker,
    e: &BTreeMap<String, raw::RawExternal>,
    guidance: bool,
) -> Result<BTreeMap<ServiceId, Vec<String>>, ScenarioError> {
    let allowed = [
        ServiceId::Estimator,
        ServiceId::Controller,
        ServiceId::Guidance,
        ServiceId::Mixer,
    ];
    let mut out = BTreeMap::new();
    for (name, x) in e {
        let key = format!("external.{name}");
        let service = service(c, &key, name, &allowed)?;
        if service == ServiceId::Guidance && !guidance {
            return Err(c.fail(
                &key,
                "an external guidance needs the scenario's [guidance] (it flies without one)",
            ));
        }
        if x.command.is_empty() || x.command.iter().any(|a| a.is_empty()) {
            return Err(c.fail(
                &format!("{key}.command"),
                format!(
                    "must be the program and its arguments, none empty (e.g. [\"python3\", \"../python/examples/pd_controller.py\"]), got {:?}",
                    x.command
                ),
            ));
        }
        out.insert(service, x.command.clone());
    }
    Ok(out)
}

pub(super) fn realtime(
    c: &Checker,
    r: &BTreeMap<String, raw::RawRealtime>,
) -> Result<Vec<RealtimeSetting>, ScenarioError> {
    let mut out = Vec::new();
    for (name, rt) in r {
        let service = service(c, &format!("realtime.{name}"), name, &ServiceId::ALL)?;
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
        out.push(RealtimeSetting {
            service,
            cpu: rt.cpu,
            priority: rt.priority,
        });
    }
    Ok(out)
}

pub(super) fn gains(c: &Checker, r: &raw::RawController) -> Result<Gains, ScenarioError> {
    let p = Gains::paper();
    let gains = Gains {
        k1: r.k1.unwrap_or(p.k1),
        k2: r.k2.unwrap_or(p.k2),
        k3: r.k3.unwrap_or(p.k3),
        k4: r.k4.unwrap_or(p.k4),
    };
    for (key, g, hi) in [
        ("controller.k1", gains.k1, STIFFNESS),
        ("controller.k2", gains.k2, DAMPING),
        ("controller.k3", gains.k3, STIFFNESS),
        ("controller.k4", gains.k4, DAMPING),
    ] {
        c.positive(key, &[g], hi)?;
    }
    Ok(gains)
}
