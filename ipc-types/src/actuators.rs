//! `mixer/actuators`: the allocation's result, its saturation and method flags, the mixer's
//! failsafe states.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Saturation flags, [`Actuators::saturation`].
pub mod saturation {
    /// Bit of rotor `i` (1-based) and value `k` (0 spin, 1 eps, 2 eta): `1 << (3 (i-1) + k)`,
    /// set when the unsaturated demand of that value lies outside its bound.
    pub const fn rotor_bit(rotor: usize, value: usize) -> u32 {
        1 << (3 * (rotor - 1) + value)
    }
    /// The commanded wrench was not achievable: the published one is the prioritised nearest.
    pub const WRENCH_NOT_ACHIEVED: u32 = 1 << 12;
    /// Limits are off for this run: the demand is applied as it is.
    pub const LIMITS_OFF: u32 = 1 << 13;
    /// The allocation solver failed; the previous command is held.
    pub const SOLVER_FAILED: u32 = 1 << 14;
    /// Rotor `rotor` (1-based) is taken for failed (its telemetry does not follow its
    /// commands): the allocation runs on the other three, counting its measured thrust.
    pub const fn rotor_failed(rotor: usize) -> u32 {
        1 << (16 + rotor - 1)
    }
    /// Every bit of [`rotor_failed`].
    pub const ROTORS_FAILED: u32 = 0xf << 16;
}

/// How the mixer allocated, [`Actuators::alloc_method`].
pub mod alloc_method {
    /// Closed form: the minimum-norm solution lies inside the admissible set.
    pub const CLOSED_FORM: u32 = 0;
    /// One QP: achievable, but some limit is active.
    pub const QP: u32 = 1;
    /// Not achievable: the prioritised cascade of QPs.
    pub const PRIORITISED: u32 = 2;
    /// Limits off: the unconstrained solution.
    pub const UNCONSTRAINED: u32 = 3;
    /// Solver failure: previous command held.
    pub const HELD: u32 = 4;
    /// `quad-x`: the iterative mixing (seed 002 section 4.2.3), every rotor in range.
    pub const MIXED: u32 = 5;
    /// `quad-x`: Algorithm 1 met the demand's roll and pitch (and perhaps the collective
    /// thrust) by giving up yaw torque, then collective thrust.
    pub const SATURATION_PRIORITIES: u32 = 6;
    /// `quad-x`: rotors clipped to their range (plain clipping, or Algorithm 1's last
    /// resort).
    pub const CLIPPED: u32 = 7;
}

/// `mixer/actuators`, 1 kHz: per rotor spin rate and tilt angles, beside the unsaturated
/// demand, with saturation flags.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.mixer.Actuators.v3")]
pub struct Actuators {
    /// Common header.
    pub header: Header,
    /// Commanded spin rates omega_i.
    pub spin_radps: [f64; 4],
    /// Commanded tilt angles epsilon_i (axis 1).
    pub tilt_eps_rad: [f64; 4],
    /// Commanded tilt angles eta_i (axis 2).
    pub tilt_eta_rad: [f64; 4],
    /// Spin rates of the unconstrained allocation (what the wrench demands).
    pub demand_spin_radps: [f64; 4],
    /// Tilt epsilon of the unconstrained allocation.
    pub demand_eps_rad: [f64; 4],
    /// Tilt eta of the unconstrained allocation.
    pub demand_eta_rad: [f64; 4],
    /// Force the command achieves, body frame (Gamma z).
    pub force_b_n: [f64; 3],
    /// Torque the command achieves, body frame (Gamma z).
    pub torque_b_nm: [f64; 3],
    /// Force demanded by the controller.
    pub demand_force_b_n: [f64; 3],
    /// Torque demanded by the controller.
    pub demand_torque_b_nm: [f64; 3],
    /// Flags of [`saturation`].
    pub saturation: u32,
    /// One of [`alloc_method`].
    pub alloc_method: u32,
    /// QPs solved for this command.
    pub qp_solves: u32,
    /// One of [`failsafe`]: why this command is not the allocation of a fresh wrench.
    pub failsafe: u32,
    /// `quad-x`: the motor inputs u_i sent to the speed controllers (seed 002 eq. 3), in the
    /// vehicle's input range; zero for a `tilt-quad`, whose command is `spin_radps`.
    pub motor_input: [f64; 4],
    /// `quad-x`: the rotor thrusts the inputs command, after saturation (N).
    pub thrust_n: [f64; 4],
    /// `quad-x`: the rotor thrusts of the unsaturated iterative mixing (N).
    pub demand_thrust_n: [f64; 4],
}
const _: () = assert!(size_of::<Actuators>() == 432);

/// The mixer's link states, [`Actuators::failsafe`].
pub mod failsafe {
    /// The allocation of a fresh wrench command.
    pub const NONE: u32 = 0;
    /// The wrench is late but within its timeout: the last valid allocation, held.
    pub const HOLD_LAST: u32 = 1;
    /// Link lost (seed 003): every motor off.
    pub const MOTORS_OFF: u32 = 2;
    /// Link lost, the scenario asks for a controlled descent: level, below-hover thrust.
    pub const DESCEND: u32 = 3;
    /// The commander's connection checks stopped for longer than the mixer's
    /// `commander-check-timeout-s` (seed 003): every motor at 0, for the rest of the run.
    pub const COMMANDER_LOST: u32 = 4;
}
