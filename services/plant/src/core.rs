//! The plant without transport, one variant a vehicle kind (the copper-rs task shape):
//! [`crate::node`] publishes what [`PlantCore::outputs`] gives for a tick, hands it the
//! tick's command, and calls [`PlantCore::advance`]. Each kind's plant is in its own module
//! ([`crate::tilt_quad`], [`crate::quad_x`], [`crate::quad_plus`]); what they share (the
//! ground, the plant's faults, a tick's outputs) is in [`crate::world`].

use crate::quad_plus::QuadPlusPlant;
use crate::quad_x::QuadXPlant;
use crate::tilt_quad::TiltQuadPlant;
use crate::world::TickOutputs;
use ipc_types::Actuators;
use scenario::{Scenario, VehicleConfig};

/// The plant of the scenario's vehicle, its airframe chosen once: one variant a kind.
pub enum PlantCore {
    /// Seed 000's thrust-vectoring quadrotor.
    TiltQuad(Box<TiltQuadPlant>),
    /// Seed 002's X quadrotor.
    QuadX(Box<QuadXPlant>),
    /// Seed 003's "+" quadcopter.
    QuadPlus(Box<QuadPlusPlant>),
}

impl PlantCore {
    /// The plant of a scenario at t = 0.
    pub fn new(sc: &Scenario) -> Self {
        match &sc.vehicle {
            VehicleConfig::TiltQuad(t) => {
                Self::TiltQuad(Box::new(TiltQuadPlant::new(sc, t.params)))
            }
            VehicleConfig::QuadX(q) => Self::QuadX(Box::new(QuadXPlant::new(sc, q))),
            VehicleConfig::QuadPlus(q) => Self::QuadPlus(Box::new(QuadPlusPlant::new(sc, q))),
        }
    }

    /// The truth, the rotor telemetry and the sensor samples of tick `t_ns` (the state the
    /// last [`PlantCore::advance`] reached).
    pub fn outputs(&mut self, t_ns: u64) -> TickOutputs {
        match self {
            Self::TiltQuad(p) => p.outputs(t_ns),
            Self::QuadX(p) => p.outputs(t_ns),
            Self::QuadPlus(p) => p.outputs(t_ns),
        }
    }

    /// The tick's command; false when it is refused (the previous one is held).
    pub fn command(&mut self, a: &Actuators) -> bool {
        match self {
            Self::TiltQuad(p) => p.command(a),
            Self::QuadX(p) => p.command(a),
            Self::QuadPlus(p) => p.command(a),
        }
    }

    /// Realtime: the tick's command was late (the previous one is held).
    pub fn late(&mut self) {
        match self {
            Self::TiltQuad(p) => p.late(),
            Self::QuadX(p) => p.late(),
            Self::QuadPlus(p) => p.late(),
        }
    }

    /// Advances from tick `t_ns` to the next; the mask of clamped actuator values.
    pub fn advance(&mut self, t_ns: u64) -> u32 {
        match self {
            Self::TiltQuad(p) => p.advance(t_ns),
            Self::QuadX(p) => p.advance(t_ns),
            Self::QuadPlus(p) => p.advance(t_ns),
        }
    }
}
