//! `launcher identify <recording> [--json] [--out DIR]`: a vehicle identified from its own
//! experiments. The recorded scenario says which experiment the recording holds; its fits
//! give each parameter with its standard error and 95 % interval, the plots of the seed's
//! figures, and a `[model]` file a scenario extends to fly on what was identified (the
//! plant keeps `[vehicle]`, the truth).
//!
//! The experiments: a load-cell sweep (`[load-cell]`, [`load_cell`]; a quad-plus's is seed
//! 003's throttle-to-thrust measurement, [`throttle`]), a quad-x hover through
//! a battery's discharge for the thrust ratio ([`discharge`]), and the rotor drag from a
//! quad-x trajectory flight ([`drag`]), and a quad-plus's roll axis from seed 003's square
//! signal ([`roll`]). A recording of
//! anything else, too short, saturated or without the topics the fit needs is refused,
//! naming why (exit 2).

mod discharge;
mod drag;
mod fit;
pub mod load_cell;
mod plots;
mod roll;
mod throttle;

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
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .recording
            .file_stem()
            .map_or("run".into(), |s| s.to_string_lossy().to_string());
        PathBuf::from("logs/identify").join(stem)
    });
    let Some(cfg) = &sc.load_cell else {
        let square = sc
            .mission
            .iter()
            .find_map(|m| Some((m.identify_roll_torque_nm?, m.t_ns)));
        if let (scenario::VehicleConfig::QuadPlus(q), Some(square)) = (&sc.model, square) {
            return roll(a, &name, &bytes, square, q.params.inertia_kgm2[2], &out);
        }
        if let (scenario::VehicleConfig::QuadX(q), Some(tr)) = (&sc.model, &sc.trajectory) {
            // A hover of a vehicle with a battery is a discharge; any other trajectory
            // excites the rotor drag.
            let hover = matches!(tr.trajectory, vehicle::trajectory::Trajectory::Hover { .. });
            if hover && q.params.battery.is_some() {
                return discharge(a, &name, &bytes, &q.params, &out);
            }
            return drag(a, &name, &bytes, &sc, &out);
        }
        return Err(Failure::bad(format!(
            "{name}: scenario '{}' is no identification experiment (a [load-cell] sweep, scenarios/quadx-loadcell.toml or scenarios/quad-plus-throttle-map.toml; a quad-x hover through a discharge, scenarios/quadx-hover-discharge.toml; a quad-x trajectory flight for the rotor drag, scenarios/quadx-circle.toml; or a quad-plus square signal, scenarios/quad-plus-identify.toml)",
            sc.name
        )));
    };
    let samples = topic::<LoadCell>(
        &bytes,
        &name,
        "plant/load-cell",
        "the fit needs the cell's samples",
    )?;
    if let scenario::VehicleConfig::QuadPlus(_) = &sc.model {
        return throttle(a, &name, &bytes, cfg, &samples, &out);
    }
    let f = load_cell::fit(cfg, &samples).map_err(|e| Failure::bad(format!("{name}: {e}")))?;
    let model = write_out(&out, "model.toml", &f.model_toml(&name))?;
    let mut figures = Vec::new();
    for (file, svg) in plots::load_cell(&f).map_err(Failure::failed)? {
        figures.push(write_out(&out, &file, &svg)?);
    }
    print_load_cell(&name, &f, &model, &figures);
    print_json(a, &f, "load-cell", &model, &figures)?;
    Ok(exit::OK)
}

/// Writes `text` to `out/file` (the directory made first): the file's path.
fn write_out(out: &Path, file: &str, text: &str) -> Result<PathBuf, Failure> {
    std::fs::create_dir_all(out).map_err(|e| Failure::failed(format!("{}: {e}", out.display())))?;
    let p = out.join(file);
    std::fs::write(&p, text).map_err(|e| Failure::failed(format!("{}: {e}", p.display())))?;
    Ok(p)
}

/// The recording's messages of `topic` (`plant/esc`), sorted by time, one a tick; refused
/// when it has none, naming what the fit `needs` them for.
fn topic<T: ipc_types::Stamped + ipc_types::Payload>(
    bytes: &[u8],
    name: &str,
    topic: &str,
    needs: &str,
) -> Result<Vec<T>, Failure> {
    let stream = mcap::MessageStream::new(bytes)
        .map_err(|e| Failure::bad(format!("{name}: not an MCAP file: {e}")))?;
    let channel = format!("/{topic}");
    let mut out: Vec<T> = stream
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == channel)
        .filter_map(|m| recorder::read::decode::<T>(&m).ok())
        .collect();
    if out.is_empty() {
        return Err(Failure::bad(format!(
            "{name}: no {topic} messages: {needs}"
        )));
    }
    out.sort_by_key(|s| s.header().sim_time_ns);
    out.dedup_by_key(|s| s.header().sim_time_ns);
    Ok(out)
}

