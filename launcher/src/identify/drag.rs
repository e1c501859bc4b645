//! The rotor drag of seed 002 from a flight (its eqs. (8) and (13)), from the recording of a
//! quad-x trajectory flight that excites it (the circle at 4 m/s): per tick, the
//! accelerometer's specific force a (`plant/imu`, body frame), the rotors' thrusts f_i as
//! the speed controllers report them (`plant/esc`), and the estimate's velocity and
//! attitude (`estimator/state`), v_b = R^T v. The body-frame model of the specific force,
//!
//!   a_x = b_x - d_x v_bx,   a_y = b_y - d_y v_by,
//!   a_z - sum(f_i) / m = b_z + k_h v_h^2 - d_z v_bz,   v_h = v_bx + v_by,
//!
//! is linear in (d_x, d_y, d_z, k_h) and the accelerometer's biases b: one least-squares fit
//! an axis. m is the model's mass (`[model]` over `[vehicle]`), which the fit takes as known.

use super::fit::{self, Estimate};
use ipc_types::{Esc, EstimatedState, Imu};
use vehicle::Vector3;

/// What a flight gives of the rotor drag.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DragFit {
    /// d_x, d_y, d_z of D (1/s).
    pub rotor_drag_per_s: [Estimate; 3],
    /// k_h (1/m).
    pub thrust_kh_per_m: Estimate,
    /// The accelerometer's biases b (m/s^2).
    pub accel_bias_mps2: [f64; 3],
    /// The ticks fitted.
    pub ticks: usize,
    /// The largest body-frame horizontal speed of the flight (m/s).
    pub max_speed_mps: f64,
    /// RMS residual of each axis (m/s^2).
    pub rms_mps2: [f64; 3],
}

/// Fits the rotor drag to a flight's samples (each sorted by time); Err says why not.
pub fn fit(
    imu: &[Imu],
    esc: &[Esc],
    state: &[EstimatedState],
    mass_kg: f64,
) -> Result<DragFit, String> {
    let find_esc = |t: u64| {
        esc.binary_search_by_key(&t, |m| m.header.sim_time_ns)
            .ok()
            .map(|i| &esc[i])
    };
    let find_state = |t: u64| {
        state
            .binary_search_by_key(&t, |m| m.header.sim_time_ns)
            .ok()
            .map(|i| &state[i])
    };
    let (mut rx, mut ry, mut rz) = (Vec::new(), Vec::new(), Vec::new());
    let (mut yx, mut yy, mut yz) = (Vec::new(), Vec::new(), Vec::new());
    let mut max_speed: f64 = 0.0;
    for m in imu {
        let t = m.header.sim_time_ns;
        let (Some(e), Some(s)) = (find_esc(t), find_state(t)) else {
            continue;
        };
        let q = vehicle::rotation::quat_from_array(s.quat_gb);
        let v_b = q.inverse() * Vector3::new(s.x[6], s.x[7], s.x[8]);
        let vh = v_b[0] + v_b[1];
        max_speed = max_speed.max(v_b[0].hypot(v_b[1]));
        rx.push(vec![1.0, -v_b[0]]);
        yx.push(m.accel_mps2[0]);
        ry.push(vec![1.0, -v_b[1]]);
        yy.push(m.accel_mps2[1]);
        rz.push(vec![1.0, vh * vh, -v_b[2]]);
        yz.push(m.accel_mps2[2] - e.thrust_n.iter().sum::<f64>() / mass_kg);
    }
    if rx.len() < 1000 {
        return Err(format!(
            "too short: {} ticks with the IMU, the speed controllers and the estimate together (at least 1000, a second)",
            rx.len()
        ));
    }
    if max_speed < 1.0 {
        return Err(format!(
            "the flight does not excite the rotor drag: its body-frame horizontal speed stays below {max_speed:.2} m/s (at least 1 m/s; the circle flies at 4 m/s)"
        ));
    }
    let bad = || "the drag cannot be fitted (the flight's velocity does not vary)".to_string();
    let fx = fit::least_squares(&rx, &yx).ok_or_else(bad)?;
    let fy = fit::least_squares(&ry, &yy).ok_or_else(bad)?;
    let fz = fit::least_squares(&rz, &yz).ok_or_else(bad)?;
    Ok(DragFit {
        rotor_drag_per_s: [fx.coef[1], fy.coef[1], fz.coef[2]],
        thrust_kh_per_m: fz.coef[1],
        accel_bias_mps2: [fx.coef[0].value, fy.coef[0].value, fz.coef[0].value],
        ticks: rx.len(),
        max_speed_mps: max_speed,
        rms_mps2: [fx.rms, fy.rms, fz.rms],
    })
}

impl DragFit {
    /// The `[model]` table of the fit: D and k_h.
    pub fn model_toml(&self, recording: &str) -> String {
        // Drag takes energy out: a coefficient the noise puts below zero (d_z of a level
        // flight, 0 in seed 002's vehicle) is written as 0, the physical range's end.
        let d = self.rotor_drag_per_s.map(|e| e.value.max(0.0));
        format!(
            "# Identified by `launcher identify` from {recording} (the rotor drag from a flight):\n\
             # the services' model of the vehicle, over the scenario's [vehicle] (the plant's truth).\n\
             # Extend this file from a scenario to fly on it.\n\n[model]\n\
             rotor-drag-per-s = [{:e}, {:e}, {:e}]\nthrust-kh-per-m = {:e}\n",
            d[0],
            d[1],
            d[2],
            self.thrust_kh_per_m.value.max(0.0)
        )
    }
}
