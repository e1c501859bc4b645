//! The SQP against hand-worked and independent checks: structural zeros, scenario A's cold
//! solve, warm starts, roll-outs, the curvature's effect, an unreachable set, a zero budget.

use super::problem::*;
use super::subproblem::*;
use crate::model::{ClosedLoop, State};
use std::time::Duration;
use vehicle::tilt_quad::Gains;
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::Thrusts12;

pub(crate) fn paper_nlp() -> Nlp {
    let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
    let mut center = [0.0; 12];
    center[0] = 1.0;
    center[2] = 1.0;
    let hw = [
        0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
    ];
    Nlp::new(model, Config::paper(), center, hw)
}

pub(crate) fn x0() -> State {
    State::from_column_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
}

/// The entries left out of A as structural zeros are zero, at any state and thrusts.
#[test]
fn structural_zeros_are_zero() {
    let nlp = paper_nlp();
    let x = State::from_column_slice(&[
        0.3, -0.2, 1.1, 0.2, -0.3, 0.4, 0.5, -0.1, 0.2, 0.3, -0.4, 0.2,
    ]);
    let z = nlp.z_ref
        + Thrusts12::from_column_slice(&[
            0.3, -0.2, 0.5, 0.1, 0.4, -0.3, -0.2, 0.1, 0.2, 0.6, -0.5, 0.1,
        ]);
    let (_, a, b) = nlp.model.thrust_step_with_jacobians(&x, &z);
    let mut kept = 0;
    for i in 0..12 {
        for c in 0..12 {
            assert!(
                dyn_state_nz(i, c) || a[(i, c)].abs() < 1e-14,
                "A[{i},{c}] = {}",
                a[(i, c)]
            );
            assert!(
                dyn_thrust_nz(&nlp.model.gamma, i, c) || b[(i, c)].abs() < 1e-14,
                "B[{i},{c}] = {}",
                b[(i, c)]
            );
            kept += usize::from(dyn_state_nz(i, c));
        }
    }
    // The pattern does leave entries out.
    assert!(kept < 144);
}

#[test]
fn cold_solve_of_scenario_a_converges_and_meets_the_constraints() {
    let mut nlp = paper_nlp();
    let start = nlp.cold_start(&x0());
    let sol = nlp.solve(start, Budget::Unlimited);
    eprintln!(
        "status {:?} iterations {} kkt {:.2e} violation {:.2e} cost {:.4} time {:?}",
        sol.status, sol.iterations, sol.kkt, sol.violation, sol.cost, sol.solve_time
    );
    assert_eq!(sol.status, Status::Converged);
    assert!(sol.kkt <= 1e-6);
    assert!(sol.violation <= 1e-6, "{}", sol.violation);
    // (25)-(28) checked independently of the NLP's own residuals: the plan re-simulated
    // with the model, h of (29)-(30) against Gamma z, the rotor bounds from the recovered
    // actuator states, the final state against the wayset.
    let it = &sol.iterate;
    let mut x = x0();
    for j in 0..nlp.layout.n {
        let y = nlp.plan_command(it, j);
        let u = nlp.model.control(&x, &y);
        let z = Thrusts12::from_column_slice(&it.w[nlp.layout.z(j)..nlp.layout.z(j) + 12]);
        assert!((u - nlp.model.gamma * z).norm() < 1e-6, "(26) at stage {j}");
        x = nlp.model.step(&x, &y);
        assert!(
            (x - nlp.plan_state(it, j + 1)).norm() < 1e-6,
            "(25) at stage {j}"
        );
        for r in nlp.plan_rotors(it, j) {
            assert!(
                vehicle::tilt_quad::rotor::within_bounds(&nlp.model.params, &r, 1e-6),
                "(27) at stage {j}: {r:?}"
            );
        }
    }
    let hw = [
        0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
    ];
    let w = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    for i in 0..12 {
        assert!(
            (x[i] - w[i]).abs() <= hw[i] + 1e-6,
            "(28): x_N[{i}] = {}",
            x[i]
        );
    }
}

/// A converged plan is a fixed point of the SQP: restarted from it, the solver stops at
/// once, with the same cost.
#[test]
fn warm_start_from_the_solution_converges_at_once() {
    let mut nlp = paper_nlp();
    let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
    assert_eq!(sol.status, Status::Converged);
    // Solving again from the solution itself: already a KKT point.
    let again = nlp.solve(sol.iterate.clone(), Budget::Unlimited);
    assert_eq!(again.status, Status::Converged);
    assert!(
        again.iterations <= 1,
        "{} iterations from a KKT point",
        again.iterations
    );
    assert!((again.cost - sol.cost).abs() < 1e-6);
}

