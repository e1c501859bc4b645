//! The quad-x figures of docs/quad-x.md, from real runs of the release binaries (build them
//! first: `cargo build --release`): the tracking table (circle and lemniscate, drag
//! compensation on and off, RMS and max of the 3D position error over the scoring window,
//! truth mode), the delay predictor's effect, Algorithm 1 against clipping, battery
//! compensation on and off, and the lockstep real-time factor of `quadx-circle`.
//!
//! `cargo bench -p launcher --bench quadx [-- --runs N]`: N runs of quadx-circle for its
//! real-time factor (default 3; the figures of a lockstep run do not change between runs).

use std::path::PathBuf;
use std::process::Command;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(name: &str) -> serde_json::Value {
    let root = workspace();
    let out = Command::new(root.join("target/release/launcher"))
        .arg("start")
        .arg(root.join(format!("scenarios/{name}.toml")))
        .args(["--json", "--no-record"])
        .output()
        .unwrap_or_else(|e| panic!("launcher (build it with cargo build --release): {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| {
        panic!(
            "{name}: no JSON summary ({e}):\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn f(j: &serde_json::Value, path: &[&str]) -> f64 {
    let mut v = j;
    for k in path {
        v = &v[*k];
    }
    v.as_f64().unwrap_or(f64::NAN)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(3usize);

    println!("tracking, truth mode, lockstep: 3D position error over the scoring window");
    println!(
        "{:<28} {:>10} {:>10} {:>14}",
        "scenario", "RMS mm", "max mm", "attitude rad"
    );
    for name in [
        "quadx-circle",
        "quadx-circle-nocomp",
        "quadx-lemniscate",
        "quadx-lemniscate-nocomp",
        "quadx-lemniscate-pred",
        "quadx-sensors",
    ] {
        let j = run(name);
        println!(
            "{:<28} {:>10.2} {:>10.2} {:>14.4}",
            name,
            1e3 * f(&j, &["tracking", "position_rms_m"]),
            1e3 * f(&j, &["tracking", "position_max_m"]),
            f(&j, &["attitude_error_rms_rad"])
        );
    }

    println!("\nthe delay predictor (delay-compensation-s) on the circle and the lemniscate");
    println!(
        "{:<28} {:>10} {:>10}",
        "look-ahead", "circle mm", "lemn. mm"
    );
    let dir = std::env::temp_dir().join(format!("quadx-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    for tau in [0.0, 0.01, 0.02, 0.03] {
        let mut row = Vec::new();
        for base in ["quadx-circle", "quadx-lemniscate"] {
            let file = dir.join(format!("{base}-{tau}.toml"));
            let text = format!(
                "extends = \"{}\"\n[run]\nname = \"bench-delay\"\n[controller]\ndelay-compensation-s = {tau}\n",
                workspace().join(format!("scenarios/{base}.toml")).display()
            );
            std::fs::write(&file, text).expect("writing a variant");
            let out = Command::new(workspace().join("target/release/launcher"))
                .arg("start")
                .arg(&file)
                .args(["--json", "--no-record"])
                .output()
                .expect("launcher");
            let stdout = String::from_utf8_lossy(&out.stdout);
            let j: serde_json::Value =
                serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("a summary");
            row.push(1e3 * f(&j, &["tracking", "position_rms_m"]));
        }
        println!(
            "{:<28} {:>10.2} {:>10.2}",
            format!("{} ms", tau * 1e3),
            row[0],
            row[1]
        );
    }
    let _ = std::fs::remove_dir_all(&dir);

    println!("\nsaturation: Algorithm 1 against clipping");
    println!(
        "{:<28} {:>10} {:>10} {:>14} {:>10} {:>8}",
        "scenario", "RMS mm", "max mm", "attitude rad", "sat ticks", "reached"
    );
    for name in ["quadx-saturation", "quadx-saturation-clip"] {
        let j = run(name);
        println!(
            "{:<28} {:>10.1} {:>10.1} {:>14.3} {:>10} {:>8}",
            name,
            1e3 * f(&j, &["tracking", "position_rms_m"]),
            1e3 * f(&j, &["tracking", "position_max_m"]),
            f(&j, &["attitude_error_rms_rad"]),
            j["saturated_ticks"],
            j["reached_wayset"]
        );
    }

    println!("\nbattery: a discharge to 10.8 V, compensation on and off");
    println!(
        "{:<28} {:>12} {:>14} {:>10}",
        "scenario", "lowest V", "end alt. mm", "RMS mm"
    );
    for name in ["quadx-battery", "quadx-battery-nocomp"] {
        let j = run(name);
        println!(
            "{:<28} {:>12.3} {:>14.2} {:>10.2}",
            name,
            f(&j, &["battery_min_v"]),
            1e3 * f(&j, &["tracking", "end_altitude_error_m"]),
            1e3 * f(&j, &["tracking", "position_rms_m"])
        );
    }

    let mut factors: Vec<f64> = (0..runs)
        .map(|_| f(&run("quadx-circle"), &["realtime_factor"]))
        .collect();
    factors.sort_by(f64::total_cmp);
    println!(
        "\nquadx-circle lockstep real-time factor over {runs} runs: median {:.1}x (min {:.1}x, max {:.1}x)",
        factors[factors.len() / 2],
        factors[0],
        factors[factors.len() - 1]
    );
}
