//! `launcher fault-table [SCENARIO...] [--json] [--output-dir DIR] [--remote S=EP]`: the figures of the
//! fault table. Each fault scenario is run, recorded, then run again without its faults,
//! restart policies and expectations; [`crate::compare::deviation`] of the two recordings
//! is the fault's worst deviation from the path. By default every file of
//! `scenarios/faults/`, one after the other (realtime rows are judged on a wall clock that
//! two runs at once would share).

use crate::compare::{Deviation, deviation};
use crate::start::{StartArgs, execute, exit_code};
use crate::summary::FaultResponse;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Arguments of `launcher fault-table`.
#[derive(clap::Args)]
pub struct FaultTableArgs {
    /// Fault scenarios; default: every `*.toml` of `scenarios/faults/`.
    pub scenarios: Vec<PathBuf>,
    /// Also print each row as one JSON object, on a line of its own.
    #[arg(long)]
    pub json: bool,
    /// Directory of the recordings and the derived clean scenarios.
    #[arg(long, default_value = "logs")]
    pub output_dir: PathBuf,
    /// Directory of the service binaries; default: the launcher's own.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// `SERVICE=ENDPOINT` as `launcher start --remote` takes it, for the scenarios with a
    /// link fault (`link-cut`, `link-delay`: they need a link), both their runs; without
    /// it those scenarios are skipped, said so. The other scenarios fly as usual.
    #[arg(long, value_name = "SERVICE=ENDPOINT")]
    pub remote: Vec<String>,
}

/// One row: a fault scenario against its clean twin.
#[derive(Debug, Serialize)]
pub struct Row {
    /// The scenario's file stem.
    pub scenario: String,
    /// Its time mode.
    pub mode: String,
    /// Exit code of the faulted run (0: its expectations held).
    pub exit_faulted: u8,
    /// Exit code of the clean run.
    pub exit_clean: u8,
    /// The faulted run's answer to its faults (as in its summary).
    pub fault_response: Option<FaultResponse>,
    /// Sequence gaps in the faulted recording: messages lost.
    pub recording_gaps: Option<u64>,
    /// The faulted flight against the clean one.
    pub deviation: Deviation,
}

/// The scenario without its faults, restart policies and expectations: the reference
/// flight of a fault scenario (its run id and file say "clean"; the name stays, it may
/// already be as long as a name may be).
pub fn clean_scenario(text: &str) -> Result<String> {
    let mut t: toml::Table = text.parse().context("re-reading the scenario")?;
    for k in ["faults", "restart", "expect"] {
        t.remove(k);
    }
    Ok(toml::to_string(&t)?)
}

/// Runs `fault-table`; returns the exit code: 0 when every run went and every faulted run
/// met its expectations.
pub fn fault_table(args: &FaultTableArgs) -> crate::Outcome {
    table(args).map_err(|e| crate::Failure::BadInput(e.context("fault-table")))
}

fn table(args: &FaultTableArgs) -> Result<u8> {
    let files = if args.scenarios.is_empty() {
        let dir = Path::new("scenarios/faults");
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| {
                format!(
                    "listing {} (run from the repository, or name the scenarios)",
                    dir.display()
                )
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        v.sort();
        v
    } else {
        args.scenarios.clone()
    };
    // Every file is checked before anything runs: a typo in the tenth is not found after
    // nine runs.
    let loaded = files
        .iter()
        .map(|f| scenario::Scenario::load(f).map_err(|e| anyhow::anyhow!("invalid scenario: {e}")))
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(&args.output_dir)
        .with_context(|| format!("creating {}", args.output_dir.display()))?;
    println!(
        "{:<26} {:<9} {:>9} {:<20} {:>9} {:>10} {:>5} {:>5}",
        "scenario", "mode", "noticed", "fallback", "after", "worst dev", "gaps", "exit"
    );
    let mut code = crate::exit::OK;
    for (f, sc) in files.iter().zip(&loaded) {
        let stem = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let linked = crate::start::sc_needs_bridge(sc);
        if linked && args.remote.is_empty() {
            println!(
                "{stem:<26} skipped: a link fault needs a link (--remote guidance=<endpoint>)"
            );
            continue;
        }
        let remote = if linked {
            args.remote.clone()
        } else {
            Vec::new()
        };
        let row = row(args, f, &stem, remote)?;
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |s| format!("{:.1} ms", s * 1e3));
        let fr = row.fault_response.as_ref();
        println!(
            "{:<26} {:<9} {:>9} {:<20} {:>9} {:>8.4} m {:>5} {:>2}/{:<2}",
            row.scenario,
            row.mode,
            ms(fr.and_then(|r| r.detect_after_s)),
            fr.and_then(|r| r.fallback.as_deref()).unwrap_or("-"),
            ms(fr.and_then(|r| r.fallback_after_s)),
            row.deviation.max_position_m,
            row.recording_gaps.map_or("-".into(), |g| g.to_string()),
            row.exit_faulted,
            row.exit_clean,
        );
        if args.json {
            println!("{}", serde_json::to_string(&row)?);
        }
        if row.exit_faulted != crate::exit::OK || row.exit_clean != crate::exit::OK {
            code = crate::exit::EXPECTATION_FAILED;
        }
    }
    Ok(code)
}

