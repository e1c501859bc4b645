//! The `rpg` flight law of a `quad-x` (seed 002 section 4): reference inputs from the
//! trajectory by differential flatness with rotor drag, the high-level position law
//! (47)-(56), the quaternion attitude law (57)-(59), and the LQR body-rate law (60)-(63)
//! whose gains come from the Riccati equation at start-up. The torque estimate of (63)
//! follows the commanded torques through the motors' first-order response (6) and (11), or
//! comes from the rotor thrusts the speed controllers report, through (1).
//!
//! Delay compensation (seed 002's section 4.3, a TODO there): a state predictor looks
//! `delay-compensation-s` ahead. It moves the estimate over the delay with the model of
//! (7)-(11) under the torque already commanded and still to come out of the motors (the
//! torque estimate relaxing toward the last command) and the collective thrust in force,
//! and the law then tracks the reference of that later time from the predicted state, so
//! its command is right for when the motors have made it.

use ipc_types::Reference;
use nalgebra::{Rotation3, SMatrix, UnitQuaternion, Vector3};
use scenario::quad_x::{RpgControl, TorqueEstimate};
use vehicle::quad_x::QuadXParams;
use vehicle::quad_x::control::{
    BodyState, attitude_feedback, body_rate_torque, high_level, lqr_gain,
};
use vehicle::quad_x::rotor::torque_of;
use vehicle::trajectory::FlatOutput;

/// The law's state.
#[derive(Debug, Clone)]
pub struct RpgLaw {
    params: QuadXParams,
    control: RpgControl,
    k_lqr: SMatrix<f64, 3, 6>,
    /// The torque the motors are making (N m): the estimate of (63).
    eta: Vector3<f64>,
    /// The mass-normalised collective thrust the motors are making (m/s^2), by the same
    /// first-order response, for the predictor.
    thrust: f64,
    /// The last torque commanded, and its tick.
    last: Option<(u64, Vector3<f64>, f64)>,
    /// The newest rotor thrusts reported (`plant/esc`).
    esc: Option<[f64; 4]>,
    /// The reference of the last tick, for `commander/reference`.
    reference: Option<Reference>,
}

impl RpgLaw {
    /// The cascade's gains, to set in flight (the LQR's Q is not read again: its gain is
    /// solved once).
    pub fn gains_mut(&mut self) -> &mut vehicle::quad_x::control::RpgGains {
        &mut self.control.gains
    }

    /// The cascade's gains.
    pub fn gains(&self) -> &vehicle::quad_x::control::RpgGains {
        &self.control.gains
    }

    /// The law of a vehicle with the scenario's options; `None` when the Riccati equation
    /// has no stabilising solution (validation refuses such a Q).
    pub fn new(params: QuadXParams, control: RpgControl) -> Option<Self> {
        Some(Self {
            k_lqr: lqr_gain(&params, &control.gains.lqr_q)?,
            params,
            control,
            eta: Vector3::zeros(),
            thrust: params.gravity_mps2,
            last: None,
            esc: None,
            reference: None,
        })
    }

    /// The LQR gain in use.
    pub fn k_lqr(&self) -> &SMatrix<f64, 3, 6> {
        &self.k_lqr
    }

    /// The vehicle.
    pub fn params(&self) -> &QuadXParams {
        &self.params
    }

    /// Rotor thrusts from the speed controllers.
    pub fn esc(&mut self, thrust_n: [f64; 4]) {
        self.esc = Some(thrust_n);
    }

    /// The reference the last command tracked.
    pub fn reference(&self) -> Option<Reference> {
        self.reference
    }

    /// The torque estimate at `t_ns`: the last command's response through (11), or the
    /// telemetry's torque through (1).
    fn torque_estimate(&mut self, t_ns: u64) -> Vector3<f64> {
        if self.control.torque_estimate == TorqueEstimate::Esc
            && let Some(f) = self.esc
        {
            self.eta = torque_of(&self.params, &f);
            return self.eta;
        }
        if let Some((t0, eta_cmd, c_cmd)) = self.last
            && t_ns > t0
        {
            let dt = (t_ns - t0) as f64 * 1e-9;
            let k = 1.0 - (-dt / self.params.motor_time_constant_s).exp();
            self.eta += k * (eta_cmd - self.eta);
            self.thrust += k * (c_cmd - self.thrust);
        }
        self.eta
    }

