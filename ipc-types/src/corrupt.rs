//! Fault injection on the wire: what a `topic-corrupt` fault does to a message in flight,
//! the field each wire type spoils. It is part of the contract of a wire type
//! ([`crate::Payload`] requires it), so every table of topics ([`crate::visit_topics`]) can
//! hand it to a publisher; the runtime's publishers apply it.

use crate::{
    Actuators, Battery, Check, Esc, EstimatedState, Event, Health, Hops, Imu, LoadCell,
    MavlinkFrame, Mocap, Plan, Range, Reference, RunControl, Setpoint, Truth, Wrench,
};
use crate::{Decision, Param, Request, Target};

/// A message a `topic-corrupt` fault can spoil in flight: its first physical value is set to
/// NaN, or to a value far outside any physical bound. Messages no fault may target leave
/// themselves alone.
pub trait Corruptible {
    /// Spoils the payload: NaN when `nan`, else out of range.
    fn corrupt(&mut self, nan: bool);
}

/// The value a corrupted field gets.
pub const fn corrupt_value(nan: bool) -> f64 {
    if nan { f64::NAN } else { 1e12 }
}

macro_rules! corruptible {
    ($($t:ty => |$m:ident| $field:expr),* ; $($none:ty),*) => {
        $(impl Corruptible for $t {
            fn corrupt(&mut self, nan: bool) {
                let $m = self;
                $field = corrupt_value(nan);
            }
        })*
        $(impl Corruptible for $none {
            fn corrupt(&mut self, _nan: bool) {}
        })*
    };
}
corruptible!(
    Truth => |m| m.pos_g_m[2],
    Imu => |m| m.gyro_radps[0],
    Mocap => |m| m.pos_g_m[2],
    Range => |m| m.distance_m,
    EstimatedState => |m| m.x[2],
    Setpoint => |m| m.pos_g_m[2],
    Wrench => |m| m.force_b_n[2],
    Plan => |m| m.y_bar[0][2],
    Battery => |m| m.voltage_v,
    LoadCell => |m| m.force_n[2],
    Reference => |m| m.pos_g_m[2],
    Target => |m| m.pos_g_m[2],
    Param => |m| m.value,
    Request => |m| m.params[0];
    Hops, Health, RunControl, Event, Check, Decision, MavlinkFrame
);

/// The command of every vehicle kind: the spin (tilt-quad) and the motor input (quad-x).
impl Corruptible for Actuators {
    fn corrupt(&mut self, nan: bool) {
        self.spin_radps[0] = corrupt_value(nan);
        self.motor_input[0] = corrupt_value(nan);
    }
}

/// The telemetry of every vehicle kind: the spin and the thrust.
impl Corruptible for Esc {
    fn corrupt(&mut self, nan: bool) {
        self.spin_radps[0] = corrupt_value(nan);
        self.thrust_n[0] = corrupt_value(nan);
    }
}
