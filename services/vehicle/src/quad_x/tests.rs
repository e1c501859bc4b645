//! Checks of the quad-x math against independent computations: finite differences of the
//! reference orientation, an open-loop flight on the plant model, the Riccati residual and
//! the closed loop's eigenvalues.

use super::control::{RpgGains, lqr_gain, rate_model};
use super::dynamics::QuadXState;
use super::flatness::reference_inputs;
use super::lqr;
use super::params::QuadXParams;
use super::rotor::mix_iterative;
use crate::trajectory::Trajectory;
use nalgebra::{DMatrix, Matrix3, Rotation3, UnitQuaternion, Vector3};

fn circle() -> Trajectory {
    Trajectory::circle(Vector3::new(0.0, 0.0, 1.0), 1.8, 4.0, 3.0, 2.0, 0.3)
}

fn lemniscate_with_yaw() -> Trajectory {
    // A min-snap path with heading changes exercises (26) and (44) with psi' != 0.
    let pts = [
        [0.0, 0.0, 1.0, 0.0],
        [2.0, 1.0, 1.5, 1.0],
        [0.0, 2.0, 1.0, -0.5],
        [-1.0, 0.0, 2.0, 0.5],
    ];
    Trajectory::MinSnap(
        crate::trajectory::MinSnap::new(&pts, &[0.0, 1.2, 2.4, 4.0]).expect("solves"),
    )
}

#[test]
fn reference_rates_and_accelerations_match_finite_differences() {
    let p = QuadXParams::reference();
    let d = p.drag.d;
    let (k_h, g) = (p.drag.k_h, p.gravity_mps2);
    for tr in [circle(), lemniscate_with_yaw()] {
        let end = tr.duration_s();
        let h = 1e-5;
        for k in 1..100 {
            let t = end * k as f64 / 100.0 + 1e-3;
            let at = |t: f64| reference_inputs(&tr.sample(t), d, k_h, g, None);
            let (a, m, b) = (at(t - h), at(t), at(t + h));
            assert!(m.singular.is_none());
            // omega^ = R^T R'.
            let rdot = (b.rot - a.rot) / (2.0 * h);
            let w = m.rot.transpose() * rdot;
            let w_fd = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            assert!(
                (w_fd - m.omega).norm() < 1e-6 * (1.0 + m.omega.norm()),
                "t = {t}: {} vs {w_fd}",
                m.omega
            );
            let wd_fd = (b.omega - a.omega) / (2.0 * h);
            assert!(
                (wd_fd - m.omega_dot).norm() < 1e-5 * (1.0 + m.omega_dot.norm()),
                "t = {t}: {} vs {wd_fd}",
                m.omega_dot
            );
            let cd_fd = (b.thrust - a.thrust) / (2.0 * h);
            assert!((cd_fd - m.thrust_rate).abs() < 1e-5 * (1.0 + m.thrust_rate.abs()));
            // The orientation satisfies (14), (15) and the heading.
            let s = tr.sample(t);
            let alpha = s.acc + g * Vector3::z() + d[0] * s.vel;
            let beta = s.acc + g * Vector3::z() + d[1] * s.vel;
            assert!(m.rot.column(0).dot(&alpha).abs() < 1e-9);
            assert!(m.rot.column(1).dot(&beta).abs() < 1e-9);
            let yc = Vector3::new(-s.heading.sin(), s.heading.cos(), 0.0);
            assert!(m.rot.column(0).dot(&yc).abs() < 1e-12);
            assert!((m.rot.transpose() * m.rot - Matrix3::identity()).norm() < 1e-12);
        }
    }
}

