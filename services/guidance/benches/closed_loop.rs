//! Solve times of the guidance over closed-loop flights, in process.
//!
//! `cargo bench -p guidance --bench closed_loop [-- [--runs R] [--lockstep] [SCENARIO...]]`
//! (scenario paths relative to the workspace's root)
//!
//! For each scenario (default: scenario A) and each QP solver of the SQP's subproblems
//! (Clarabel, then the Riccati interior point), the cold solve of `guidance solve` (repeated),
//! then R closed-loop flights: every t_s the NLP is solved warm (the previous plan shifted)
//! from the state the loop has reached, and the loop flies y_bar_0 for one sample through
//! the closed loop g^d of the paper (the prediction model, which the 1 kHz plant under the PD
//! law matches when the allocation is exact; see `model::tests::model_matches_the_plant`).
//! Without `--lockstep` every solve runs to convergence, so the figures are the solver's own;
//! with it, each solve gets the lockstep iteration budget of the scenario, as in a run.
//!
//! Each flight also gives the suboptimality of its plans: the state of every tenth sample,
//! and of every sample whose plan did not converge, is solved again cold to a KKT residual
//! of 1e-8 without a budget, and the real-time plan's cost (23) is compared with that one's.

use guidance::node::{Guide, nlp_of};
use guidance::sqp::{Budget, Status};
use std::path::{Path, PathBuf};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn line(name: &str, v: &mut [f64], unit: &str) {
    if v.is_empty() {
        println!("{name:<26} n    0");
        return;
    }
    v.sort_by(f64::total_cmp);
    println!(
        "{name:<26} n {:>4}  p50 {:>7.2}  p90 {:>7.2}  p99 {:>7.2}  max {:>7.2} {unit}",
        v.len(),
        percentile(v, 50.0),
        percentile(v, 90.0),
        percentile(v, 99.0),
        v[v.len() - 1]
    );
}

fn bench(
    path: &Path,
    runs: usize,
    lockstep: bool,
    (method, qp): (scenario::MethodKind, scenario::QpSolverKind),
) {
    let sc = scenario::Scenario::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut g = sc
        .guidance
        .clone()
        .expect("the scenario has a [guidance] table");
    g.qp_solver = Some(qp);
    g.method = method;
    let x0 = guidance::model::State::from_column_slice(&sc.initial);
    let samples = (sc.time_limit_s() / g.sample_time_s()).round() as usize;
    let budget = if lockstep {
        Budget::Iterations((g.budget_ms / g.lockstep_iteration_ms).floor() as usize)
    } else {
        Budget::Unlimited
    };

    let mut cold = Vec::new();
    let mut cold_iters = Vec::new();
    let mut cold_qp = Vec::new();
    for _ in 0..3 {
        let mut guide = Guide::new(&sc, &g);
        let o = guide.prepare(&x0);
        cold.push(o.solution.solve_time.as_secs_f64() * 1e3);
        cold_iters.push(o.solution.iterations as f64);
        cold_qp.push(o.solution.qp_iterations as f64);
    }

    let mut warm = Vec::new();
    let mut warm_iters = Vec::new();
    let mut per_qp = Vec::new();
    let mut warm_qp = Vec::new();
    let (mut prepare, mut step) = (Vec::new(), Vec::new());
    let (mut converged, mut degraded, mut shifted) = (0usize, 0usize, 0usize);
    let mut reached = Vec::new();
    let mut subopt = Vec::new();
    let mut max_spin = 0.0f64;
    let mut reference = nlp_of(&sc, &g);
    reference.cfg.kkt_tol = 1e-8;
    reference.cfg.max_iterations = 200;
    for run in 0..runs {
        let mut guide = Guide::new(&sc, &g);
        guide.prepare(&x0);
        let mut x = x0;
        let mut at = None;
        for k in 0..samples {
            let t_ns = k as u64 * g.sample_time_ns;
            let o = guide.sample(t_ns, &x, budget);
            if k > 0 {
                warm.push(o.solution.solve_time.as_secs_f64() * 1e3);
                warm_iters.push(o.solution.iterations as f64);
                warm_qp.push(o.solution.qp_iterations as f64);
                let p = o.prepare_time.as_secs_f64() * 1e3;
                prepare.push(p);
                step.push(p + o.solution.solve_time.as_secs_f64() * 1e3);
                if o.solution.iterations > 0 {
                    per_qp.push(
                        o.solution.solve_time.as_secs_f64() * 1e3 / o.solution.iterations as f64,
                    );
                }
            }
            match o.status {
                ipc_types::plan_status::CONVERGED => converged += 1,
                ipc_types::plan_status::DEGRADED => degraded += 1,
                _ => shifted += 1,
            }
            let nlp = guide.nlp();
            for j in 0..nlp.layout.n {
                for r in nlp.plan_rotors(&o.iterate, j) {
                    max_spin = max_spin.max(r.spin_radps);
                }
            }
            if run == 0 && (k % 10 == 0 || o.status != ipc_types::plan_status::CONVERGED) {
                reference.retarget(&nlp.center(), &nlp.half_width());
                let r = reference.solve(reference.cold_start(&x), Budget::Unlimited);
                if r.status == Status::Converged && r.cost > 1e-9 {
                    subopt.push((nlp.objective(&o.iterate) / r.cost - 1.0) * 100.0);
                }
            }
            let y = nlp.plan_command(&o.iterate, 0);
            x = nlp.model.step(&x, &y);
            guide.prepare_next();
            if at.is_none() && guide.finished() {
                at = Some((k + 1) as f64 * g.sample_time_s());
                break;
            }
        }
        reached.push(at);
    }
    println!(
        "{} with {method:?} over {qp:?} ({} samples at most x {runs} runs, N = {}, KKT tol {:.0e}, budget {})",
        path.display(),
        samples,
        g.horizon,
        g.kkt_tol,
        if lockstep { "lockstep" } else { "unlimited" }
    );
    line("cold solve (ms)", &mut cold, "ms");
    line("cold SQP iterations", &mut cold_iters, "");
    line("cold QP iterations", &mut cold_qp, "");
    line("warm solve (ms)", &mut warm, "ms");
    if method == scenario::MethodKind::Rti {
        line("  of it: preparation (ms)", &mut prepare, "ms");
        line("  whole step (ms)", &mut step, "ms");
    }
    line("warm SQP iterations", &mut warm_iters, "");
    line("warm QP iterations", &mut warm_qp, "");
    line("warm ms per SQP iteration", &mut per_qp, "ms");
    line("suboptimality (%)", &mut subopt, "%");
    println!("plans: {converged} converged, {degraded} degraded, {shifted} previous shifted");
    println!("max planned spin: {max_spin:.1} rad/s");
    println!("wayset reached at (s): {reached:?}");
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn main() {
    let mut runs = 3usize;
    let mut lockstep = false;
    let mut paths = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--runs" => runs = args.next().and_then(|v| v.parse().ok()).unwrap_or(runs),
            "--lockstep" => lockstep = true,
            "--bench" => {}
            // cargo runs a bench in its package's directory: a relative path is taken from
            // the workspace's root.
            p => paths.push(workspace().join(p)),
        }
    }
    if paths.is_empty() {
        paths.push(workspace().join("scenarios/paper-a.toml"));
    }
    for p in &paths {
        use scenario::{MethodKind, QpSolverKind};
        for m in [
            (MethodKind::Sqp, QpSolverKind::Clarabel),
            (MethodKind::Sqp, QpSolverKind::Riccati),
            (MethodKind::Rti, QpSolverKind::Riccati),
        ] {
            bench(p, runs, lockstep, m);
        }
    }
}
