//! `[vehicle]` once read: the kinds of vehicle, each kind's configuration, and what every
//! service asks of the vehicle (its rotor limits and thrust, gravity, hover).

use crate::{quad_plus, quad_x};
use serde::Deserialize;
use vehicle::tilt_quad::VehicleParams;

/// The kinds of vehicle a scenario can fly, `[vehicle] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VehicleKind {
    /// The thrust-vectoring quadrotor of seed 000.
    TiltQuad,
    /// The conventional X quadrotor of seed 002.
    QuadX,
    /// The "+" quadcopter of seed 003.
    QuadPlus,
}

impl VehicleKind {
    /// The name in scenario files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::TiltQuad => "tilt-quad",
            Self::QuadX => "quad-x",
            Self::QuadPlus => "quad-plus",
        }
    }
}

/// The thrust-vectoring quadrotor of seed 000: `[vehicle] kind = "tilt-quad"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltQuadConfig {
    /// Its parameters (seed 000 section 4).
    pub params: VehicleParams,
    /// Whether the bounds are enforced (mixer allocates inside them, plant clamps).
    pub actuator_limits: bool,
}

/// The vehicle of a scenario, one variant a kind. Each service chooses its part of the
/// vehicle (airframe, flight law, allocation, prediction model) from it once.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)] // chosen once per process
pub enum VehicleConfig {
    /// `kind = "tilt-quad"`.
    TiltQuad(TiltQuadConfig),
    /// `kind = "quad-x"`.
    QuadX(quad_x::QuadXConfig),
    /// `kind = "quad-plus"`.
    QuadPlus(quad_plus::QuadPlusConfig),
}

impl VehicleConfig {
    /// The wire's Euler 1-2-3 of a mission item's attitude: a quad-plus's items are on seed
    /// 003's Z-Y-X angles (its (1)), every other kind's on the stack's 1-2-3.
    pub fn wire_euler(&self, euler: [f64; 3]) -> [f64; 3] {
        match self {
            Self::QuadPlus(_) => {
                let e = vehicle::rotation::euler_123_of_zyx(&vehicle::Vector3::from(euler));
                [e[0], e[1], e[2]]
            }
            _ => euler,
        }
    }

    /// The kind.
    pub const fn kind(&self) -> VehicleKind {
        match self {
            Self::TiltQuad(_) => VehicleKind::TiltQuad,
            Self::QuadX(_) => VehicleKind::QuadX,
            Self::QuadPlus(_) => VehicleKind::QuadPlus,
        }
    }

    /// Local gravity g (m/s^2): every kind has one.
    pub const fn gravity_mps2(&self) -> f64 {
        match self {
            Self::TiltQuad(t) => t.params.gravity_mps2,
            Self::QuadX(q) => q.params.gravity_mps2,
            Self::QuadPlus(q) => q.params.gravity_mps2,
        }
    }

    /// Total mass m (kg).
    pub const fn mass_kg(&self) -> f64 {
        match self {
            Self::TiltQuad(t) => t.params.mass_kg,
            Self::QuadX(q) => q.params.mass_kg,
            Self::QuadPlus(q) => q.params.mass_kg,
        }
    }

    /// Whether the actuator bounds are enforced (a `quad-x`'s are physical: always).
    pub const fn actuator_limits(&self) -> bool {
        match self {
            Self::TiltQuad(t) => t.actuator_limits,
            Self::QuadX(_) | Self::QuadPlus(_) => true,
        }
    }

    /// Whether a run of this vehicle has topic `t` (the battery and the reference only for
    /// the vehicles that have them).
    pub fn has_topic(&self, t: ipc_types::Topic) -> bool {
        use ipc_types::Topic;
        match (self, t) {
            (Self::QuadX(q), Topic::PlantBattery) => q.params.battery.is_some(),
            (Self::QuadX(_), Topic::CommanderReference) => true,
            (_, Topic::PlantBattery | Topic::CommanderReference) => false,
            // A stand's, not a vehicle's: `Scenario::has_topic`.
            (_, Topic::PlantLoadCell) => false,
            _ => true,
        }
    }
}

/// What a vehicle's rotors may do: the bounds the report draws and counts violations of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorLimits {
    /// Spin rate bounds (rad/s).
    pub spin_radps: (f64, f64),
    /// Bounds of the two tilt angles (eps, eta) (rad); `None` for rotors that do not tilt.
    pub tilts_rad: Option<[(f64, f64); 2]>,
    /// Thrust bounds of one rotor (N), at the voltage its map was identified at.
    pub thrust_n: (f64, f64),
}

