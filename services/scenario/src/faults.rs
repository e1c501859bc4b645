//! Injected faults (`[[faults]]`), restart policies (`[restart.<service>]`) and the
//! parameters of the consumers' fallback ladders (`[mixer]`, `[controller]`, `[run]`).

use crate::sensors::{SensorFault, SensorFaultKind, SensorKind};
use crate::units::secs;
use ipc_types::{ServiceId, Topic};
use serde::Deserialize;

/// The services a restart policy may name: the plant owns simulated time and the true
/// state (a new plant would be a new world), the recorder owns the file (a new one would
/// truncate it).
pub const RESTARTABLE: [ServiceId; 4] = [
    ServiceId::Estimator,
    ServiceId::Controller,
    ServiceId::Mixer,
    ServiceId::Guidance,
];

/// The topics a `topic-drop`, `topic-delay` or `topic-corrupt` fault may act on: the links
/// between the flight services (the sensors have their own fault kinds).
pub const FAULT_TOPICS: [Topic; 4] = [
    Topic::EstimatorState,
    Topic::ControllerWrench,
    Topic::MixerActuators,
    Topic::GuidancePlan,
];

/// What a fault does.
#[derive(Debug, Clone, PartialEq)]
pub enum FaultKind {
    /// SIGKILL to the service's process at `at_s`.
    Kill {
        /// The service.
        service: ServiceId,
        /// Lockstep: played when the launcher sees the tick go by, without holding the
        /// plant, so the process may die in the middle of its work (as a real crash would;
        /// the run is then not reproducible). Default: at a breakpoint.
        mid_tick: bool,
    },
    /// SIGSTOP to the service's process at `at_s`, SIGCONT after `duration_s` of simulated
    /// time (or of wall time, when simulated time stands still meanwhile: a stalled plant,
    /// or a stalled mixer in lockstep).
    Stall {
        /// The service.
        service: ServiceId,
        /// As for [`FaultKind::Kill`].
        mid_tick: bool,
    },
    /// A sensor goes silent, sends NaN, or repeats its last sample.
    Sensor {
        /// The sensor.
        sensor: SensorKind,
        /// What it does.
        kind: SensorFaultKind,
    },
    /// The topic's publisher sends nothing (the sequence numbers run on: consumers see the
    /// gap).
    TopicDrop {
        /// The topic, one of [`FAULT_TOPICS`].
        topic: Topic,
    },
    /// The topic's publisher holds each message for `delay_s` of simulated time.
    TopicDelay {
        /// The topic, one of [`FAULT_TOPICS`].
        topic: Topic,
        /// Delay (ns), a whole number of ticks.
        delay_ns: u64,
    },
    /// The topic's publishing process is descheduled for `pause` of wall time right after
    /// each send (a process preempted just after it publishes, on a loaded machine): its
    /// consumers go on meanwhile. The messages are the same; in lockstep so is the flight.
    TopicPause {
        /// The topic, one of [`FAULT_TOPICS`].
        topic: Topic,
        /// The pause after each send (wall time).
        pause: std::time::Duration,
    },
    /// The commander (the launcher) sends no connection check (`commander/check`): seed
    /// 003's lost link to the GUI.
    CommanderSilence,
    /// The topic's publisher spoils each message (`runtime::corrupt::Corruptible`).
    TopicCorrupt {
        /// The topic, one of [`FAULT_TOPICS`].
        topic: Topic,
        /// NaN, or a value far out of range.
        nan: bool,
    },
    /// An external force (ground frame) and torque (body frame) on the vehicle: a step
    /// (`force-torque`) or a 1 - cos gust that peaks at the window's middle (`wind-gust`,
    /// seed 003 Fig. 9's perturbation).
    Perturbation {
        /// Peak force, ground frame (N).
        force_g_n: [f64; 3],
        /// Peak torque, body frame (N m).
        torque_b_nm: [f64; 3],
        /// The 1 - cos profile instead of a step.
        gust: bool,
    },
    /// The bridge's link to the other hosts is cut: the bridge closes its Zenoh session and
    /// carries nothing either way until the window ends, then opens it again.
    LinkCut,
    /// The bridge holds every message it carries, either way, for `delay` of wall time (a
    /// slow network).
    LinkDelay {
        /// The delay (wall time).
        delay: std::time::Duration,
    },
    /// Rotor `rotor` (1 to 4) is stuck at its spin and tilts of `at_s`, or lost (no thrust,
    /// no drag torque).
    Rotor {
        /// 1 to 4.
        rotor: usize,
        /// Lost rather than stuck.
        lost: bool,
    },
}

