//! The topic table: each topic's name, type and quality of service, the service ids, and
//! the [`Payload`] trait every wire type has.

use crate::{
    Actuators, Battery, Check, Esc, EstimatedState, Event, Health, Hops, Imu, LoadCell,
    MavlinkFrame, Mocap, Plan, Range, Reference, RunControl, Setpoint, Stamped, Truth, Wrench,
    corrupt,
};
use crate::{Decision, Param, Request, Target};
use bytemuck::Pod;
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Every topic of the system. Names live here only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`Truth`] from the plant.
    PlantTruth,
    /// [`Imu`] from the plant.
    PlantImu,
    /// [`Mocap`] from the plant.
    PlantMocap,
    /// [`Range`] from the plant.
    PlantRange,
    /// [`Esc`] from the plant.
    PlantEsc,
    /// [`Hops`] from the estimator (timing runs).
    EstimatorHops,
    /// [`EstimatedState`] from the estimator.
    EstimatorState,
    /// [`Setpoint`] from the launcher (commander).
    CommanderSetpoint,
    /// [`Wrench`] from the controller.
    ControllerWrench,
    /// [`Actuators`] from the mixer.
    MixerActuators,
    /// [`Health`] of one service.
    Health(ServiceId),
    /// [`RunControl`] from the launcher.
    LauncherControl,
    /// [`Plan`] from the guidance.
    GuidancePlan,
    /// [`Event`] from the launcher.
    LauncherEvents,
    /// [`Battery`] from the plant (vehicles with a battery).
    PlantBattery,
    /// [`LoadCell`] from the plant (a `[load-cell]` experiment).
    PlantLoadCell,
    /// [`Reference`] from the controller (trajectory-tracking vehicles).
    CommanderReference,
    /// [`Check`] from the launcher (commander).
    CommanderCheck,
    /// [`MavlinkFrame`] from the ground link (`mavlink`).
    MavlinkFrames,
    /// [`Request`] from a commanding source (the ground link).
    CommanderRequest,
    /// [`Decision`] from the launcher (commander).
    CommanderDecision,
    /// [`Target`] from the launcher (commander): the run-time targets.
    CommanderTarget,
    /// [`Param`] from the launcher (commander): flight-law gains set in flight.
    CommanderParam,
}

/// The processes of the stack, as named on `health/<service>` and in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServiceId {
    /// The rigid-body simulation.
    Plant,
    /// The state estimator.
    Estimator,
    /// The flight controller.
    Controller,
    /// The control allocation.
    Mixer,
    /// The NMPC guidance.
    Guidance,
    /// The Zenoh bridge: chosen topics to and from other hosts.
    Bridge,
    /// The MCAP recorder.
    Recorder,
    /// The MAVLink endpoint: telemetry to ground stations, their commands in.
    Mavlink,
}

impl ServiceId {
    /// Every service, in the order the launcher stops them (upstream first).
    pub const ALL: [ServiceId; 8] = [
        Self::Plant,
        Self::Estimator,
        Self::Guidance,
        Self::Controller,
        Self::Mixer,
        Self::Mavlink,
        Self::Bridge,
        Self::Recorder,
    ];

    /// The name of the service: its binary and its health topic.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Estimator => "estimator",
            Self::Controller => "controller",
            Self::Mixer => "mixer",
            Self::Guidance => "guidance",
            Self::Bridge => "bridge",
            Self::Recorder => "recorder",
            Self::Mavlink => "mavlink",
        }
    }

    /// The service of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The name as the NUL-padded field of [`Health::service`].
    pub fn name_bytes(self) -> [u8; 16] {
        let mut out = [0u8; 16];
        let n = self.name().as_bytes();
        out[..n.len()].copy_from_slice(n);
        out
    }
}

impl Topic {
    /// Every topic but the per-service `health/<service>` ones.
    pub const ALL: [Topic; 22] = [
        Self::PlantTruth,
        Self::PlantImu,
        Self::PlantMocap,
        Self::PlantRange,
        Self::PlantEsc,
        Self::EstimatorHops,
        Self::EstimatorState,
        Self::CommanderSetpoint,
        Self::ControllerWrench,
        Self::MixerActuators,
        Self::LauncherControl,
        Self::GuidancePlan,
        Self::LauncherEvents,
        Self::PlantBattery,
        Self::CommanderReference,
        Self::CommanderCheck,
        Self::MavlinkFrames,
        Self::CommanderRequest,
        Self::CommanderDecision,
        Self::CommanderTarget,
        Self::CommanderParam,
        Self::PlantLoadCell,
    ];