#[test]
fn reference_inputs_fly_the_plant_model_open_loop() {
    // Flatness: thrust and torques from the reference inputs, fed
    // to the plant model with drag and motor lag and no feedback, follow a 4 m/s circle to
    // within 1 cm over 1 s. The rotor targets invert the lag (6): f_t = f + alpha f'.
    let p = QuadXParams::reference();
    let tr = circle();
    let j = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2));
    let rotor_thrusts = |t: f64| {
        let r = reference_inputs(&tr.sample(t), p.drag.d, p.drag.k_h, p.gravity_mps2, None);
        let eta = j * r.omega_dot + r.omega.cross(&(j * r.omega));
        (mix_iterative(&p, &eta, r.thrust_cmd).0, r)
    };
    let t0 = 4.0;
    let (f0, r0) = rotor_thrusts(t0);
    let s0 = tr.sample(t0);
    let mut x = QuadXState {
        body: crate::dynamics::RigidBody {
            pos_g: s0.pos,
            vel_g: s0.vel,
            quat_gb: UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                r0.rot,
            )),
            omega_b: r0.omega,
        },
        thrust_n: f0,
    };
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    for k in 0..1000 {
        let t = t0 + k as f64 * dt;
        // Held over the step: the target of its midpoint.
        let tm = t + dt / 2.0;
        let (fa, _) = rotor_thrusts(tm - 1e-4);
        let (fb, _) = rotor_thrusts(tm + 1e-4);
        let (fm, _) = rotor_thrusts(tm);
        let target: [f64; 4] =
            std::array::from_fn(|i| fm[i] + p.motor_time_constant_s * (fb[i] - fa[i]) / 2e-4);
        x = x.rk4_step(&p, &target, &Default::default(), dt);
        worst = worst.max((x.body.pos_g - tr.sample(t + dt).pos).norm());
    }
    assert!(worst < 0.01, "open-loop error {worst} m");
    // Without the drag terms in the reference inputs, the same flight drifts off.
    let mut y = QuadXState { ..x };
    y.body = crate::dynamics::RigidBody {
        pos_g: s0.pos,
        vel_g: s0.vel,
        quat_gb: UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r0.rot)),
        omega_b: r0.omega,
    };
    y.thrust_n = f0;
    let mut worst_nodrag: f64 = 0.0;
    for k in 0..1000 {
        let t = t0 + k as f64 * dt + dt / 2.0;
        let r = reference_inputs(&tr.sample(t), [0.0; 3], 0.0, p.gravity_mps2, None);
        let eta = j * r.omega_dot + r.omega.cross(&(j * r.omega));
        let (f, _) = mix_iterative(&p, &eta, r.thrust_cmd);
        y = y.rk4_step(&p, &f, &Default::default(), dt);
        worst_nodrag = worst_nodrag.max((y.body.pos_g - tr.sample(t + dt / 2.0).pos).norm());
    }
    eprintln!(
        "open loop over 1 s: {worst:.2e} m with the drag terms, {worst_nodrag:.2e} m without"
    );
    assert!(worst_nodrag > 10.0 * worst, "{worst_nodrag} vs {worst}");
}

#[test]
fn lqr_solves_the_riccati_equation_and_stabilises() {
    let p = QuadXParams::reference();
    let g = RpgGains::rpg();
    let (a, b) = rate_model(&p);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&g.lqr_q));
    let r = DMatrix::<f64>::identity(3, 3);
    let pm = lqr::care(&a, &b, &q, &r).expect("a stabilising solution");
    let res = lqr::residual(&a, &b, &q, &r, &pm);
    assert!(res < 1e-9, "Riccati residual {res}");
    // P symmetric positive definite.
    assert!((&pm - pm.transpose()).norm() < 1e-12);
    assert!(
        pm.clone()
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .all(|&e| e > 0.0)
    );
    let k = lqr_gain(&p, &g.lqr_q).expect("gain");
    // The structure of (62): diagonal blocks.
    for i in 0..3 {
        for jx in 0..6 {
            if jx != i && jx != i + 3 {
                assert!(k[(i, jx)].abs() < 1e-9, "K[{i},{jx}] = {}", k[(i, jx)]);
            }
        }
    }
    let kd = DMatrix::from_fn(3, 6, |i, j| k[(i, j)]);
    let acl = &a - &b * kd;
    let eig = acl.complex_eigenvalues();
    eprintln!("K_lqr = {k}closed loop {eig}residual {res:.1e}");
    assert!(eig.iter().all(|e| e.re < -1.0), "closed loop {eig}");
    // An independent check on one axis: the 2x2 CARE in closed form for
    // A = [0 1/J; 0 -1/a], B = [0; 1/a], Q = diag(q1, q2), R = 1, written out
    // component-wise: p12^2 / a^2 = q1, ... solved by the sign method too, so compare K
    // with a brute-force search of the cost instead: K is the minimum of the LQ cost over
    // gains near it (the cost of a gain is trace(P_K) with the Lyapunov P_K).
    let cost = |kx: &DMatrix<f64>| {
        let acl = &a - &b * kx;
        let rhs = -(&q + kx.transpose() * kx);
        let n = 6;
        let eye = DMatrix::<f64>::identity(n, n);
        let m = eye.kronecker(&acl.transpose()) + acl.transpose().kronecker(&eye);
        let v = nalgebra::DVector::from_column_slice(rhs.as_slice());
        let sol = m.lu().solve(&v).expect("solves");
        DMatrix::from_column_slice(n, n, sol.as_slice()).trace()
    };
    let k0 = DMatrix::from_fn(3, 6, |i, j| k[(i, j)]);
    let c0 = cost(&k0);
    for i in 0..3 {
        for jx in 0..6 {
            for e in [-1e-3, 1e-3] {
                let mut kp = k0.clone();
                kp[(i, jx)] += e;
                assert!(cost(&kp) > c0, "K is not the minimum along ({i},{jx})");
            }
        }
    }
}

