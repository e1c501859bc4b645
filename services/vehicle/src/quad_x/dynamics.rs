//! The plant model of seed 002 eq. (7)-(13) on the unit quaternion: rotor drag D, the
//! aerodynamic torques A R^T v and B omega, the thrust model (13), and four first-order
//! rotors (6) whose drag torques follow (4) through kappa (5); integrated with classic RK4,
//! the rotor targets held over the step. The battery: open-circuit voltage linear in the
//! charge used, less the internal resistance times the current the rotors' power draws.

use super::params::{BatteryParams, QuadXParams};
use crate::dynamics::RigidBody;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The plant's state: rigid body and rotor thrusts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadXState {
    /// Position, velocity, attitude (body to world), body rates.
    pub body: RigidBody,
    /// Rotor thrusts f_i (N).
    pub thrust_n: [f64; 4],
}

#[derive(Debug, Clone, Copy)]
struct Raw {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    quat: Quaternion<f64>,
    omega: Vector3<f64>,
    f: [f64; 4],
}

impl Raw {
    fn add(&self, d: &Raw, h: f64) -> Raw {
        Raw {
            pos: self.pos + d.pos * h,
            vel: self.vel + d.vel * h,
            quat: self.quat + d.quat * h,
            omega: self.omega + d.omega * h,
            f: std::array::from_fn(|i| self.f[i] + d.f[i] * h),
        }
    }
}

/// The forces and torques on the body at a state (what the accelerometer and the truth
/// report).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Loads {
    /// Every non-gravitational force, body frame (N): the rotors' thrust with (13)'s k_h
    /// term along z, and the rotor drag -m D R^T v. The accelerometer measures it over m
    /// (seed 002 App. C).
    pub force_b: Vector3<f64>,
    /// The rotors' torque eta of (1) (N m).
    pub rotor_torque_b: Vector3<f64>,
    /// The aerodynamic torque -A R^T v - B omega, and the propellers' gyroscopic torque
    /// -tau_g = -omega x sum h_i (N m).
    pub aero_torque_b: Vector3<f64>,
}

/// The rotors' angular momentum about body z (N m s): rotor i spins at
/// omega_max sqrt(f_i / f_max), rotors 1 and 3 clockwise seen from above (their drag torque
/// on the body is +z, their momentum -z), 2 and 4 the other way.
pub fn rotor_momentum(p: &QuadXParams, f: &[f64; 4]) -> f64 {
    let j = p.drag.rotor_inertia_kgm2;
    if j == 0.0 {
        return 0.0;
    }
    let f_max = p.thrust_range_n()[1];
    let speed = |fi: f64| p.drag.rotor_speed_max_radps * (fi.max(0.0) / f_max).sqrt();
    j * (-speed(f[0]) + speed(f[1]) - speed(f[2]) + speed(f[3]))
}

fn loads(
    p: &QuadXParams,
    rot: &Matrix3<f64>,
    vel: &Vector3<f64>,
    omega: &Vector3<f64>,
    f: &[f64; 4],
) -> Loads {
    let m = p.mass_kg;
    let v_b = rot.transpose() * vel;
    let vh = v_b[0] + v_b[1];
    let c = f.iter().sum::<f64>() / m + p.drag.k_h * vh * vh;
    let d = Vector3::from(p.drag.d);
    let force_b = Vector3::new(0.0, 0.0, m * c) - m * d.component_mul(&v_b);
    let (eta, _) = p.wrench_of_thrusts(f);
    let [a12, a21] = p.drag.a_xy;
    let av = Vector3::new(a12 * v_b[1], a21 * v_b[0], 0.0);
    let h = Vector3::new(0.0, 0.0, rotor_momentum(p, f));
    let aero = -av - Vector3::from(p.drag.b).component_mul(omega) - omega.cross(&h);
    Loads {
        force_b,
        rotor_torque_b: eta,
        aero_torque_b: aero,
    }
}

/// An external force (ground frame, N) and torque (body frame, N m) on the body: gusts and
/// pushes of the scenario's perturbations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct External {
    /// Force, ground frame (N).
    pub force_g: Vector3<f64>,
    /// Torque, body frame (N m).
    pub torque_b: Vector3<f64>,
}

fn derivative(p: &QuadXParams, s: &Raw, target: &[f64; 4], ext: &External) -> Raw {
    let rot = UnitQuaternion::from_quaternion(s.quat)
        .to_rotation_matrix()
        .into_inner();
    let l = loads(p, &rot, &s.vel, &s.omega, &s.f);
    let j = Vector3::from(p.inertia_kgm2);
    let jw = j.component_mul(&s.omega);
    let alpha = p.motor_time_constant_s;
    Raw {
        pos: s.vel,
        vel: (rot * l.force_b + ext.force_g) / p.mass_kg - Vector3::new(0.0, 0.0, p.gravity_mps2),
        quat: s.quat * Quaternion::from_parts(0.0, s.omega) * 0.5,
        omega: (l.rotor_torque_b + l.aero_torque_b + ext.torque_b - s.omega.cross(&jw))
            .component_div(&j),
        f: std::array::from_fn(|i| (target[i] - s.f[i]) / alpha),
    }
}