fn row(args: &FaultTableArgs, file: &Path, stem: &str, remote: Vec<String>) -> Result<Row> {
    let run = |scenario: PathBuf, id: String| {
        let start = StartArgs {
            scenario: Some(scenario),
            from: None,
            set: Vec::new(),
            json: false,
            run_id: Some(id.clone()),
            bin_dir: args.bin_dir.clone(),
            no_record: false,
            live: None,
            live_clients: 0,
            remote: remote.clone(),
            mavlink: None,
            output_dir: args.output_dir.clone(),
            encoding: recorder::node::Encoding::default(),
            mode: None,
            stall_timeout_s: 10.0,
            one_core: None,
        };
        let mcap = args.output_dir.join(format!("{id}.mcap"));
        match execute(&start, &mut crate::start::NoObserver) {
            Ok(s) => {
                // The table's row says only the exit code: what made a run fail goes to
                // stderr, so a failed row can be read without flying it again.
                for f in &s.failures {
                    eprintln!("launcher fault-table: {id}: {f}");
                }
                (exit_code(&s), Some(s), mcap)
            }
            Err(f) => {
                eprintln!("launcher fault-table: {f}");
                (f.code(), None, mcap)
            }
        }
    };
    let pid = std::process::id();
    let (exit_faulted, summary, faulted_mcap) = run(file.into(), format!("table-{stem}-{pid}"));
    let text = scenario::resolved_text(file)?;
    let clean = args
        .output_dir
        .join(format!("table-{stem}-clean-{pid}.toml"));
    std::fs::write(&clean, clean_scenario(&text)?)
        .with_context(|| format!("writing {}", clean.display()))?;
    let (exit_clean, _, clean_mcap) = run(clean, format!("table-{stem}-clean-{pid}"));
    let d = match (
        crate::recorded::load(&clean_mcap),
        crate::recorded::load(&faulted_mcap),
    ) {
        (Ok(a), Ok(b)) => deviation(&a.truth, &b.truth),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("launcher fault-table: {stem}: no deviation: {e}");
            Deviation::default()
        }
    };
    Ok(Row {
        scenario: stem.into(),
        mode: summary.as_ref().map(|s| s.mode.clone()).unwrap_or_default(),
        exit_faulted,
        exit_clean,
        fault_response: summary.as_ref().and_then(|s| s.fault_response.clone()),
        recording_gaps: summary.as_ref().and_then(|s| s.recording_gaps),
        deviation: d,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The clean twin of every shipped fault scenario is a valid scenario with no faults,
    /// no restarts and no expectations, and otherwise the same flight.
    #[test]
    fn clean_twins_are_valid_and_fault_free() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/faults");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).expect("scenarios/faults") {
            let path = e.expect("an entry").path();
            let text = scenario::resolved_text(&path).expect("readable");
            let faulted = scenario::Scenario::parse(&path, &text).expect("valid");
            let clean = scenario::Scenario::parse(&path, &clean_scenario(&text).expect("toml"))
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!faulted.faults.is_empty(), "{}", path.display());
            assert!(clean.faults.is_empty() && clean.restart.is_empty());
            assert_eq!(clean.name, faulted.name);
            assert_eq!(clean.mode, faulted.mode);
            assert_eq!(clean.mission, faulted.mission);
            assert_eq!(clean.time_limit_ns, faulted.time_limit_ns);
            n += 1;
        }
        assert!(n >= 18, "{n} fault scenarios");
    }
}
