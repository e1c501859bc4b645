//! The PD flight control (29)-(30) of seed 000 section 4: u = h(x, y_bar).

use super::params::{Gains, VehicleParams};
use crate::OutputCommand;
use crate::rotation::{attitude_matrix, wrap_angle};
use nalgebra::Vector3;

/// u = h(x, y_bar): the body force of (30) rotated into the body frame, and the torque of
/// (29). The attitude error is wrapped to (-pi, pi] per angle, which equals the paper's plain
/// difference for the small errors it flies and avoids a 2 pi jump in yaw.
pub fn pd_control(
    p: &VehicleParams,
    k: &Gains,
    x: &[f64; 12],
    y: &OutputCommand,
) -> (Vector3<f64>, Vector3<f64>) {
    let r = Vector3::new(x[0], x[1], x[2]);
    let e = Vector3::new(x[3], x[4], x[5]);
    let v = Vector3::new(x[6], x[7], x[8]);
    let w = Vector3::new(x[9], x[10], x[11]);
    let j = Vector3::from(p.inertia_kgm2);
    let att_err = (y.euler - e).map(wrap_angle);
    // (29): tau = J [k1 (alpha_bar - alpha) - k2 omega] + omega x (J omega)
    let torque = (att_err * k.k1 - w * k.k2).component_mul(&j) + w.cross(&j.component_mul(&w));
    // (30): f_g = m [k3 (r_bar - r) - k4 v + g e3], then f_b = D^{b/g} f_g
    let force_g =
        ((y.pos_g - r) * k.k3 - v * k.k4 + Vector3::new(0.0, 0.0, p.gravity_mps2)) * p.mass_kg;
    let force_b = attitude_matrix(&e) * force_g;
    (force_b, torque)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::euler_state_derivative;

    /// Closing (29)-(30) on (16) must give the linear error dynamics the paper designs:
    /// r_ddot = k3 (r_bar - r) - k4 v and omega_dot = k1 (alpha_bar - alpha) - k2 omega.
    #[test]
    fn closed_loop_is_the_designed_linear_dynamics() {
        let p = VehicleParams::paper();
        let k = Gains::paper();
        let x = [
            0.1, -0.2, 0.9, 0.05, -0.04, 0.3, 0.2, 0.1, -0.3, 0.4, -0.2, 0.1,
        ];
        let y = OutputCommand {
            pos_g: Vector3::new(1.0, 0.0, 1.0),
            euler: Vector3::zeros(),
        };
        let (f, t) = pd_control(&p, &k, &x, &y);
        let d = euler_state_derivative(&p.inertial(), &x, &f, &t);
        for a in 0..3 {
            let acc = k.k3 * (y.pos_g[a] - x[a]) - k.k4 * x[6 + a];
            assert!(
                (d[6 + a] - acc).abs() < 1e-9,
                "axis {a}: {} vs {acc}",
                d[6 + a]
            );
            let wdot = k.k1 * (y.euler[a] - x[3 + a]) - k.k2 * x[9 + a];
            assert!(
                (d[9 + a] - wdot).abs() < 1e-9,
                "axis {a}: {} vs {wdot}",
                d[9 + a]
            );
        }
    }

    #[test]
    fn hover_command_at_the_setpoint_is_the_weight() {
        let p = VehicleParams::paper();
        let x = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let y = OutputCommand {
            pos_g: Vector3::new(1.0, 0.0, 1.0),
            euler: Vector3::zeros(),
        };
        let (f, t) = pd_control(&p, &Gains::paper(), &x, &y);
        assert!((f - Vector3::new(0.0, 0.0, p.weight_n())).norm() < 1e-12);
        assert!(t.norm() < 1e-12);
    }
}
