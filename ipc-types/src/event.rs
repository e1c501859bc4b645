//! `events`: what the supervision and the services report, and its kinds.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Kinds of [`Event`].
pub mod event_kind {
    /// A fault of the scenario was injected.
    pub const FAULT_INJECTED: u32 = 1;
    /// A fault's window ended (a stalled process resumed, a topic flows again).
    pub const FAULT_CLEARED: u32 = 2;
    /// A process exited (reaped by the launcher).
    pub const PROCESS_EXITED: u32 = 3;
    /// A process was restarted by the scenario's policy.
    pub const PROCESS_RESTARTED: u32 = 4;
    /// A service's heartbeat (`health/<service>`) stopped.
    pub const HEARTBEAT_LOST: u32 = 5;
    /// A service's heartbeat came back.
    pub const HEARTBEAT_BACK: u32 = 6;
    /// A service changed state (`Event::value` = the new [`crate::service_state`]).
    pub const STATE_CHANGED: u32 = 7;
    /// The controller's mode changed (`Event::value` = the new [`crate::control_mode`]).
    pub const CONTROL_MODE: u32 = 8;
    /// The mixer's link state changed (`Event::value` = the new [`crate::failsafe`]).
    pub const MIXER_FAILSAFE: u32 = 9;
    /// The mixer took a rotor for failed and reallocates (`Event::value` = the rotor).
    pub const ROTOR_FAILED: u32 = 10;
    /// A guidance solve hit its budget (`Event::value` = the plan's [`crate::plan_status`]).
    pub const DEADLINE_MISSED: u32 = 11;
    /// A service's [`crate::Health::reason`] changed (`Event::value` = the new
    /// [`crate::health_reason`]).
    pub const HEALTH_REASON: u32 = 12;
    /// The guidance's route reached a waypoint (`Event::value` = its index).
    pub const WAYPOINT_REACHED: u32 = 13;
    /// The vehicle came down on the ground plane z = 0 (`Event::value` = the speed it hit
    /// it with, mm/s).
    pub const GROUND_CONTACT: u32 = 14;
    /// The commander moved on its own: a take-off reached, a landing over, a return
    /// arrived, a failsafe for a lost link (`Event::value` = the new
    /// [`crate::command_mode`]).
    pub const COMMANDER: u32 = 15;

    /// The name of a kind, as the summary lists it ("unknown" for a number of no kind).
    pub fn name(kind: u32) -> &'static str {
        match kind {
            FAULT_INJECTED => "fault-injected",
            FAULT_CLEARED => "fault-cleared",
            PROCESS_EXITED => "process-exited",
            PROCESS_RESTARTED => "process-restarted",
            HEARTBEAT_LOST => "heartbeat-lost",
            HEARTBEAT_BACK => "heartbeat-back",
            STATE_CHANGED => "state-changed",
            CONTROL_MODE => "control-mode",
            MIXER_FAILSAFE => "mixer-failsafe",
            ROTOR_FAILED => "rotor-failed",
            DEADLINE_MISSED => "deadline-missed",
            HEALTH_REASON => "health-reason",
            WAYPOINT_REACHED => "waypoint-reached",
            GROUND_CONTACT => "ground-contact",
            COMMANDER => "commander",
            _ => "unknown",
        }
    }
}

/// `launcher/events`: what the supervisor saw or did, so the recording holds it beside the
/// data (the summary lists the same events).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable)]
#[repr(C)]
#[type_name("fs.launcher.Event.v1")]
pub struct Event {
    /// Common header: `sim_time_ns` = the simulated time the event was seen at.
    pub header: Header,
    /// One of [`event_kind`].
    pub kind: u32,
    /// Kind-specific value (a state, a mode, an exit code).
    pub value: u32,
    /// The service concerned, NUL-padded ASCII (empty: the run).
    #[serde(with = "nul_str")]
    pub service: [u8; 16],
    /// A readable description, NUL-padded UTF-8.
    #[serde(with = "nul_str")]
    pub detail: [u8; 96],
}
const _: () = assert!(size_of::<Event>() == 152);

impl Default for Event {
    fn default() -> Self {
        Self {
            header: Header::default(),
            kind: 0,
            value: 0,
            service: [0; 16],
            detail: [0; 96],
        }
    }
}

impl Event {
    /// The description, as text.
    pub fn detail_text(&self) -> String {
        nul_padded(&self.detail)
    }

    /// The service concerned, as text (empty: the run).
    pub fn service_text(&self) -> String {
        nul_padded(&self.service)
    }

    /// Writes `text` into `detail`, cut at a character boundary to fit.
    pub fn set_detail(&mut self, text: &str) {
        self.detail = [0; 96];
        let mut n = text.len().min(96);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        self.detail[..n].copy_from_slice(&text.as_bytes()[..n]);
    }
}

fn nul_padded(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// Serde of a NUL-padded text field: a string for a human-readable format (a recording's
/// JSON), else its bytes as a fixed array (the layout in memory, and so in CDR).
mod nul_str {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer, const N: usize>(b: &[u8; N], s: S) -> Result<S::Ok, S::Error> {
        if s.is_human_readable() {
            return s.serialize_str(&super::nul_padded(b));
        }
        crate::byte_array::serialize(b, s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[u8; N], D::Error> {
        if !d.is_human_readable() {
            return crate::byte_array::deserialize(d);
        }
        let text = String::deserialize(d)?;
        if text.len() > N {
            return Err(D::Error::invalid_length(text.len(), &"a shorter text"));
        }
        let mut out = [0u8; N];
        out[..text.len()].copy_from_slice(text.as_bytes());
        Ok(out)
    }
}
