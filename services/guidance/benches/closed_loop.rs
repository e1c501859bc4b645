//! Solve times of the guidance over a closed-loop scenario A, in process.
//!
//! `cargo bench -p guidance --bench closed_loop [-- --runs R]`
//!
//! The cold solve of `guidance solve` (repeated), then R closed-loop flights of scenario A:
//! every t_s the NLP is solved warm (the previous plan shifted) to its KKT tolerance from the
//! state the loop has reached, and the loop flies y_bar_0 for one sample through the
//! closed loop g^d of the paper (the prediction model, which the 1 kHz plant under the PD law
//! matches when the allocation is exact; see `model::tests::model_matches_the_plant`). No
//! budget: every solve runs to convergence, so the figures are the solver's own.

use guidance::node::{nlp_of, solve_sample};
use guidance::sqp::Budget;
use std::path::Path;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn line(name: &str, v: &mut [f64], unit: &str) {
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

fn main() {
    let mut runs = 3usize;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--runs") {
        runs = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(runs);
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-a.toml");
    let sc = scenario::Scenario::load(&path).expect("scenarios/paper-a.toml");
    let g = sc.guidance.clone().expect("paper-a has a [guidance] table");
    let x0 = guidance::model::State::from_column_slice(&sc.initial);
    // Five seconds, the span of the paper's Figs. 2-3.
    let samples = (5.0f64.min(sc.time_limit_s()) / g.sample_time_s()).round() as usize;

    let mut cold = Vec::new();
    let mut cold_iters = Vec::new();
    for _ in 0..5 {
        let mut nlp = nlp_of(&sc, &g);
        let o = solve_sample(&mut nlp, None, &x0, Budget::Unlimited);
        cold.push(o.solution.solve_time.as_secs_f64() * 1e3);
        cold_iters.push(o.solution.iterations as f64);
    }

    let mut warm = Vec::new();
    let mut warm_iters = Vec::new();
    let mut not_converged = 0usize;
    let mut reached = Vec::new();
    for _ in 0..runs {
        let mut nlp = nlp_of(&sc, &g);
        let mut x = x0;
        let mut prev = None;
        let mut at = None;
        for k in 0..samples {
            let o = solve_sample(&mut nlp, prev.as_ref(), &x, Budget::Unlimited);
            if k > 0 {
                warm.push(o.solution.solve_time.as_secs_f64() * 1e3);
                warm_iters.push(o.solution.iterations as f64);
            }
            if o.solution.status != guidance::sqp::Status::Converged {
                not_converged += 1;
            }
            let y = nlp.plan_command(&o.iterate, 0);
            x = nlp.model.step(&x, &y);
            if at.is_none() && sc.wayset.contains(&std::array::from_fn(|i| x[i])) {
                at = Some((k + 1) as f64 * g.sample_time_s());
            }
            prev = Some(o.iterate);
        }
        reached.push(at);
    }
    println!(
        "guidance closed loop, scenario A ({} samples x {runs} runs, N = {}, KKT tol {:.0e})",
        samples, g.horizon, g.kkt_tol
    );
    line("cold solve (ms)", &mut cold, "ms");
    line("cold SQP iterations", &mut cold_iters, "");
    line("warm solve (ms)", &mut warm, "ms");
    line("warm SQP iterations", &mut warm_iters, "");
    println!("solves not converged: {not_converged}");
    println!("wayset reached at (s): {reached:?}");
}