#[test]
fn rotor_drag_and_the_thrust_model_by_hand() {
    // Level, thrust m g, moving along body x at 3 m/s: (8) gives v_x' = -d_x v_x, and (13)
    // adds k_h v_h^2 with v_h = v^T (x_B + y_B) = 3 m/s along z.
    let p = QuadXParams::reference();
    let f = [p.weight_n() / 4.0; 4];
    let mut x = QuadXState::at_rest(Vector3::new(0.0, 0.0, 1.0), UnitQuaternion::identity(), f);
    x.body.vel_g = Vector3::new(3.0, 0.0, 0.0);
    let h = 1e-4;
    let y = x.rk4_step(&p, &f, &Default::default(), h);
    let a = (y.body.vel_g - x.body.vel_g) / h;
    assert!((a[0] + 0.544 * 3.0).abs() < 1e-3, "{a}");
    assert!((a[2] - 0.009 * 9.0).abs() < 1e-3, "{a}");
    // The accelerometer's specific force: the thrust and the drag, over m.
    let l = x.loads(&p);
    assert!((l.force_b / p.mass_kg - Vector3::new(-0.544 * 3.0, 0.0, 9.81 + 0.081)).norm() < 1e-12);
}

#[test]
fn the_propellers_gyroscopic_torque_conserves_angular_momentum() {
    // No rotor torque at all (kappa zero), rotors at unequal constant thrust, a tumbling
    // body: the body's angular momentum J omega plus the rotors' h, in the world frame, is
    // constant, and without the rotor inertia the body's own is.
    let mut p = QuadXParams::reference();
    p.torque_map = [0.0, 1e-12, 0.0];
    p.drag = super::params::Drag::NONE;
    p.drag.rotor_inertia_kgm2 = 3e-5;
    p.drag.rotor_speed_max_radps = 2500.0;
    p.gravity_mps2 = 9.81;
    // Thrusts chosen for zero roll and pitch torque: f1 + f4 = f2 + f3 and f1 + f2 = f3 + f4.
    let f = [3.0, 1.0, 3.0, 1.0];
    let mut x = QuadXState::at_rest(Vector3::zeros(), UnitQuaternion::identity(), f);
    x.body.omega_b = Vector3::new(2.0, -1.0, 0.5);
    let j = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2));
    let h = Vector3::new(0.0, 0.0, super::dynamics::rotor_momentum(&p, &f));
    assert!(h.norm() > 1e-3);
    let total = |x: &QuadXState| x.body.quat_gb * (j * x.body.omega_b + h);
    let l0 = total(&x);
    for _ in 0..2000 {
        x = x.rk4_step(&p, &f, &Default::default(), 1e-3);
    }
    assert!(
        (total(&x) - l0).norm() < 1e-9 * l0.norm(),
        "{} vs {l0}",
        total(&x)
    );
    // The gyroscopic term matters here: the body's momentum alone is not conserved.
    let body = x.body.quat_gb * (j * x.body.omega_b);
    assert!((body - (l0 - h)).norm() > 1e-4);
}

