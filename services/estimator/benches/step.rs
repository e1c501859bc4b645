//! The estimator's step cost: `cargo bench -p estimator --bench step`.
//!
//! A 30 s flight of the rigid body (seed 000's PD law tracking a slow Lissajous figure,
//! `estimator::testbed`) through the plant's sensor models at their default noise; every tick the filter takes
//! the IMU sample and whatever motion capture and range arrived, and gives its estimate.
//! Prints the cost of a tick (p50, p99, p99.9, max) and the filter's RMS errors.

/// The test flight the filter's unit tests fly, shared by path (it is not library API).
#[path = "../src/testbed.rs"]
mod testbed;

use estimator::filter::Filter;
use nalgebra::Vector3;
use plant::sensors::Sensors;
use scenario::sensors::{FilterConfig, SensorConfig};
use std::time::Instant;
use vehicle::dynamics::RigidBody;
use vehicle::tilt_quad::VehicleParams;

fn main() {
    let p = VehicleParams::paper();
    let x0 = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut body = RigidBody::from_x(&x0);
    let cfg = SensorConfig::default();
    let mut sensors = Sensors::new(cfg, Vec::new(), 42, p.mass_kg);
    let mut f = Filter::new(FilterConfig::default(), cfg, p.gravity_mps2, &x0, 0);
    let ticks = 30_000u64;
    let mut cost = Vec::with_capacity(ticks as usize);
    let (mut e_pos, mut e_vel, mut e_att) = (0.0, 0.0, 0.0);
    let mut force = Vector3::new(0.0, 0.0, p.weight_n());
    for k in 0..ticks {
        let t_ns = k * ipc_types::TICK_NS;
        let r = sensors.tick(t_ns, &body, &force);
        let t0 = Instant::now();
        if let Some(s) = r.imu {
            f.imu(t_ns, s.gyro, s.accel);
        }
        for m in &r.mocap {
            f.mocap(m.sample_ns, m.pos, m.quat);
        }
        if let Some(s) = r.range {
            f.range(t_ns, s.distance);
        }
        let e = std::hint::black_box(f.estimate());
        cost.push(t0.elapsed().as_nanos() as f64 * 1e-3);
        if k >= 5_000 {
            let d = |a: usize| e.x[a] - [body.pos_g, Vector3::zeros(), body.vel_g][a / 3][a % 3];
            e_pos += (0..3).map(d).map(|v| v * v).sum::<f64>();
            e_vel += (6..9).map(d).map(|v| v * v).sum::<f64>();
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                e.quat_gb[0],
                e.quat_gb[1],
                e.quat_gb[2],
                e.quat_gb[3],
            ));
            e_att += (q.inverse() * body.quat_gb).angle().powi(2);
        }
        let (fb, torque) = testbed::tracking_wrench(&p, t_ns as f64 * 1e-9, &body);
        force = fb;
        body = body.rk4_step(&p.inertial(), &force, &torque, 1e-3);
    }
    let n = (ticks - 5_000) as f64;
    cost.sort_by(f64::total_cmp);
    let pct = |q: f64| cost[((cost.len() - 1) as f64 * q).round() as usize];
    println!(
        "estimator step (filter mode), {ticks} ticks of a 30 s flight at default sensor noise"
    );
    println!(
        "  cost per tick (us): p50 {:.2}  p99 {:.2}  p99.9 {:.2}  max {:.2}",
        pct(0.5),
        pct(0.99),
        pct(0.999),
        cost[cost.len() - 1]
    );
    println!(
        "  RMS error after 5 s: position {:.2} mm, velocity {:.2} mm/s, attitude {:.3} deg",
        (e_pos / n).sqrt() * 1e3,
        (e_vel / n).sqrt() * 1e3,
        (e_att / n).sqrt().to_degrees()
    );
    println!(
        "  gyro bias estimate {:?} (true {:?})",
        f.gyro_bias().as_slice(),
        sensors.imu_biases().0.as_slice()
    );
    println!("  counters {:?}", f.counters);
}
