//! `[[faults]]`, `[restart.<service>]` and the fallbacks: each fault's kind, topic and
//! window, what lockstep cannot fly, the supervision's policies.

use super::ranges::*;
use crate::check::Checker;
use crate::faults::{FAULT_TOPICS, FallbackConfig, Fault, FaultKind, RESTARTABLE};
use crate::raw::{CorruptValue, FaultName, RawFault, RawRestart, RawScenario};
use crate::sensors::{SensorFaultKind, SensorKind};
use crate::units::secs;
use crate::{ScenarioError, ServiceId, TimeMode};
use std::f64::consts::PI;

pub(super) fn fault_topic(
    c: &Checker,
    i: usize,
    topic: ipc_types::Topic,
) -> Result<ipc_types::Topic, ScenarioError> {
    if !FAULT_TOPICS.contains(&topic) {
        return Err(c.fail(
            &format!("faults[{i}].topic"),
            format!(
                "must be one of {:?} (sensors have the sensor-* kinds), got \"{}\"",
                FAULT_TOPICS.map(|t| t.path()),
                topic.path()
            ),
        ));
    }
    Ok(topic)
}

pub(super) fn fault(c: &Checker, i: usize, f: RawFault) -> Result<Fault, ScenarioError> {
    let key = |k: &str| format!("faults[{i}].{k}");
    let window = |at_ns, duration_ns: Option<u64>, kind| -> Result<Fault, ScenarioError> {
        if let Some(d) = duration_ns {
            positive_ns(c, &key("duration-s"), d)?;
        }
        Ok(Fault {
            start_ns: at_ns,
            duration_ns,
            kind,
        })
    };
    match f {
        RawFault::Kill(k) => window(
            k.at_ns,
            None,
            FaultKind::Kill {
                service: k.service,
                mid_tick: k.mid_tick,
            },
        ),
        RawFault::Stall(s) => window(
            s.at_ns,
            s.duration_ns,
            FaultKind::Stall {
                service: s.service,
                mid_tick: s.mid_tick,
            },
        ),
        RawFault::Sensor(name, s) => {
            let kind = match name {
                FaultName::SensorDropout => SensorFaultKind::Dropout,
                FaultName::SensorCorrupt => SensorFaultKind::Corrupt,
                _ => SensorFaultKind::Freeze,
            };
            if s.sensor == SensorKind::Imu && kind == SensorFaultKind::Dropout {
                return Err(c.fail(
                    &key("kind"),
                    "an IMU dropout is not supported: the IMU is the vehicle's clock (use \"sensor-corrupt\" or \"sensor-freeze\", which the estimator rejects or propagates through)",
                ));
            }
            window(
                s.at_ns,
                Some(s.duration_ns),
                FaultKind::Sensor {
                    sensor: s.sensor,
                    kind,
                },
            )
        }
        RawFault::TopicDrop(t) => window(
            t.at_ns,
            Some(t.duration_ns),
            FaultKind::TopicDrop {
                topic: fault_topic(c, i, t.topic)?,
            },
        ),
        RawFault::TopicDelay(t) => {
            c.ticks(&key("delay-s"), t.delay_ns, 1_000_000, 1_000_000_000, "")?;
            window(
                t.at_ns,
                Some(t.duration_ns),
                FaultKind::TopicDelay {
                    topic: fault_topic(c, i, t.topic)?,
                    delay_ns: t.delay_ns,
                },
            )
        }
        RawFault::TopicPause(t) => {
            c.positive(&key("pause-s"), &[t.pause_s], 0.1)?;
            window(
                t.at_ns,
                Some(t.duration_ns),
                FaultKind::TopicPause {
                    topic: fault_topic(c, i, t.topic)?,
                    pause: std::time::Duration::from_secs_f64(t.pause_s),
                },
            )
        }
        RawFault::CommanderSilence(s) => {
            window(s.at_ns, s.duration_ns, FaultKind::CommanderSilence)
        }
        RawFault::TopicCorrupt(t) => window(
            t.at_ns,
            Some(t.duration_ns),
            FaultKind::TopicCorrupt {
                topic: fault_topic(c, i, t.topic)?,
                nan: t.value == CorruptValue::Nan,
            },
        ),
        RawFault::Perturbation(name, p) => {
            c.within(&key("force-n"), &p.force_n, -1e4, 1e4)?;
            c.within(&key("torque-nm"), &p.torque_nm, -1e4, 1e4)?;
            window(
                p.at_ns,
                Some(p.duration_ns),
                FaultKind::Perturbation {
                    force_g_n: p.force_n,
                    torque_b_nm: p.torque_nm,
                    gust: name == FaultName::WindGust,
                },
            )
        }
        RawFault::LinkCut(l) => window(l.at_ns, Some(l.duration_ns), FaultKind::LinkCut),
        RawFault::LinkDelay(l) => {
            c.positive(&key("delay-s"), &[l.delay_s], 1.0)?;
            window(
                l.at_ns,
                Some(l.duration_ns),
                FaultKind::LinkDelay {
                    delay: std::time::Duration::from_secs_f64(l.delay_s),
                },
            )
        }
        RawFault::Rotor(name, r) => {
            if !(1..=4).contains(&r.rotor) {
                return Err(c.fail(&key("rotor"), format!("must be 1 to 4, got {}", r.rotor)));
            }
            window(
                r.at_ns,
                r.duration_ns,
                FaultKind::Rotor {
                    rotor: r.rotor,
                    lost: name == FaultName::RotorLost,
                },
            )
        }
    }
}