#[test]
fn the_battery_by_hand_and_its_energy_balance() {
    use super::dynamics::Battery;
    use super::params::BatteryParams;
    let p = QuadXParams::reference();
    let mut b = Battery::new(BatteryParams::default_3s());
    assert_eq!(b.voltage_v, 12.6);
    // Hover: 1.790 N a rotor; momentum theory's induced power f^1.5 / sqrt(2 rho A) is
    // 2.3955 / 0.21140 = 11.33 W a rotor, 45.3 W for four, 90.6 W at an efficiency of 0.5.
    let f = [p.weight_n() / 4.0; 4];
    let w = b.power_w(&f);
    assert!((w - 90.64).abs() < 0.05, "{w} W");
    // The terminal voltage: v = v_oc - R i with i = w / v, 12.6 - 0.03 * 7.32 = 12.38 V.
    b.step(w, 1e-3);
    assert!((b.voltage_v - (12.6 - 0.03 * b.current_a)).abs() < 1e-12);
    assert!((b.current_a * b.voltage_v - w).abs() < 1e-9);
    assert!((b.voltage_v - 12.380).abs() < 1e-3, "{} V", b.voltage_v);
    // Down to empty at hover power: the cells give what the rotors take plus the loss in
    // the resistance, the charge used is the current's integral, and the open-circuit
    // voltage is then the empty pack's. About 1.3 A h / 7.8 A = 10 min.
    let (mut cells_j, mut taken_j, mut loss_j, mut ah) = (0.0, 0.0, 0.0, b.used_ah);
    let h = 0.01;
    while b.used_ah < 1.3 {
        let voc = b.open_circuit_v();
        b.step(w, h);
        cells_j += voc * b.current_a * h;
        taken_j += w * h;
        loss_j += 0.03 * b.current_a * b.current_a * h;
        ah += b.current_a * h / 3600.0;
    }
    assert!(
        (cells_j - taken_j - loss_j).abs() < 1e-9 * cells_j,
        "{cells_j} {taken_j} {loss_j}"
    );
    assert!((ah - b.used_ah).abs() < 1e-12);
    assert!(
        (b.open_circuit_v() - 10.8).abs() < 1e-3,
        "{}",
        b.open_circuit_v()
    );
    assert!((540.0..660.0).contains(&(taken_j / w)), "{} s", taken_j / w);
    // And the thrust a fixed command produces falls with the voltage, by eq. (65)'s ratio:
    // 1.0 at 12.35 V.
    let v1 = (3.105 - 1.0) / 0.1704;
    b.voltage_v = v1;
    assert!((b.produced(2.0) - 2.0).abs() < 1e-12);
    // 2 N commanded: 2 / 0.9580 = 2.088 N full, 2 / 1.2647 = 1.581 N empty.
    b.voltage_v = 12.6;
    assert!(
        (b.produced(2.0) - 2.0877).abs() < 1e-3,
        "{}",
        b.produced(2.0)
    );
    b.voltage_v = 10.8;
    assert!(
        (b.produced(2.0) - 1.5814).abs() < 1e-3,
        "{}",
        b.produced(2.0)
    );
}

/// The attitude law (57)-(59) by hand. From level to a roll of 0.2 rad: q_e = q^-1 q_des =
/// (cos 0.1, sin 0.1, 0, 0), so omega_fb = 2 k_rp sin 0.1 about x (2.3960 rad/s at k_rp = 12);
/// to a yaw of 0.4 rad: 2 k_y sin 0.2 about z (1.9867 at k_y = 5). The error is the body's:
/// the same roll asked from a vehicle turned by 0.5 rad in yaw gives the same rates. The
/// quaternion's double cover: q_des as -q_des gives the same (the sign of q_e's w).
#[test]
fn the_attitude_law_by_hand() {
    use super::control::attitude_feedback;
    let g = RpgGains::rpg();
    let level = UnitQuaternion::identity();
    let roll = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2);
    let w = attitude_feedback(&g, &level, &roll);
    let want = Vector3::new(2.0 * 12.0 * 0.1f64.sin(), 0.0, 0.0);
    assert!((w - want).norm() < 1e-12, "{w}");
    assert!((want[0] - 2.3960).abs() < 1e-4);
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4);
    let w = attitude_feedback(&g, &level, &yaw);
    assert!(
        (w - Vector3::new(0.0, 0.0, 10.0 * 0.2f64.sin())).norm() < 1e-12,
        "{w}"
    );
    let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
    let w = attitude_feedback(&g, &turned, &(turned * roll));
    assert!((w - want).norm() < 1e-12, "{w}");
    let flipped = UnitQuaternion::new_unchecked(-roll.into_inner());
    assert!((attitude_feedback(&g, &level, &flipped) - want).norm() < 1e-12);
}

