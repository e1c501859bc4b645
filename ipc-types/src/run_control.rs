//! `launcher/control`: the launcher's commands to the plant.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Commands of [`RunControl::command`].
pub mod run_command {
    /// Start simulated time: every consumer is connected.
    pub const START: u32 = 1;
    /// Lockstep: go on from the breakpoint at `header.sim_time_ns` (the plant is
    /// [`crate::service_state::PAUSED`] there).
    pub const RESUME: u32 = 2;
}

/// `launcher/control`, on change: the launcher's commands to the plant.
///
/// The plant creates its ports, reports READY, and ticks only after START: by then the
/// launcher has connected every subscriber of the run to the plant's publisher, so no
/// message is sent into a connection nobody has attached yet (iceoryx2 drops what does not
/// fit there).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.launcher.RunControl.v1")]
pub struct RunControl {
    /// Common header.
    pub header: Header,
    /// One of [`run_command`].
    pub command: u32,
    /// Reserved, zero.
    pub reserved: u32,
}
const _: () = assert!(size_of::<RunControl>() == 40);