/// Faults whose outcome in lockstep would depend on process speed, or stop time.
pub(super) fn lockstep_faults(
    c: &Checker,
    mode: TimeMode,
    faults: &[Fault],
) -> Result<(), ScenarioError> {
    if mode != TimeMode::Lockstep {
        return Ok(());
    }
    if let Some(i) = faults
        .iter()
        .position(|f| matches!(f.kind, FaultKind::TopicDelay { .. }))
    {
        return Err(c.fail(
            &format!("faults[{i}].kind"),
            "a \"topic-delay\" needs run.mode = \"realtime\": in lockstep the consumer waits out its wall-clock grace for the held message, then serves the ticks on the clock while the delayed producer falls behind, so the outcome depends on process speed",
        ));
    }
    if let Some(i) = faults
        .iter()
        .position(|f| matches!(f.kind, FaultKind::LinkCut | FaultKind::LinkDelay { .. }))
    {
        return Err(c.fail(
            &format!("faults[{i}].kind"),
            format!("a \"{}\" needs run.mode = \"realtime\": a link's outage and delay are wall time, and in lockstep the consumers wait out their wall-clock grace for what it holds, so the outcome would depend on process speed", faults[i].name()),
        ));
    }
    if let Some(i) = faults.iter().position(|f| {
        matches!(f.kind, FaultKind::TopicDrop { topic } if topic == ipc_types::Topic::MixerActuators)
    }) {
        return Err(c.fail(
            &format!("faults[{i}].topic"),
            "a \"topic-drop\" of mixer/actuators needs run.mode = \"realtime\": the lockstep plant advances a tick only on that tick's command, so a dropped one would stop simulated time (in realtime the plant holds the previous command and counts it late)",
        ));
    }
    Ok(())
}

