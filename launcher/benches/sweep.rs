//! A campaign's throughput with one run at a time and with two, on the same campaign: the
//! quad-X circle on its filter over noise seeds (`campaigns/quadx-circle-seeds.toml`, its
//! draws cut to `FS_BENCH_RUNS`, default 40), each flown whole by `launcher sweep` into a
//! directory of its own; runs a minute for each, their ratio, and whether the two tables
//! are the same (they must be: the runs are deterministic).
//!
//! `cargo bench -p launcher --bench sweep` (build the release binaries first)

use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let ws = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let runs: u64 = std::env::var("FS_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let dir = std::env::temp_dir().join(format!("fs-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a directory");
    let text = std::fs::read_to_string(ws.join("campaigns/quadx-circle-seeds.toml"))
        .expect("the campaign")
        .replace("draws = 200", &format!("draws = {runs}"))
        .replace(
            "scenario = \"../scenarios/",
            &format!("scenario = \"{}/scenarios/", ws.display()),
        );
    let file = dir.join("seeds.toml");
    std::fs::write(&file, text).expect("the campaign");
    let launcher = ws.join("target/release/launcher");
    let mut tables = Vec::new();
    let mut rates = Vec::new();
    for jobs in [1, 2] {
        let out = dir.join(format!("jobs-{jobs}"));
        let t0 = Instant::now();
        let status = std::process::Command::new(&launcher)
            .args([
                "sweep",
                file.to_str().expect("utf-8"),
                "--jobs",
                &jobs.to_string(),
            ])
            .arg("--out")
            .arg(&out)
            .current_dir(&ws)
            .stderr(std::process::Stdio::null())
            .status()
            .expect("launcher sweep");
        let took = t0.elapsed().as_secs_f64();
        let rate = runs as f64 / took * 60.0;
        println!(
            "--jobs {jobs}: {runs} runs in {took:.1} s, {rate:.1} runs a minute (exit {:?})",
            status.code()
        );
        rates.push(rate);
        tables.push(std::fs::read_to_string(out.join("runs.csv")).unwrap_or_default());
    }
    println!(
        "--jobs 2 against --jobs 1: {:.2}x; the two tables {}",
        rates[1] / rates[0],
        if tables[0] == tables[1] && !tables[0].is_empty() {
            "are the same"
        } else {
            "DIFFER"
        }
    );
    let _ = std::fs::remove_dir_all(&dir);
}