/// From a start at 3 m/s sideways the cold start is a feasible rollout that brakes:
/// (25) and the rotor sets hold exactly at every stage, the first thrusts are not the
/// hover's, the speed falls; and the first solve from it converges.
#[test]
fn a_cold_start_in_motion_is_a_feasible_braking_rollout() {
    let mut nlp = paper_nlp();
    let mut x = x0();
    x[7] = 3.0;
    let start = nlp.cold_start(&x);
    assert!(nlp.acceptable(&start));
    assert!(nlp.equality_violation(&start).1 < 1e-12);
    assert!((nlp.thrusts(&start.w, 0) - nlp.z_ref).norm() > 1.0);
    let l = nlp.layout;
    let v_end = nlp.plan_state(&start, l.n)[7];
    assert!(v_end.abs() < 1.0, "braked from 3 m/s to {v_end}");
    let sol = nlp.solve(start, Budget::Unlimited);
    assert_eq!(sol.status, Status::Converged, "{:?}", sol.status);
}

/// The intersample peak of a hover plan is the hover spin, sqrt(m g / (4 k_f)) =
/// 454.43 rad/s for seed 000's vehicle (hand-worked), and of scenario A's plan at least
/// the largest spin at its samples.
#[test]
fn the_intersample_peak_of_a_hover_is_the_hover_spin() {
    let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
    let mut center = [0.0; 12];
    center[2] = 1.0;
    let hw = [0.05; 12];
    let mut nlp = Nlp::new(model, Config::paper(), center, hw);
    let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
    let peak = nlp.intersample_peak_spin(&sol.iterate);
    assert!((peak - 454.43).abs() < 0.01, "{peak}");

    let mut nlp = paper_nlp();
    let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
    let at_samples = (0..nlp.layout.n)
        .flat_map(|j| nlp.plan_rotors(&sol.iterate, j))
        .map(|r| r.spin_radps)
        .fold(0.0, f64::max);
    let peak = nlp.intersample_peak_spin(&sol.iterate);
    assert!(
        peak >= at_samples - 1e-6 && peak < 754.0,
        "{peak} vs {at_samples}"
    );
}

/// The translation's curvature in the Hessian: from a hard start (a wayset 2.7 m away
/// in 3D, out of the horizon's reach) the SQP converges in fewer iterations than with the
/// Gauss-Newton Hessian alone, to the same plan.
#[test]
fn the_curvature_speeds_up_a_hard_solve_to_the_same_plan() {
    let solve = |exact: bool| {
        let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
        let mut center = [0.0; 12];
        center[0] = 2.0;
        center[1] = 1.5;
        center[2] = 2.0;
        let hw = [
            0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
        ];
        let cfg = Config {
            exact_curvature: exact,
            max_iterations: 200,
            ..Config::paper()
        };
        let mut nlp = Nlp::new(model, cfg, center, hw);
        nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited)
    };
    let (gn, exact) = (solve(false), solve(true));
    assert_eq!(
        (gn.status, exact.status),
        (Status::Converged, Status::Converged)
    );
    assert!(
        exact.iterations * 2 <= gn.iterations,
        "{} iterations with the curvature, {} without",
        exact.iterations,
        gn.iterations
    );
    assert!(
        (gn.cost - exact.cost).abs() < 1e-4,
        "{} vs {}",
        gn.cost,
        exact.cost
    );
}