    /// The topic's path under the run's namespace, e.g. `plant/truth`.
    pub fn path(self) -> String {
        match self {
            Self::PlantTruth => "plant/truth".into(),
            Self::PlantImu => "plant/imu".into(),
            Self::PlantMocap => "plant/mocap".into(),
            Self::PlantRange => "plant/range".into(),
            Self::PlantEsc => "plant/esc".into(),
            Self::EstimatorHops => "estimator/hops".into(),
            Self::EstimatorState => "estimator/state".into(),
            Self::CommanderSetpoint => "commander/setpoint".into(),
            Self::ControllerWrench => "controller/wrench".into(),
            Self::MixerActuators => "mixer/actuators".into(),
            Self::Health(s) => format!("health/{}", s.name()),
            Self::LauncherControl => "launcher/control".into(),
            Self::GuidancePlan => "guidance/plan".into(),
            Self::LauncherEvents => "launcher/events".into(),
            Self::PlantBattery => "plant/battery".into(),
            Self::CommanderReference => "commander/reference".into(),
            Self::CommanderCheck => "commander/check".into(),
            Self::MavlinkFrames => "mavlink/frames".into(),
            Self::CommanderRequest => "commander/request".into(),
            Self::CommanderDecision => "commander/decision".into(),
            Self::CommanderTarget => "commander/target".into(),
            Self::CommanderParam => "commander/param".into(),
            Self::PlantLoadCell => "plant/load-cell".into(),
        }
    }

    /// The topics of a run with a ground link only (the `mavlink` service, the commander's
    /// requests, decisions, run-time targets and gains): not recorded without one, not in a
    /// bridge's `"all"`.
    pub const fn is_ground_link(self) -> bool {
        matches!(
            self,
            Self::MavlinkFrames
                | Self::Health(ServiceId::Mavlink)
                | Self::CommanderRequest
                | Self::CommanderDecision
                | Self::CommanderTarget
                | Self::CommanderParam
        )
    }

    /// The topic of a path (`plant/truth`, `health/mixer`, ...).
    pub fn from_path(path: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .chain(ServiceId::ALL.map(Self::Health))
            .find(|t| t.path() == path)
    }

    /// The paths [`Topic::from_path`] takes, for an error naming them:
    /// `plant/truth, ..., health/<service>`.
    pub fn paths_list() -> String {
        let mut paths: Vec<String> = Self::ALL.iter().map(|t| t.path()).collect();
        paths.push("health/<service>".into());
        paths.join(", ")
    }

    /// The iceoryx2 service name of this topic in run `run_id`. The publish-subscribe
    /// service and its event service share the name (iceoryx2 tells them apart by
    /// messaging pattern).
    pub fn service_name(self, run_id: &str) -> String {
        format!("flightstack/{run_id}/{}", self.path())
    }

    /// Messages the publisher keeps for a subscriber that connects late. Health keeps its
    /// last message, so a recorder that connects after a service's first report (READY is
    /// sent the moment the publisher exists) still gets it, on the service's next report.
    pub const fn history(self) -> usize {
        match self {
            Self::Health(_) => 1,
            // The IMU is the vehicle's clock: a consumer started while the plant waits in
            // lockstep (a restarted mixer) learns the tick to serve from it.
            Self::PlantImu => 1,
            // A restarted controller flies on at once on the current plan: the newest, and
            // the one before it (with a delay, the plan in force may not be the newest). The
            // guidance hands them over when it next wakes.
            Self::GuidancePlan => 2,
            // The ground link talks from its start, before the recorder has connected (the
            // launcher starts simulated time once it has): the frames sent before then reach
            // the recorder as history.
            Self::MavlinkFrames => 64,
            // The commander's state reaches a source that connects late (its first
            // decision is published before simulated time starts).
            Self::CommanderDecision => 16,
            _ => 0,
        }
    }

    /// Queue depth a subscriber of this topic keeps: deep enough that a consumer of a 1 kHz
    /// topic may fall a second behind without loss.
    pub const fn subscriber_buffer(self) -> usize {
        match self {
            Self::CommanderSetpoint
            | Self::CommanderCheck
            | Self::LauncherControl
            | Self::GuidancePlan
            | Self::LauncherEvents
            | Self::CommanderRequest
            | Self::CommanderDecision => 64,
            // A re-flight sends every recorded target before its start.
            Self::CommanderTarget | Self::CommanderParam => 1024,
            Self::Health(_) => 64,
            _ => 1024,
        }
    }
}

impl<'de> Deserialize<'de> for Topic {
    /// A topic by its path (`controller/wrench`), as scenario files name it.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let path = String::deserialize(d)?;
        Self::from_path(&path)
            .ok_or_else(|| serde::de::Error::custom(format!("no topic \"{path}\"")))
    }
}