pub(super) fn restart(
    c: &Checker,
    name: &str,
    policy: RawRestart,
) -> Result<Option<(ServiceId, u32)>, ScenarioError> {
    let id = match ServiceId::from_name(name) {
        Some(id) if RESTARTABLE.contains(&id) => id,
        found => {
            let names = RESTARTABLE.map(|s| s.name());
            return Err(c.fail(
                &format!("restart.{name}"),
                match found {
                    Some(_) => format!("the {name} cannot be restarted (only {names:?}): it owns the run's simulated time or its recording"),
                    None => format!("must name a service, one of {names:?}"),
                },
            ));
        }
    };
    match policy {
        RawRestart::Never => Ok(None),
        RawRestart::OnFailure(p) => {
            c.count(
                &format!("restart.{name}.max-restarts"),
                p.max_restarts,
                1,
                100,
            )?;
            Ok(Some((id, p.max_restarts)))
        }
    }
}

pub(super) fn fallbacks(c: &Checker, r: &RawScenario) -> Result<FallbackConfig, ScenarioError> {
    let d = FallbackConfig::default();
    let grace_s = r.run.lockstep_grace_s.unwrap_or(1.0);
    c.positive("run.lockstep-grace-s", &[grace_s], 60.0)?;
    let f = FallbackConfig {
        lockstep_grace: std::time::Duration::from_secs_f64(grace_s),
        link_timeout_ns: r.mixer.link_timeout_ns.unwrap_or(d.link_timeout_ns),
        mixer_failsafe: r.mixer.failsafe,
        descend_thrust_ratio: r
            .mixer
            .descend_thrust_ratio
            .unwrap_or(d.descend_thrust_ratio),
        state_timeout_ns: r.controller.state_timeout_ns.unwrap_or(d.state_timeout_ns),
        descent_rate_mps: r.controller.descent_rate_mps.unwrap_or(d.descent_rate_mps),
        state_loss: r.controller.state_loss.unwrap_or(d.state_loss),
        rotor_fault_spin_radps: r
            .mixer
            .rotor_fault_spin_radps
            .unwrap_or(d.rotor_fault_spin_radps),
        rotor_fault_tilt_rad: r
            .mixer
            .rotor_fault_tilt_rad
            .unwrap_or(d.rotor_fault_tilt_rad),
        rotor_fault_ns: r.mixer.rotor_fault_ns.unwrap_or(d.rotor_fault_ns),
        commander_check_timeout_ns: r.mixer.commander_check_timeout_ns,
    };
    if let Some(ns) = f.commander_check_timeout_ns
        && !(2 * ipc_types::CHECK_PERIOD_NS..=10_000_000_000).contains(&ns)
    {
        return Err(c.fail(
            "mixer.commander-check-timeout-s",
            format!(
                "must lie in [{}, 10] s (at least two of the commander's check periods of {} s), got {}",
                secs(2 * ipc_types::CHECK_PERIOD_NS),
                secs(ipc_types::CHECK_PERIOD_NS),
                secs(ns)
            ),
        ));
    }
    for (key, ns) in [
        ("mixer.link-timeout-s", f.link_timeout_ns),
        ("controller.state-timeout-s", f.state_timeout_ns),
        ("mixer.rotor-fault-s", f.rotor_fault_ns),
    ] {
        if !(2_000_000..=1_000_000_000).contains(&ns) {
            return Err(c.fail(
                key,
                format!(
                    "must lie in [0.002, 1] s (at least two ticks), got {}",
                    secs(ns)
                ),
            ));
        }
    }
    c.positive(
        "mixer.descend-thrust-ratio",
        &[f.descend_thrust_ratio],
        f64::MAX,
    )?;
    if f.descend_thrust_ratio >= 1.0 {
        return Err(c.fail(
            "mixer.descend-thrust-ratio",
            format!(
                "must be below 1 (a descent), got {}",
                f.descend_thrust_ratio
            ),
        ));
    }
    c.positive("controller.descent-rate-mps", &[f.descent_rate_mps], 10.0)?;
    c.positive(
        "mixer.rotor-fault-spin-radps",
        &[f.rotor_fault_spin_radps],
        ROTOR_RADPS,
    )?;
    c.positive("mixer.rotor-fault-tilt-rad", &[f.rotor_fault_tilt_rad], PI)?;
    Ok(f)
}