/// One `[[faults]]` item.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Start (ns of simulated time).
    pub start_ns: u64,
    /// Length (ns); `None` for a kill, and for rotor faults and stalls that last to the end.
    pub duration_ns: Option<u64>,
    /// What it does.
    pub kind: FaultKind,
}

impl Fault {
    /// Its start (s of simulated time).
    pub fn at_s(&self) -> f64 {
        secs(self.start_ns)
    }

    /// The end of its window (ns), `None` when it lasts.
    pub fn end_ns(&self) -> Option<u64> {
        self.duration_ns.map(|d| self.start_ns + d)
    }

    /// Whether the fault is on at simulated time `t_ns` (compared in whole nanoseconds, so
    /// a start on a tick is on at that tick).
    pub fn active(&self, t_ns: u64) -> bool {
        t_ns >= self.start_ns && self.end_ns().is_none_or(|e| t_ns < e)
    }

    /// A fault the launcher plays on a process (a kill, a stall), rather than one the plant
    /// or a publisher makes.
    pub fn on_process(&self) -> bool {
        matches!(self.kind, FaultKind::Kill { .. } | FaultKind::Stall { .. })
    }

    /// Lockstep: the tick (of period `tick_ns`) the plant holds before for this fault, until
    /// the launcher has played it: the first at or after its start, for a kill or a stall
    /// not asked to land mid-tick.
    pub fn breakpoint_ns(&self, tick_ns: u64) -> Option<u64> {
        match self.kind {
            FaultKind::Kill { mid_tick, .. } | FaultKind::Stall { mid_tick, .. } if !mid_tick => {
                Some(self.start_ns.div_ceil(tick_ns) * tick_ns)
            }
            _ => None,
        }
    }

    /// The kind's name in scenario files.
    pub fn name(&self) -> &'static str {
        match &self.kind {
            FaultKind::Kill { .. } => "kill",
            FaultKind::Stall { .. } => "stall",
            FaultKind::Sensor { kind, .. } => match kind {
                SensorFaultKind::Dropout => "sensor-dropout",
                SensorFaultKind::Corrupt => "sensor-corrupt",
                SensorFaultKind::Freeze => "sensor-freeze",
            },
            FaultKind::TopicDrop { .. } => "topic-drop",
            FaultKind::TopicDelay { .. } => "topic-delay",
            FaultKind::TopicPause { .. } => "topic-pause",
            FaultKind::CommanderSilence => "commander-silence",
            FaultKind::TopicCorrupt { .. } => "topic-corrupt",
            FaultKind::Perturbation { gust: true, .. } => "wind-gust",
            FaultKind::Perturbation { gust: false, .. } => "force-torque",
            FaultKind::Rotor { lost: false, .. } => "rotor-stuck",
            FaultKind::Rotor { lost: true, .. } => "rotor-lost",
            FaultKind::LinkCut => "link-cut",
            FaultKind::LinkDelay { .. } => "link-delay",
        }
    }

    /// The sensor fault, when it is one.
    pub fn as_sensor(&self) -> Option<SensorFault> {
        match self.kind {
            FaultKind::Sensor { sensor, kind } => Some(SensorFault {
                sensor,
                kind,
                start_ns: self.start_ns,
                end_ns: self.end_ns(),
            }),
            _ => None,
        }
    }

    /// The topic it acts on, for topic faults.
    pub fn topic(&self) -> Option<Topic> {
        match self.kind {
            FaultKind::TopicDrop { topic }
            | FaultKind::TopicDelay { topic, .. }
            | FaultKind::TopicPause { topic, .. }
            | FaultKind::TopicCorrupt { topic, .. } => Some(topic),
            _ => None,
        }
    }

    /// The external force (ground) and torque (body) of a perturbation at `t_ns`, zero
    /// outside its window.
    pub fn perturbation_at(&self, t_ns: u64) -> Option<([f64; 3], [f64; 3])> {
        let FaultKind::Perturbation {
            force_g_n,
            torque_b_nm,
            gust,
        } = self.kind
        else {
            return None;
        };
        if !self.active(t_ns) {
            return Some(([0.0; 3], [0.0; 3]));
        }
        let s = match (gust, self.duration_ns) {
            (true, Some(d)) => {
                let phase = (t_ns as f64 * 1e-9 - self.at_s()) / secs(d);
                0.5 * (1.0 - (2.0 * std::f64::consts::PI * phase).cos())
            }
            _ => 1.0,
        };
        Some((force_g_n.map(|f| f * s), torque_b_nm.map(|t| t * s)))
    }
}

/// What the mixer does once its wrench commands have stopped for the link timeout,
/// `[mixer] failsafe`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MixerFailsafe {
    /// Seed 003: every motor off (the default).
    #[default]
    MotorsOff,
    /// Level, a constant below-hover collective thrust, zero torque.
    Descend,
}