/// A wire type: what a topic carries (every type of [`visit_topics`]).
pub trait Payload:
    std::fmt::Debug
    + corrupt::Corruptible
    + Pod
    + Copy
    + Default
    + ZeroCopySend
    + Stamped
    + Serialize
    + serde::de::DeserializeOwned
    + 'static
{
    /// The iceoryx2 type name (`#[type_name]`), the same in every process.
    fn wire_name() -> &'static str {
        // SAFETY: `type_name` only returns the `#[type_name]` string of the type.
        unsafe { <Self as ZeroCopySend>::type_name() }
    }

    /// The message as it lies in shared memory. Every wire type is `#[repr(C)]` with no
    /// padding (`derive(Pod)` checks at compile time that its fields' sizes add up to its
    /// size) and every field aligned to its size, so these bytes are also the message's
    /// little-endian CDR (XCDR1, as ROS 2 writes it) after the 4-byte encapsulation header
    /// [`CDR_LE_HEADER`].
    fn wire_bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }

    /// The message of `bytes`, as [`Payload::wire_bytes`] gives them (any alignment); `None`
    /// when their length is not the type's size.
    fn from_wire_bytes(bytes: &[u8]) -> Option<Self> {
        (bytes.len() == size_of::<Self>()).then(|| bytemuck::pod_read_unaligned(bytes))
    }
}

/// The encapsulation header of a little-endian plain CDR message (`CDR_LE`, representation
/// identifier 0x0001, options 0).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
impl<T> Payload for T where
    T: std::fmt::Debug
        + corrupt::Corruptible
        + Pod
        + Copy
        + Default
        + ZeroCopySend
        + Stamped
        + Serialize
        + serde::de::DeserializeOwned
        + 'static
{
}

/// Something done once for each topic with its payload type ([`visit_topics`]).
pub trait TopicVisitor {
    /// What stops the visit.
    type Error;
    /// Called for `topic`, whose payload is `T`.
    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), Self::Error>;
}

/// The one table of the topics and their payload types, `plant/truth` first, then in the
/// order of the data flow, the health topics last. The launcher creates every topic from
/// it, the recorder records from it, and the runtime checks each port's type against it.
pub fn visit_topics<V: TopicVisitor>(v: &mut V) -> Result<(), V::Error> {
    v.visit::<Truth>(Topic::PlantTruth)?;
    v.visit::<Imu>(Topic::PlantImu)?;
    v.visit::<Mocap>(Topic::PlantMocap)?;
    v.visit::<Range>(Topic::PlantRange)?;
    v.visit::<Esc>(Topic::PlantEsc)?;
    v.visit::<Hops>(Topic::EstimatorHops)?;
    v.visit::<EstimatedState>(Topic::EstimatorState)?;
    v.visit::<Setpoint>(Topic::CommanderSetpoint)?;
    v.visit::<Wrench>(Topic::ControllerWrench)?;
    v.visit::<Actuators>(Topic::MixerActuators)?;
    v.visit::<RunControl>(Topic::LauncherControl)?;
    v.visit::<Plan>(Topic::GuidancePlan)?;
    v.visit::<Event>(Topic::LauncherEvents)?;
    v.visit::<Battery>(Topic::PlantBattery)?;
    v.visit::<Reference>(Topic::CommanderReference)?;
    v.visit::<Check>(Topic::CommanderCheck)?;
    v.visit::<MavlinkFrame>(Topic::MavlinkFrames)?;
    v.visit::<Request>(Topic::CommanderRequest)?;
    v.visit::<Decision>(Topic::CommanderDecision)?;
    v.visit::<Target>(Topic::CommanderTarget)?;
    v.visit::<Param>(Topic::CommanderParam)?;
    v.visit::<LoadCell>(Topic::PlantLoadCell)?;
    for s in ServiceId::ALL {
        v.visit::<Health>(Topic::Health(s))?;
    }
    Ok(())
}

impl Topic {
    /// The wire type name of the topic's payload, from [`visit_topics`].
    pub fn payload_name(self) -> &'static str {
        struct Find(Topic, &'static str);
        impl TopicVisitor for Find {
            type Error = std::convert::Infallible;
            fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), Self::Error> {
                if topic == self.0 {
                    self.1 = T::wire_name();
                }
                Ok(())
            }
        }
        let mut f = Find(self, "");
        let Ok(()) = visit_topics(&mut f);
        f.1
    }
}

/// Largest number of subscribers of one topic (consumers, launcher, recorders, tests).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Largest number of samples one subscriber holds at once (a Python view of a sample in
/// shared memory, while its `with` block lasts).
pub const MAX_HELD_SAMPLES: usize = 4;
/// Largest number of listeners of one topic's event service.
pub const MAX_LISTENERS: usize = 8;