    /// Predicts state `s` `tau` ahead under the torque and thrust estimates relaxing toward
    /// the last commands through the motors' response (the state predictor of section 4.3).
    fn predict(&self, s: &BodyState, tau: f64) -> BodyState {
        let Some((_, eta_cmd, c_cmd)) = self.last else {
            return *s;
        };
        let p = &self.params;
        let j = Vector3::from(p.inertia_kgm2);
        let d = if self.control.drag_compensation {
            Vector3::from(p.drag.d)
        } else {
            Vector3::zeros()
        };
        let steps = (tau / 1e-3).ceil().max(1.0) as usize;
        let h = tau / steps as f64;
        let k = 1.0 - (-h / p.motor_time_constant_s).exp();
        let k_h = if self.control.drag_compensation {
            p.drag.k_h
        } else {
            0.0
        };
        let mut x = *s;
        let mut eta = self.eta;
        let mut c = self.thrust;
        for _ in 0..steps {
            let rot = x.quat.to_rotation_matrix().into_inner();
            let v_b = rot.transpose() * x.vel;
            let vh = v_b[0] + v_b[1];
            let thrust = Vector3::new(0.0, 0.0, c + k_h * vh * vh);
            let acc =
                rot * (thrust - d.component_mul(&v_b)) - Vector3::new(0.0, 0.0, p.gravity_mps2);
            let w_dot = (eta - x.omega.cross(&j.component_mul(&x.omega))).component_div(&j);
            x.pos += x.vel * h + 0.5 * acc * h * h;
            x.vel += acc * h;
            x.quat *= UnitQuaternion::from_scaled_axis(x.omega * h + 0.5 * w_dot * h * h);
            x.omega += w_dot * h;
            eta += k * (eta_cmd - eta);
            c += k * (c_cmd - c);
        }
        x
    }

    /// The body force and torque that track reference `r` (a function of time) from state
    /// `s` at `t_ns`.
    pub fn track(
        &mut self,
        t_ns: u64,
        s: &BodyState,
        r: &dyn Fn(u64) -> FlatOutput,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let eta = self.torque_estimate(t_ns);
        let tau = self.control.delay_compensation_s;
        let (s_used, t_ref) = if tau > 0.0 {
            (self.predict(s, tau), t_ns + (tau * 1e9).round() as u64)
        } else {
            (*s, t_ns)
        };
        let reference = r(t_ref);
        // `commander/reference` carries the reference of this tick, also when the law looks
        // ahead.
        let now = if t_ref == t_ns { reference } else { r(t_ns) };
        let p = &self.params;
        let hl = high_level(
            p,
            &self.control.gains,
            &s_used,
            &reference,
            self.control.drag_compensation,
        );
        let q_des =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(hl.rot_des));
        let w_fb = attitude_feedback(&self.control.gains, &s_used.quat, &q_des);
        let eta_des = body_rate_torque(
            p,
            &self.k_lqr,
            &hl.omega_des,
            &w_fb,
            &hl.omega_dot_des,
            &s_used.omega,
            &eta,
        );
        let c = hl.thrust_cmd.max(0.0);
        self.last = Some((t_ns, eta_des, c));
        let inputs = if t_ref == t_ns {
            hl.reference
        } else {
            let (d, k_h) = match self.control.drag_compensation {
                true => (p.drag.d, p.drag.k_h),
                false => ([0.0; 3], 0.0),
            };
            let rot = s.quat.to_rotation_matrix().into_inner();
            vehicle::quad_x::flatness::reference_inputs(&now, d, k_h, p.gravity_mps2, Some(&rot))
        };
        let q_ref =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(inputs.rot));
        let qr = q_ref.quaternion();
        self.reference = Some(Reference {
            pos_g_m: now.pos.into(),
            vel_g_mps: now.vel.into(),
            acc_g_mps2: now.acc.into(),
            jerk_g_mps3: now.jerk.into(),
            snap_g_mps4: now.snap.into(),
            heading: [now.heading, now.heading_rate, now.heading_acc],
            quat_gb: [qr.w, qr.i, qr.j, qr.k],
            omega_b_radps: inputs.omega.into(),
            omega_dot_b_radps2: inputs.omega_dot.into(),
            thrust_mps2: inputs.thrust,
            thrust_cmd_mps2: c,
            ..Reference::default()
        });
        (Vector3::new(0.0, 0.0, p.mass_kg * c), eta_des)
    }

    /// g (m/s^2).
    pub fn gravity_mps2(&self) -> f64 {
        self.params.gravity_mps2
    }
}

/// The body state of an estimate's x and quaternion.
pub fn body_state(x: &[f64; 12], quat: &[f64; 4]) -> BodyState {
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        quat[0], quat[1], quat[2], quat[3],
    ));
    BodyState {
        pos: Vector3::new(x[0], x[1], x[2]),
        vel: Vector3::new(x[6], x[7], x[8]),
        quat: q,
        omega: Vector3::new(x[9], x[10], x[11]),
    }
}