/// What the controller does once its state estimates have stopped for the state timeout,
/// `[controller] state-loss`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StateLoss {
    /// Dead reckoning on the IMU from the last estimate, level, descending (the default).
    #[default]
    Descend,
    /// Every motor to 0: seed 003's safety check ("if sensors stop transmitting", the
    /// motors stop), for a vehicle that has no better landing.
    MotorsOff,
}

/// The parameters of the consumers' fallback ladders.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FallbackConfig {
    /// Lockstep only: how long (wall time) a consumer waits for an input of the tick before
    /// it treats it as missing and serves the tick from its fallback. `[run]
    /// lockstep-grace-s`, default 1 s. The mixer waits three times this (the controller may
    /// itself be waiting out a grace for a plan, then for a state).
    pub lockstep_grace: std::time::Duration,
    /// Wrench age (ns of simulated time) beyond which the mixer's link is lost.
    /// `[mixer] link-timeout-s`, default 0.03 s.
    pub link_timeout_ns: u64,
    /// `[mixer] failsafe`, default `"motors-off"`.
    pub mixer_failsafe: MixerFailsafe,
    /// Collective thrust of the mixer's descent, a share of the weight.
    /// `[mixer] descend-thrust-ratio`, default 0.9.
    pub descend_thrust_ratio: f64,
    /// State-estimate age (ns) beyond which the controller dead-reckons and descends.
    /// `[controller] state-timeout-s`, default 0.02 s.
    pub state_timeout_ns: u64,
    /// Descent rate of the controller's fallback (m/s). `[controller] descent-rate-mps`,
    /// default 0.5.
    pub descent_rate_mps: f64,
    /// What the controller does once its estimates are older than the state timeout:
    /// `[controller] state-loss`, default `"descend"`.
    pub state_loss: StateLoss,
    /// Rotor fault detection: the spin disagreement (rad/s) between a rotor's telemetry and
    /// its command that counts. `[mixer] rotor-fault-spin-radps`, default 30.
    pub rotor_fault_spin_radps: f64,
    /// ... the tilt disagreement (rad). `[mixer] rotor-fault-tilt-rad`, default 0.05.
    pub rotor_fault_tilt_rad: f64,
    /// ... how long it must last (ns) before the rotor is taken for failed.
    /// `[mixer] rotor-fault-s`, default 0.02 s.
    pub rotor_fault_ns: u64,
    /// Seed 003's connection check: the age (ns) of the commander's newest check beyond
    /// which the mixer commands every motor to 0. `[mixer] commander-check-timeout-s`,
    /// default none (no check).
    pub commander_check_timeout_ns: Option<u64>,
}

impl Default for FallbackConfig {
    fn default() -> Self {
        Self {
            lockstep_grace: std::time::Duration::from_secs(1),
            link_timeout_ns: 30_000_000,
            commander_check_timeout_ns: None,
            mixer_failsafe: MixerFailsafe::MotorsOff,
            descend_thrust_ratio: 0.9,
            state_timeout_ns: 20_000_000,
            descent_rate_mps: 0.5,
            state_loss: StateLoss::Descend,
            rotor_fault_spin_radps: 30.0,
            rotor_fault_tilt_rad: 0.05,
            rotor_fault_ns: 20_000_000,
        }
    }
}

impl FallbackConfig {
    /// The lockstep grace of a consumer, `factor` times the run's.
    pub fn grace(&self, factor: u32) -> std::time::Duration {
        self.lockstep_grace * factor
    }
}

/// Which fallback a fault scenario expects to engage, `[expect] fallback`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExpectedFallback {
    /// The mixer's failsafe (motors off or descend).
    MixerFailsafe,
    /// The controller's descent on dead reckoning.
    ControllerDescent,
    /// The controller holds a position.
    ControllerHold,
    /// The controller follows the last plan, shifted.
    StalePlan,
    /// The estimator rejects inputs (its health counts them).
    EstimatorRejects,
    /// The controller rejects inputs.
    ControllerRejects,
    /// The mixer rejects inputs.
    MixerRejects,
    /// A restart of the faulted process.
    Restart,
    /// The mixer takes a rotor for failed and allocates on the other three.
    RotorReallocation,
    /// The controller, its estimates stopped, turns every motor off (`[controller]
    /// state-loss = "motors-off"`).
    ControllerMotorsOff,
}

impl ExpectedFallback {
    /// Names in scenario files.
    pub const NAMES: [&'static str; 10] = [
        "mixer-failsafe",
        "controller-descent",
        "controller-hold",
        "stale-plan",
        "estimator-rejects",
        "controller-rejects",
        "mixer-rejects",
        "restart",
        "rotor-reallocation",
        "controller-motors-off",
    ];

    /// Its name.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}
