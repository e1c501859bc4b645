//! `guidance solve <scenario.toml> [--state JSON] [--json]`: one cold solve.

use crate::model::State;
use crate::node::nlp_of;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// Arguments of `guidance solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// The scenario file (its `[vehicle]`, `[controller]`, `[wayset]` and `[guidance]` tables).
    pub scenario: PathBuf,
    /// Initial state x of eq. (14) as a JSON array of 12 numbers; default the scenario's.
    #[arg(long)]
    pub state: Option<String>,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// Runs one cold solve and prints its report.
pub fn solve(args: &SolveArgs) -> Result<bool> {
    let sc = scenario::Scenario::load(&args.scenario)?;
    let g = sc
        .guidance
        .clone()
        .unwrap_or(scenario::GuidanceConfig::paper());
    let x: Vec<f64> = match &args.state {
        Some(s) => serde_json::from_str(s)
            .with_context(|| format!("--state: expected a JSON array of 12 numbers, got {s}"))?,
        None => sc.initial.to_vec(),
    };
    if x.len() != 12 || !x.iter().all(|v| v.is_finite()) {
        bail!(
            "--state: expected 12 finite numbers (r, alpha, v, omega), got {}",
            x.len()
        );
    }
    let mut nlp = nlp_of(&sc, &g);
    let x0 = State::from_column_slice(&x);
    let sol = nlp.solve(nlp.cold_start(&x0), crate::sqp::Budget::Unlimited);
    let it = &sol.iterate;
    let n = nlp.layout.n;
    let max_spin = (0..n)
        .flat_map(|j| nlp.plan_rotors(it, j))
        .map(|r| r.spin_radps)
        .fold(0.0, f64::max);
    let max_tilt = (0..n)
        .flat_map(|j| nlp.plan_rotors(it, j))
        .map(|r| r.eps_rad.abs().max(r.eta_rad.abs()))
        .fold(0.0, f64::max);
    let y0 = nlp.plan_command(it, 0);
    let xf = nlp.plan_state(it, n);
    println!(
        "guidance solve {}: {} after {} SQP iterations in {:.1} ms",
        args.scenario.display(),
        sol.status.name(),
        sol.iterations,
        sol.solve_time.as_secs_f64() * 1e3
    );
    println!("  cost (23)        {:.6}", sol.cost);
    println!(
        "  KKT residual     {:.3e} (tolerance {:.0e})",
        sol.kkt, g.kkt_tol
    );
    println!("  violation        {:.3e}", sol.violation);
    println!(
        "  max spin         {max_spin:.1} rad/s (bound {})",
        match sc.model {
            scenario::VehicleConfig::TiltQuad(tq) => tq.params.spin_max_radps,
            scenario::VehicleConfig::QuadX(_) | scenario::VehicleConfig::QuadPlus(_) => f64::NAN,
        }
    );
    println!("  max tilt         {max_tilt:.3} rad");
    println!("  y_bar_0          {:?}", y0.as_slice());
    println!("  x_N              {:?}", xf.as_slice());
    if args.json {
        let j = serde_json::json!({
            "status": sol.status.name(),
            "cost": sol.cost,
            "iterations": sol.iterations,
            "solve_ms": sol.solve_time.as_secs_f64() * 1e3,
            "kkt": sol.kkt,
            "violation": sol.violation,
            "y0": y0.as_slice(),
            "x_final": xf.as_slice(),
            "max_spin_radps": max_spin,
            "max_tilt_rad": max_tilt,
        });
        println!("{j}");
    }
    Ok(sol.status == crate::sqp::Status::Converged)
}