/// One rotor's thrust as the 3D view draws it, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorThrust {
    /// Where it acts (m).
    pub at_m: [f64; 3],
    /// The force (N).
    pub force_n: [f64; 3],
}

impl VehicleConfig {
    /// Why the vehicle cannot hover at attitude `euler` (rad) within its rotor limits, or
    /// `None` when it can.
    pub fn hover_refusal(&self, euler: [f64; 3]) -> Option<String> {
        match self {
            Self::TiltQuad(tq) => {
                vehicle::tilt_quad::rotor::hover_at(&tq.params, euler)
                    .err()
                    .map(|(k, r)| {
                        format!(
                            "is an attitude the rotor limits cannot hover at: rotor {} would need spin {:.1} rad/s, eps {:.3} rad, eta {:.3} rad",
                            k + 1,
                            r.spin_radps,
                            r.eps_rad,
                            r.eta_rad
                        )
                    })
            }
            Self::QuadX(_) | Self::QuadPlus(_) => {
                (euler[0].abs() > 1e-9 || euler[1].abs() > 1e-9).then(|| {
                    format!(
                        "is a tilted attitude (roll {}, pitch {} rad): a {} hovers level only",
                        euler[0],
                        euler[1],
                        self.kind().name()
                    )
                })
            }
        }
    }

    /// The rotors' bounds.
    pub fn rotor_limits(&self) -> RotorLimits {
        match self {
            Self::TiltQuad(t) => {
                let p = &t.params;
                RotorLimits {
                    spin_radps: (p.spin_min_radps, p.spin_max_radps),
                    tilts_rad: Some([
                        (p.eps_min_rad, p.eps_max_rad),
                        (p.eta_min_rad, p.eta_max_rad),
                    ]),
                    thrust_n: (0.0, p.kf * p.spin_max_radps * p.spin_max_radps),
                }
            }
            Self::QuadX(q) => {
                let [lo, hi] = q.params.thrust_range_n();
                RotorLimits {
                    spin_radps: (0.0, 0.0),
                    tilts_rad: None,
                    thrust_n: (lo, hi),
                }
            }
            Self::QuadPlus(q) => {
                let w = q.params.speed_max_radps();
                RotorLimits {
                    spin_radps: (0.0, w),
                    tilts_rad: None,
                    thrust_n: (0.0, q.params.k * w * w),
                }
            }
        }
    }

    /// Each rotor's thrust at the rotor state of a truth message.
    pub fn rotor_thrusts(&self, t: &ipc_types::Truth) -> Vec<RotorThrust> {
        match self {
            Self::TiltQuad(tq) => {
                use vehicle::tilt_quad::rotor::{
                    RotorState, arm_vector, rotor_frame, thrust_vector,
                };
                (0..4)
                    .map(|k| {
                        let r = RotorState {
                            spin_radps: t.spin_radps[k],
                            eps_rad: t.tilt_eps_rad[k],
                            eta_rad: t.tilt_eta_rad[k],
                        };
                        let f = rotor_frame(k + 1) * thrust_vector(&tq.params, &r);
                        RotorThrust {
                            at_m: arm_vector(&tq.params, k + 1).into(),
                            force_n: f.into(),
                        }
                    })
                    .collect()
            }
            Self::QuadX(q) => {
                // Seed 002 Fig. 2: rotors at (+-l/sqrt2, +-l/sqrt2), 1 front left, 2 front
                // right, 3 rear right, 4 rear left; thrust along body z.
                let s = q.params.arm_m * std::f64::consts::FRAC_1_SQRT_2;
                let at = [[s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0], [-s, s, 0.0]];
                (0..4)
                    .map(|k| RotorThrust {
                        at_m: at[k],
                        force_n: [0.0, 0.0, t.rotor_thrust_n[k]],
                    })
                    .collect()
            }
            Self::QuadPlus(q) => (0..4)
                .map(|k| RotorThrust {
                    at_m: vehicle::quad_plus::model::motor_position(&q.params, k).into(),
                    force_n: [0.0, 0.0, q.params.k * t.spin_radps[k] * t.spin_radps[k]],
                })
                .collect(),
        }
    }

    /// One rotor's share of the weight (N): the thrust of each rotor in a level hover.
    pub fn hover_thrust_per_rotor_n(&self) -> f64 {
        match self {
            Self::TiltQuad(t) => t.params.weight_n() / 4.0,
            Self::QuadX(q) => q.params.weight_n() / 4.0,
            Self::QuadPlus(q) => q.params.weight_n() / 4.0,
        }
    }
}