/// Appendix A's singular cases, each built by hand (D = diag(0.544, 0.386, 0.1), heading 0,
/// so y_C = (0, 1, 0)):
/// - (195): alpha = a + g z_W along y_C (a sideways acceleration of 5 m/s^2 in free fall):
///   y_C x alpha = 0, x_B comes from the estimate's x axis (here turned by 0.3 rad in yaw)
///   made normal to y_C: (1, 0, 0);
/// - (196): climbing at 1 m/s with a = -(g + d_y) z_W: beta = 0 while alpha = (d_x - d_y) z_W
///   is not, so x_B = (1, 0, 0) and y_B comes from the estimate's z axis: z_W x x_B = y_W;
/// - ballistic (free fall at rest, a = -g z_W): the collective thrust is 0.
///
/// In each the body-rate equations (24)-(26) are singular as well, by construction: A_2 = c +
/// (d_y - d_z) z_B . v is z_B . beta, 0 when beta is along x_B; with z_B along y_C, y_C . y_B
/// = 0 and the heading row (26) has no solution. The rates and their rates are then set to 0
/// (the case reported is `Rates`), the orientation kept from (195)-(196).
#[test]
fn appendix_a_singular_cases_by_hand() {
    use super::flatness::Singularity;
    use crate::trajectory::FlatOutput;
    let (d, g) = ([0.544, 0.386, 0.1], 9.81);
    let est = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3).into_inner();
    let r = FlatOutput {
        acc: Vector3::new(0.0, 5.0, -g),
        ..FlatOutput::default()
    };
    let m = reference_inputs(&r, d, 0.0, g, Some(&est));
    let xb = m.rot.column(0).into_owned();
    assert!((xb - Vector3::x()).norm() < 1e-12, "{xb}");
    assert_eq!(
        m.rot.column(2).into_owned(),
        Vector3::y(),
        "thrust along y_C"
    );
    assert_eq!(m.singular, Some(Singularity::Rates));
    let r = FlatOutput {
        vel: Vector3::new(0.0, 0.0, 1.0),
        acc: Vector3::new(0.0, 0.0, -(g + 0.386)),
        ..FlatOutput::default()
    };
    let m = reference_inputs(&r, d, 0.0, g, Some(&Matrix3::identity()));
    assert!((m.rot - Matrix3::identity()).norm() < 1e-12, "{}", m.rot);
    assert_eq!(m.singular, Some(Singularity::Rates));
    // Without the estimate (196) falls back on z_W: the same here.
    let m = reference_inputs(&r, d, 0.0, g, None);
    assert!((m.rot - Matrix3::identity()).norm() < 1e-12, "{}", m.rot);
    let r = FlatOutput {
        acc: Vector3::new(0.0, 0.0, -g),
        ..FlatOutput::default()
    };
    let m = reference_inputs(&r, d, 0.0, g, None);
    assert_eq!(m.singular, Some(Singularity::Rates));
    assert_eq!(m.thrust, 0.0);
    assert_eq!((m.omega, m.omega_dot), (Vector3::zeros(), Vector3::zeros()));
    // Away from them, none is reported (a hover).
    let hover = FlatOutput::default();
    assert_eq!(reference_inputs(&hover, d, 0.0, g, None).singular, None);
}

/// A and B of (10), (12) non-zero, by hand: level, at equal thrusts (no rotor torque), moving
/// at v = (3, 1, 0) m/s and turning at omega = (0.5, -0.3, 0.2) rad/s, the aerodynamic torque
/// is -A R^T v - B omega = -(A_12 v_y, A_21 v_x, 0) - (b_x p, b_y q, b_z r); and the body
/// rates then change by J^-1 (that - omega x J omega) (a step of 1e-5 s against it).
#[test]
fn the_drag_torques_a_and_b_by_hand() {
    let mut p = QuadXParams::reference();
    p.drag.a_xy = [0.02, -0.03];
    p.drag.b = [0.001, 0.002, 0.003];
    p.drag.rotor_inertia_kgm2 = 0.0;
    let f = [p.weight_n() / 4.0; 4];
    let mut x = QuadXState::at_rest(Vector3::new(0.0, 0.0, 1.0), UnitQuaternion::identity(), f);
    x.body.vel_g = Vector3::new(3.0, 1.0, 0.0);
    x.body.omega_b = Vector3::new(0.5, -0.3, 0.2);
    let l = x.loads(&p);
    let want = -Vector3::new(0.02 * 1.0, -0.03 * 3.0, 0.0)
        - Vector3::new(0.001 * 0.5, 0.002 * -0.3, 0.003 * 0.2);
    assert!(
        (l.aero_torque_b - want).norm() < 1e-15,
        "{} vs {want}",
        l.aero_torque_b
    );
    assert!(l.rotor_torque_b.norm() < 1e-12, "{}", l.rotor_torque_b);
    let h = 1e-5;
    let y = x.rk4_step(&p, &f, &Default::default(), h);
    let j = Vector3::from(p.inertia_kgm2);
    let w = x.body.omega_b;
    let expect = (want - w.cross(&j.component_mul(&w))).component_div(&j);
    let got = (y.body.omega_b - w) / h;
    assert!(
        (got - expect).norm() < 1e-3 * expect.norm(),
        "{got} vs {expect}"
    );
}