/// A wayset the horizon cannot reach (2 m: the farthest the guidance aims by default)
/// leaves the terminal slacks positive, and the SQP still converges, to the least
/// weighted violation, with a plan that makes progress; and the exact penalty's weight
/// lies above every terminal multiplier of scenario A, which is then the paper's
/// problem: the same optimum with the weight at 30 or at 1000.
#[test]
fn an_unreachable_terminal_set_converges_to_its_least_violation() {
    let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
    let hw = [
        0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
    ];
    let mut center = [0.0; 12];
    center[0] = 2.0;
    center[2] = 1.0;
    let mut nlp = Nlp::new(model, Config::paper(), center, hw);
    let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
    assert_eq!(sol.status, Status::Converged, "{sol:?}");
    let l = nlp.layout;
    let slack: f64 = sol.iterate.w[l.st()..l.st() + 12].iter().sum();
    assert!(
        slack > 0.1,
        "the terminal set is out of reach: slack {slack}"
    );
    let xn = nlp.plan_state(&sol.iterate, l.n);
    assert!(
        xn[0] > 0.5 && xn[0] < 2.0,
        "progress toward the wayset: {}",
        xn[0]
    );
    assert!(nlp.acceptable(&sol.iterate));

    let mut a = paper_nlp();
    let mut b = paper_nlp();
    b.cfg.terminal_slack_weight = 1e3;
    b.objective = b.objective_data();
    let (sa, sb) = (
        a.solve(a.cold_start(&x0()), Budget::Unlimited),
        b.solve(b.cold_start(&x0()), Budget::Unlimited),
    );
    assert_eq!(
        (sa.status, sb.status),
        (Status::Converged, Status::Converged)
    );
    assert!(
        (sa.cost - sb.cost).abs() < 1e-6,
        "{} vs {}",
        sa.cost,
        sb.cost
    );
    let (wa, wb) = (&sa.iterate.w, &sb.iterate.w);
    let d = wa
        .iter()
        .zip(wb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(d < 1e-4, "the plans differ by {d}");
}

#[test]
fn an_iteration_budget_of_zero_returns_the_start() {
    let mut nlp = paper_nlp();
    let start = nlp.cold_start(&x0());
    let sol = nlp.solve(start.clone(), Budget::Iterations(0));
    assert_eq!(sol.status, Status::Deadline);
    assert_eq!(sol.iterations, 0);
    assert_eq!(sol.iterate.w, start.w);
    let sol = nlp.solve(start, Budget::Wall(Duration::ZERO));
    assert_eq!(sol.status, Status::Deadline);
}

/// The Riccati interior point against Clarabel on the same subproblems: scenario A's cold
/// subproblem, and those of a warm solve from a shifted plan with curvature; the same
/// point, the same multipliers (every row: dynamics, half-spaces, terminal rows, cones),
/// and the SQPs over a closed loop of 30 samples with the same iterations and costs.
#[test]
fn the_riccati_interior_point_solves_the_subproblem_clarabel_solves() {
    let mut a = paper_nlp();
    let mut b = paper_nlp();
    a.cfg.qp_solver = QpSolver::Clarabel;
    b.cfg.qp_solver = QpSolver::Riccati;
    let compare = |a: &mut Nlp, b: &mut Nlp, it: &Iterate, what: &str| {
        let lin = a.linearise(it);
        let da = a.subproblem_data(it, &lin);
        let db = b.subproblem_data(it, &lin);
        let (wa, za) = a
            .solve_subproblem(it, &lin, da)
            .expect("Clarabel solves it");
        let (wb, zb) = b
            .solve_subproblem(it, &lin, db)
            .expect("the interior point solves it");
        let dw = wa
            .iter()
            .zip(&wb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        let scale = za.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let dz = za
            .iter()
            .zip(&zb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert_eq!(za.len(), zb.len(), "{what}");
        assert!(dw < 1e-5, "{what}: primal differs by {dw:e}");
        assert!(
            dz < 1e-4 * scale,
            "{what}: duals differ by {dz:e} (largest {scale})"
        );
    };
    let cold = a.cold_start(&x0());
    compare(&mut a, &mut b, &cold, "cold");
    let first = a.solve(cold.clone(), Budget::Unlimited);
    let first_b = b.solve(cold, Budget::Unlimited);
    assert_eq!(first.status, Status::Converged);
    assert_eq!(first_b.status, Status::Converged);
    assert_eq!(first.iterations, first_b.iterations);
    assert!(
        (first.cost - first_b.cost).abs() < 1e-7,
        "{} {}",
        first.cost,
        first_b.cost
    );
    // Warm, with the curvature of the last solve (the same in both after the same steps).
    let (mut pa, mut pb) = (first.iterate, first_b.iterate);
    let mut x = x0();
    for k in 0..30 {
        x = a.model.step(&x, &a.plan_command(&pa, 0));
        a.shift_curvature();
        b.shift_curvature();
        let (sa, sb) = (a.shifted(&pa, &x), b.shifted(&pb, &x));
        if k == 0 {
            b.curvature = a.curvature.clone();
            compare(&mut a, &mut b, &sa, "warm");
        }
        let ra = a.solve(sa, Budget::Unlimited);
        let rb = b.solve(sb, Budget::Unlimited);
        assert_eq!(ra.status, Status::Converged, "{k}");
        assert_eq!(ra.iterations, rb.iterations, "{k}");
        assert_eq!(rb.status, Status::Converged, "{k}");
        assert!(
            (ra.cost - rb.cost).abs() < 1e-5 * (1.0 + ra.cost),
            "{k}: {} {}",
            ra.cost,
            rb.cost
        );
        assert!(rb.qp_iterations > 0);
        (pa, pb) = (ra.iterate, rb.iterate);
    }
    let (xa, xb) = (a.plan_state(&pa, 1), b.plan_state(&pb, 1));
    assert!((xa - xb).amax() < 1e-4, "{xa} {xb}");
}
