//! `launcher identify <recording> [--json] [--out DIR]`: a vehicle identified from its own
//! experiments. The recorded scenario says which experiment the recording holds; its fits
//! give each parameter with its standard error and 95 % interval, the plots of the seed's
//! figures, and a `[model]` file a scenario extends to fly on what was identified (the
//! plant keeps `[vehicle]`, the truth).
//!
//! The experiments: a load-cell sweep (`[load-cell]`, [`load_cell`]). A recording of
//! anything else, too short, saturated or without the topics the fit needs is refused,
//! naming why (exit 2).

mod fit;
pub mod load_cell;
mod plots;

use crate::{Failure, Outcome, exit};
use ipc_types::LoadCell;
use std::path::{Path, PathBuf};

/// `launcher identify`.
#[derive(clap::Args)]
pub struct IdentifyArgs {
    /// The experiment's recording (`launcher start scenarios/quadx-loadcell.toml` makes one).
    pub recording: PathBuf,
    /// Where the plots and the model file go; default `logs/identify/<recording's stem>`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the fits as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `launcher identify`.
pub fn identify(a: &IdentifyArgs) -> Outcome {
    let name = a.recording.display().to_string();
    let bytes = std::fs::read(&a.recording)
        .map_err(|e| Failure::bad(format!("{name}: cannot read: {e}")))?;
    let sc = match crate::recorded::stored_scenario(&bytes) {
        Some(Ok(sc)) => sc,
        Some(Err(e)) => return Err(Failure::bad(format!("{name}: its scenario: {e}"))),
        None => {
            return Err(Failure::bad(format!(
                "{name}: no scenario stored (not a recording of `launcher start`, or cut before its end)"
            )));
        }
    };
    let Some(cfg) = &sc.load_cell else {
        return Err(Failure::bad(format!(
            "{name}: scenario '{}' is no identification experiment (a [load-cell] sweep: scenarios/quadx-loadcell.toml)",
            sc.name
        )));
    };
    let samples = cell_samples(&bytes, &name)?;
    if samples.is_empty() {
        return Err(Failure::bad(format!(
            "{name}: no plant/load-cell messages: the fit needs the cell's samples"
        )));
    }
    let f = load_cell::fit(cfg, &samples).map_err(|e| Failure::bad(format!("{name}: {e}")))?;
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .recording
            .file_stem()
            .map_or("run".into(), |s| s.to_string_lossy().to_string());
        PathBuf::from("logs/identify").join(stem)
    });
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::failed(format!("{}: {e}", out.display())))?;
    let write = |file: &str, text: &str| -> Result<PathBuf, Failure> {
        let p = out.join(file);
        std::fs::write(&p, text).map_err(|e| Failure::failed(format!("{}: {e}", p.display())))?;
        Ok(p)
    };
    let model = write("model.toml", &f.model_toml(&name))?;
    let mut figures = Vec::new();
    for (file, svg) in plots::load_cell(&f).map_err(Failure::failed)? {
        figures.push(write(&file, &svg)?);
    }
    print_load_cell(&name, &f, &model, &figures);
    if a.json {
        let mut j = serde_json::to_value(&f).map_err(Failure::failed)?;
        j["experiment"] = "load-cell".into();
        j["model_file"] = model.display().to_string().into();
        j["plots"] = figures.iter().map(|p| p.display().to_string()).collect();
        println!("{j}");
    }
    Ok(exit::OK)
}

/// The recording's `plant/load-cell` samples, sorted by time.
fn cell_samples(bytes: &[u8], name: &str) -> Result<Vec<LoadCell>, Failure> {
    let stream = mcap::MessageStream::new(bytes)
        .map_err(|e| Failure::bad(format!("{name}: not an MCAP file: {e}")))?;
    let mut out: Vec<LoadCell> = stream
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == "/plant/load-cell")
        .filter_map(|m| recorder::read::decode::<LoadCell>(&m).ok())
        .collect();
    out.sort_by_key(|s| s.header.sim_time_ns);
    out.dedup_by_key(|s| s.header.sim_time_ns);
    Ok(out)
}

fn est(e: &fit::Estimate) -> String {
    format!(
        "{:.6e} ± {:.1e} (95 %: [{:.6e}, {:.6e}])",
        e.value, e.se, e.lo, e.hi
    )
}

fn print_load_cell(name: &str, f: &load_cell::LoadCellFit, model: &Path, plots: &[PathBuf]) {
    println!("identify {name}: a load-cell experiment, rotor {}", f.rotor);
    println!(
        "  tare                 force [{:.4}, {:.4}, {:.4}] N, torque [{:.5}, {:.5}, {:.5}] N m",
        f.tare_force_n[0],
        f.tare_force_n[1],
        f.tare_force_n[2],
        f.tare_torque_nm[0],
        f.tare_torque_nm[1],
        f.tare_torque_nm[2]
    );
    println!(
        "  alpha_mot            {} s (steps' RMS residual {:.2e} N)",
        est(&f.motor_time_constant_s),
        f.step_rms_n
    );
    for a in &f.voltages {
        println!("  at {} V ({} steps)", a.supply_v, a.points.len());
        for (k, e) in ["k2", "k1", "k0"].iter().zip(&a.thrust_map_n) {
            println!("    thrust {k}            {} N", est(e));
        }
        println!(
            "    thrust residual      RMS {:.2e} N; the pure quadratic k2 u^2 (k2 = {:.4} N): RMS {:.2e} N",
            a.thrust_rms_n, a.pure_quadratic_n.value, a.pure_quadratic_rms_n
        );
        for (k, e) in ["k2", "k1", "k0"].iter().zip(&a.torque_map_nm) {
            println!("    torque {k}            {} N m", est(e));
        }
        let kappa: Vec<f64> = a.points.iter().filter_map(|p| p.kappa_m).collect();
        let (lo, hi) = kappa
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &k| {
                (l.min(k), h.max(k))
            });
        println!(
            "    torque residual      RMS {:.2e} N m; kappa {:.5} to {:.5} m over the sweep ({:+.1} %)",
            a.torque_rms_nm,
            lo,
            hi,
            100.0 * (hi / lo - 1.0)
        );
        if let Some(s) = &a.factor {
            println!("    factor over {} V     {}", f.reference_v, est(s));
        }
    }
    if let Some(r) = &f.ratio {
        println!(
            "  thrust ratio         k1v {} 1/V, k0v {} (relative to the {} V map)",
            est(&r.k1v),
            est(&r.k0v),
            f.reference_v
        );
    }
    println!("  model                {}", model.display());
    for p in plots {
        println!("  plot                 {}", p.display());
    }
}