impl QuadXState {
    /// At rest at `pos` and attitude `quat`, the rotors at `thrust_n`.
    pub fn at_rest(pos: Vector3<f64>, quat: UnitQuaternion<f64>, thrust_n: [f64; 4]) -> Self {
        Self {
            body: RigidBody {
                pos_g: pos,
                vel_g: Vector3::zeros(),
                quat_gb: quat,
                omega_b: Vector3::zeros(),
            },
            thrust_n,
        }
    }

    /// One RK4 step of `h` with the rotor thrust targets (the thrust each motor's input
    /// produces at the battery's voltage) held.
    pub fn rk4_step(&self, p: &QuadXParams, target: &[f64; 4], ext: &External, h: f64) -> Self {
        let s0 = Raw {
            pos: self.body.pos_g,
            vel: self.body.vel_g,
            quat: *self.body.quat_gb.quaternion(),
            omega: self.body.omega_b,
            f: self.thrust_n,
        };
        let k1 = derivative(p, &s0, target, ext);
        let k2 = derivative(p, &s0.add(&k1, h / 2.0), target, ext);
        let k3 = derivative(p, &s0.add(&k2, h / 2.0), target, ext);
        let k4 = derivative(p, &s0.add(&k3, h), target, ext);
        let mut sum = k1;
        for (k, w) in [(&k2, 2.0), (&k3, 2.0), (&k4, 1.0)] {
            sum = Raw {
                pos: sum.pos + k.pos * w,
                vel: sum.vel + k.vel * w,
                quat: sum.quat + k.quat * w,
                omega: sum.omega + k.omega * w,
                f: std::array::from_fn(|i| sum.f[i] + k.f[i] * w),
            };
        }
        let s = s0.add(&sum, h / 6.0);
        Self {
            body: RigidBody {
                pos_g: s.pos,
                vel_g: s.vel,
                quat_gb: UnitQuaternion::from_quaternion(s.quat),
                omega_b: s.omega,
            },
            thrust_n: s.f,
        }
    }

    /// The loads at this state.
    pub fn loads(&self, p: &QuadXParams) -> Loads {
        let rot = self.body.quat_gb.to_rotation_matrix().into_inner();
        loads(
            p,
            &rot,
            &self.body.vel_g,
            &self.body.omega_b,
            &self.thrust_n,
        )
    }
}

/// The battery's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// Its parameters.
    pub params: BatteryParams,
    /// Charge used (A h).
    pub used_ah: f64,
    /// Terminal voltage at the last step (V).
    pub voltage_v: f64,
    /// Current at the last step (A).
    pub current_a: f64,
}

impl Battery {
    /// A pack at its initial charge, no load.
    pub fn new(params: BatteryParams) -> Self {
        let mut b = Self {
            params,
            used_ah: params.used_ah,
            voltage_v: 0.0,
            current_a: 0.0,
        };
        b.voltage_v = b.open_circuit_v();
        b
    }

    /// Open-circuit voltage at the charge used: linear from full to empty (and on below
    /// empty, the same slope: the model does not hold there, a flight should not get there).
    pub fn open_circuit_v(&self) -> f64 {
        let p = &self.params;
        p.full_v - (p.full_v - p.empty_v) * self.used_ah / p.capacity_ah
    }

    /// Electric power the rotors draw at thrusts `f` (W): the ideal induced power of
    /// momentum theory, f^1.5 / sqrt(2 rho A), over the overall efficiency.
    pub fn power_w(&self, f: &[f64; 4]) -> f64 {
        let p = &self.params;
        let k = (2.0 * p.air_density_kgpm3 * p.rotor_area_m2).sqrt();
        f.iter().map(|fi| fi.max(0.0).powf(1.5)).sum::<f64>() / k / p.efficiency
    }

    /// Draws power `w` (W) for `h` (s): the terminal voltage solves v = v_oc - R w / v.
    pub fn step(&mut self, w: f64, h: f64) {
        let voc = self.open_circuit_v();
        let r = self.params.resistance_ohm;
        let disc = voc * voc - 4.0 * r * w;
        self.voltage_v = if disc > 0.0 {
            0.5 * (voc + disc.sqrt())
        } else {
            0.5 * voc
        };
        self.current_a = w / self.voltage_v;
        self.used_ah += self.current_a * h / 3600.0;
    }

    /// The thrust a motor input commanding `f` at the identified voltage produces now:
    /// f / (k1v v + k0v) (seed 002 section 4.4).
    pub fn produced(&self, f: f64) -> f64 {
        f / self.params.thrust_ratio(self.voltage_v)
    }
}
