//! `launcher report`: its table of figures, read from the recording alone, equals what the
//! launcher's summary measured over shared memory during the run; the figures are written.

use e2e::{num, run_id, test_logs};
use std::time::Duration;

#[test]
fn report_figures_equal_the_summary() {
    let f = e2e::flight("paper-a.toml", &[]);
    let j = f.json();
    let id = run_id("report");
    let mcap = f.recording.expect("recorded");
    let out_dir = test_logs().join(format!("{id}-report"));
    let out = e2e::launcher(
        &[
            "report",
            mcap.to_str().expect("utf-8"),
            "--output",
            out_dir.to_str().expect("utf-8"),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    let table = std::fs::read_to_string(out_dir.join("figures.txt")).expect("figures.txt");
    let row: Vec<&str> = table
        .lines()
        .find(|l| l.starts_with("paper-a"))
        .unwrap_or_else(|| panic!("no row of paper-a in\n{table}"))
        .split_whitespace()
        .collect();
    let col = |k: usize| -> f64 { row[k].parse().unwrap_or_else(|e| panic!("{row:?}: {e}")) };
    // Printed to 3, 1 and 3 decimals.
    assert!(
        (col(1) - num(&j, "time_to_wayset_s")).abs() <= 5e-4,
        "{row:?}"
    );
    assert!(
        (col(2) - num(&j, "max_spin_applied_radps")).abs() <= 0.05,
        "{row:?}"
    );
    assert!((col(3) - num(&j, "max_tilt_rad")).abs() <= 5e-4, "{row:?}");
    assert_eq!(
        (col(4), col(5)),
        (0.0, 0.0),
        "paper-a stays inside the bounds"
    );
    for f in ["fig2-states.svg", "fig3-rotor2.svg"] {
        let svg = std::fs::read_to_string(out_dir.join(f)).expect(f);
        assert!(svg.starts_with("<svg") || svg.contains("<svg"), "{f}");
        let curves = svg.matches("<polyline").count() + svg.matches("<path").count();
        assert!(curves >= 4, "{f}: {curves} curves");
    }
    let _ = std::fs::remove_dir_all(&out_dir);
}
