//! `health/<service>`: each service's state, counters and the reasons it gives.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Service states, [`Health::state`].
pub mod service_state {
    /// Setting up ports.
    pub const STARTING: u32 = 0;
    /// Every port created: ready for the first input.
    pub const READY: u32 = 1;
    /// Processing inputs.
    pub const RUNNING: u32 = 2;
    /// Running on a fallback.
    pub const DEGRADED: u32 = 3;
    /// Stopping on request; the counters are final.
    pub const STOPPING: u32 = 4;
    /// The plant, lockstep: held before the tick `header.sim_time_ns` (every other service
    /// done with the tick before) until the launcher has played a fault on a process and
    /// says [`crate::run_command::RESUME`].
    pub const PAUSED: u32 = 5;
}

/// `health/<service>`, 10 Hz of simulated time and on change.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.health.Health.v2")]
pub struct Health {
    /// Common header; `sim_time_ns` is the time of the last input processed.
    pub header: Header,
    /// One of [`service_state`].
    pub state: u32,
    /// Process id of the service.
    pub pid: u32,
    /// Steps (outputs) computed.
    pub steps: u64,
    /// Inputs rejected (non-finite, out of bounds, stale, out of order).
    pub rejected_inputs: u64,
    /// Deadlines missed (late inputs in realtime mode).
    pub deadline_misses: u64,
    /// Steps on which a limit was active (mixer: saturation; plant: clamping).
    pub limit_events: u64,
    /// Sum over steps of the wall time from input to published output.
    pub step_wall_ns_total: u64,
    /// Largest wall time of one step.
    pub step_wall_ns_max: u64,
    /// Service-specific counter (mixer: QPs solved; guidance: SQP iterations; recorder:
    /// sequence gaps; plant: the wall time its realtime schedule slipped, ns).
    pub extra: u64,
    /// Inputs connected to at least one publisher (the recorder: topics it records).
    pub inputs_connected: u32,
    /// Inputs the service expects.
    pub inputs_expected: u32,
    /// Why the service is not doing its job, one of [`health_reason`] (0: nothing wrong).
    pub reason: u32,
    /// Zero.
    pub reserved: u32,
    /// Service name, NUL-padded ASCII.
    pub service: [u8; 16],
}
const _: () = assert!(size_of::<Health>() == 128);

/// [`Health::reason`]: why a service is not doing its job.
pub mod health_reason {
    /// Nothing wrong.
    pub const NONE: u32 = 0;
    /// Guidance: no plan accepted for the stated time, the solves ran out of their budget
    /// (wall clock or iterations) before an acceptable iterate.
    pub const NO_PLAN_BUDGET: u32 = 1;
    /// Guidance: no plan accepted, the line search could not decrease the merit function.
    pub const NO_PLAN_STALLED: u32 = 2;
    /// Guidance: no plan accepted, a subproblem could not be solved.
    pub const NO_PLAN_SUBPROBLEM: u32 = 3;
    /// Guidance: no plan accepted, the iterates broke the dynamics or the rotor sets by more
    /// than the acceptance tolerance.
    pub const NO_PLAN_INFEASIBLE: u32 = 4;
    /// No input accepted for the stated time: every state received was rejected.
    pub const REJECTED_STATE: u32 = 5;
    /// Bridge: its link to the other hosts is cut (a `link-cut` fault): its Zenoh session
    /// is closed, nothing is carried either way.
    pub const LINK_CUT: u32 = 6;
    /// Bridge: the session is open again, and no message has come back over it yet.
    pub const LINK_RECONNECTING: u32 = 7;

    /// A readable name of a reason.
    pub const fn describe(reason: u32) -> &'static str {
        match reason {
            NONE => "ok",
            NO_PLAN_BUDGET => "no plan accepted: the solves ran out of their budget",
            NO_PLAN_STALLED => "no plan accepted: the SQP line search stalled",
            NO_PLAN_SUBPROBLEM => "no plan accepted: a QP subproblem failed",
            NO_PLAN_INFEASIBLE => {
                "no plan accepted: the iterates violate the dynamics or the rotor sets"
            }
            REJECTED_STATE => "no input accepted: every state received was rejected",
            LINK_CUT => "the link to the other hosts is cut",
            LINK_RECONNECTING => "the link is open again, nothing has come back over it yet",
            _ => "unknown reason",
        }
    }
}