/// With `--json`: the fit `f` as one JSON object on the last line of stdout, with its
/// experiment, its model file and its plots (when it draws any).
fn print_json(
    a: &IdentifyArgs,
    f: &impl serde::Serialize,
    experiment: &str,
    model: &Path,
    plots: &[PathBuf],
) -> Result<(), Failure> {
    if a.json {
        let mut j = serde_json::to_value(f).map_err(Failure::failed)?;
        j["experiment"] = experiment.into();
        j["model_file"] = model.display().to_string().into();
        if !plots.is_empty() {
            j["plots"] = plots.iter().map(|p| p.display().to_string()).collect();
        }
        println!("{j}");
    }
    Ok(())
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

/// Seed 003's square signal on roll: the axis's inertia and lag.
fn roll(
    a: &IdentifyArgs,
    name: &str,
    bytes: &[u8],
    (amplitude, from_ns): (f64, u64),
    izz: f64,
    out: &Path,
) -> Outcome {
    let needs = "the roll fit needs the commanded torque and the gyro";
    let wrench = topic::<ipc_types::Wrench>(bytes, name, "controller/wrench", needs)?;
    let imu = topic::<ipc_types::Imu>(bytes, name, "plant/imu", needs)?;
    let f = roll::fit(amplitude, from_ns, &wrench, &imu)
        .map_err(|e| Failure::bad(format!("{name}: {e}")))?;
    let model = write_out(out, "model.toml", &f.model_toml(name, izz))?;
    println!(
        "identify {name}: seed 003's square signal on roll ({} N m from {:.2} s, {} ticks)",
        f.amplitude_nm, f.from_s, f.samples
    );
    println!("  G = 1 / I_xx         {} rad/s^2 per N m", est(&f.gain));
    println!("  I_xx                 {} kg m^2", est(&f.inertia_xx_kgm2));
    println!("  lag                  {} s", est(&f.time_constant_s));
    println!(
        "  residual             RMS {:.2e} rad/s of the rates' {:.2e} rad/s",
        f.residual_rms_radps, f.rate_rms_radps
    );
    println!("  model                {}", model.display());
    print_json(a, &f, "roll-axis", &model, &[])?;
    Ok(exit::OK)
}

/// Seed 003's throttle-to-thrust measurements.
fn throttle(
    a: &IdentifyArgs,
    name: &str,
    bytes: &[u8],
    cfg: &scenario::load_cell::LoadCellConfig,
    cells: &[LoadCell],
    out: &Path,
) -> Outcome {
    let esc = topic::<ipc_types::Esc>(
        bytes,
        name,
        "plant/esc",
        "the lag and Throttle2AV need the rotor's speed",
    )?;
    let f = throttle::fit(cfg, cells, &esc).map_err(|e| Failure::bad(format!("{name}: {e}")))?;
    let model = write_out(out, "model.toml", &f.model_toml(name))?;
    let mut figures = Vec::new();
    for (file, svg) in plots::throttle(&f).map_err(Failure::failed)? {
        figures.push(write_out(out, &file, &svg)?);
    }
    println!(
        "identify {name}: seed 003's throttle-to-thrust measurements, rotor {} ({} throttles at {} V)",
        f.rotor,
        f.points.len(),
        f.supply_v
    );
    println!(
        "  tare                 force z {:.4} N, torque z {:.5} N m",
        f.tare_force_n[2], f.tare_torque_nm[2]
    );
    println!(
        "  motor lag            {} s (the speed's RMS residual {:.2e} rad/s)",
        est(&f.motor_time_constant_s),
        f.speed_rms_radps
    );
    println!(
        "  k of (2)             {} N s^2 (RMS {:.2e} N)",
        est(&f.thrust_constant),
        f.thrust_rms_n
    );
    println!(
        "  b of (5)             {} N m s^2 (RMS {:.2e} N m)",
        est(&f.yaw_constant),
        f.torque_rms_nm
    );
    for (c, e) in ["c2", "c1", "c0"].iter().zip(&f.throttle_map_radps) {
        println!("  Throttle2AV {c}       {} rad/s", est(e));
    }
    println!(
        "    residual           RMS {:.2e} rad/s",
        f.throttle_rms_radps
    );
    for (i, e) in f.thrust_polynomial_n.iter().enumerate() {
        println!("  T(u) p{}              {} N", 4 - i, est(e));
    }
    println!("    residual           RMS {:.2e} N", f.polynomial_rms_n);
    println!("  model                {}", model.display());
    for p in &figures {
        println!("  plot                 {}", p.display());
    }
    print_json(a, &f, "throttle-map", &model, &figures)?;
    Ok(exit::OK)
}

/// The thrust ratio from a hover through a discharge.
fn discharge(
    a: &IdentifyArgs,
    name: &str,
    bytes: &[u8],
    model: &vehicle::quad_x::QuadXParams,
    out: &Path,
) -> Outcome {
    use ipc_types::{Actuators, Battery, Esc};
    let needs = "the discharge fit needs the battery's voltage, the motor inputs and the speed controllers' thrusts";
    let battery = topic::<Battery>(bytes, name, "plant/battery", needs)?;
    let actuators = topic::<Actuators>(bytes, name, "mixer/actuators", needs)?;
    let esc = topic::<Esc>(bytes, name, "plant/esc", needs)?;
    let f = discharge::fit(
        &battery,
        &actuators,
        &esc,
        model.thrust_map,
        model.motor_time_constant_s,
    )
    .map_err(|e| Failure::bad(format!("{name}: {e}")))?;
    let model_file = write_out(out, "model.toml", &f.model_toml(name))?;
    let figure = write_out(
        out,
        "thrust-ratio.svg",
        &plots::discharge(&f).map_err(Failure::failed)?,
    )?;
    println!(
        "identify {name}: a hover through a discharge ({} battery samples, {:.2} to {:.2} V, {} saturated left out)",
        f.samples, f.voltage_v[0], f.voltage_v[1], f.saturated
    );
    println!("  k1v                  {} 1/V", est(&f.k1v));
    println!("  k0v                  {}", est(&f.k0v));
    println!(
        "  relative to the map  [{:.6}, {:.6}, {:.6}] N (the model's, flown); residual RMS {:.2e}",
        f.thrust_map_n[0], f.thrust_map_n[1], f.thrust_map_n[2], f.rms
    );
    println!("  model                {}", model_file.display());
    println!("  plot                 {}", figure.display());
    print_json(a, &f, "discharge", &model_file, &[figure])?;
    Ok(exit::OK)
}

/// The rotor drag from a trajectory flight.
fn drag(
    a: &IdentifyArgs,
    name: &str,
    bytes: &[u8],
    sc: &scenario::Scenario,
    out: &Path,
) -> Outcome {
    use ipc_types::{Esc, EstimatedState, Imu};
    let needs = "the drag fit needs the IMU, the speed controllers' thrusts and the estimate";
    let imu = topic::<Imu>(bytes, name, "plant/imu", needs)?;
    let esc = topic::<Esc>(bytes, name, "plant/esc", needs)?;
    let state = topic::<EstimatedState>(bytes, name, "estimator/state", needs)?;
    let f = drag::fit(&imu, &esc, &state, sc.model.mass_kg())
        .map_err(|e| Failure::bad(format!("{name}: {e}")))?;
    let model = write_out(out, "model.toml", &f.model_toml(name))?;
    println!(
        "identify {name}: the rotor drag from a flight ({} ticks, up to {:.2} m/s)",
        f.ticks, f.max_speed_mps
    );
    for (k, e) in ["d_x", "d_y", "d_z"].iter().zip(&f.rotor_drag_per_s) {
        println!("  {k}                  {} 1/s", est(e));
    }
    println!("  k_h                  {} 1/m", est(&f.thrust_kh_per_m));
    println!(
        "  accelerometer bias   [{:.4}, {:.4}, {:.4}] m/s^2; residual RMS [{:.2e}, {:.2e}, {:.2e}] m/s^2",
        f.accel_bias_mps2[0],
        f.accel_bias_mps2[1],
        f.accel_bias_mps2[2],
        f.rms_mps2[0],
        f.rms_mps2[1],
        f.rms_mps2[2]
    );
    println!("  model                {}", model.display());
    print_json(a, &f, "drag", &model, &[])?;
    Ok(exit::OK)
}
