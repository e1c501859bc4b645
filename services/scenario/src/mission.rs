//! `[[mission]]`: the setpoints a flight without guidance follows, and a mission's attitude
//! step (seed 003's step response).

/// One mission item: the output command y_bar from a simulated time on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionItem {
    /// Simulated time from which it holds (ns).
    pub t_ns: u64,
    /// Commanded position (m).
    pub position_m: [f64; 3],
    /// Commanded attitude (rad): the stack's Euler 1-2-3, or a quad-plus's Z-Y-X (seed 003's
    /// (1): the roll, pitch and yaw its PIDs take), as the file writes them;
    /// [`crate::VehicleConfig::wire_euler`] gives the wire's 1-2-3.
    pub euler_rad: [f64; 3],
    /// Seed 003's square signal for identification (a `quad-plus`): the amplitude (N m) of
    /// a roll torque of 1 s period added to the controller's, `+` for the first half period
    /// from the item's time.
    pub identify_roll_torque_nm: Option<f64>,
    /// Seed 003's manual mode (a `quad-plus`): each motor's 0-100 throttle instead of the
    /// PIDs.
    pub manual_throttle: Option<[f64; 4]>,
    /// Motors idle (no thrust, the flight law at rest) from the item's time on: on the
    /// ground before a take-off.
    pub idle: bool,
}

impl MissionItem {
    /// The identification torque about roll at `t_ns` (N m), 0 without one.
    pub fn identify_torque_nm(&self, t_ns: u64) -> f64 {
        let Some(a) = self.identify_roll_torque_nm else {
            return 0.0;
        };
        let phase = t_ns.saturating_sub(self.t_ns) % 1_000_000_000;
        if phase < 500_000_000 { a } else { -a }
    }
}

/// The step of a mission's attitude reference: the item whose attitude changes most from the
/// one before (seed 003's roll-step experiments), on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeStep {
    /// 0 roll, 1 pitch, 2 yaw.
    pub axis: usize,
    /// When it steps (ns).
    pub at_ns: u64,
    /// When the next item holds (ns), or `u64::MAX`.
    pub until_ns: u64,
    /// The reference before (rad).
    pub from_rad: f64,
    /// ... and after (rad).
    pub to_rad: f64,
}

impl AttitudeStep {
    /// The step of `mission` (sorted by time), if its attitude reference changes.
    pub fn of(mission: &[MissionItem]) -> Option<Self> {
        let mut best: Option<(f64, usize, usize)> = None;
        for k in 1..mission.len() {
            for axis in 0..3 {
                let d = (mission[k].euler_rad[axis] - mission[k - 1].euler_rad[axis]).abs();
                if d > 1e-9 && best.is_none_or(|b| d > b.0) {
                    best = Some((d, k, axis));
                }
            }
        }
        let (_, k, axis) = best?;
        Some(Self {
            axis,
            at_ns: mission[k].t_ns,
            until_ns: mission.get(k + 1).map_or(u64::MAX, |m| m.t_ns),
            from_rad: mission[k - 1].euler_rad[axis],
            to_rad: mission[k].euler_rad[axis],
        })
    }
}
