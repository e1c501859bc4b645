//! Values at the edges of their physical ranges: a scenario the launcher accepts flies with
//! a finite state throughout, or is refused with its key; the launcher never panics. (The
//! unit test `mutated_scenarios_are_refused_by_key_or_stay_finite` of the scenario crate
//! covers NaN, infinities and wrong types on every key of every shipped file; this one flies
//! what validates.)

use e2e::{replace, run_id, start_output, variant};
use std::time::Duration;

/// An edit of a scenario's text: (what, by what).
type Edit<'a> = (&'a str, &'a str);

/// Paper B (limits off: the plant applies whatever is demanded) with some changes, cut to
/// 2 s.
fn mutant(name: &str, edits: &[Edit]) -> String {
    variant("paper-b.toml", &format!("range-{name}"), |t| {
        let t = replace(&t, "time-limit-s = 10.0", "time-limit-s = 2.0");
        edits.iter().fold(t, |t, (from, to)| replace(&t, from, to))
    })
}

/// Whether every number in `v` is finite: the recording's JSON writes a NaN or an infinity
/// as null, which no field of a message is otherwise.
fn finite(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Null => false,
        serde_json::Value::Number(n) => n.as_f64().is_some_and(f64::is_finite),
        serde_json::Value::Array(a) => a.iter().all(finite),
        serde_json::Value::Object(m) => m.values().all(finite),
        _ => true,
    }
}

#[test]
fn values_at_the_edges_fly_finite_or_are_refused_by_key() {
    let cases: [(&str, &[Edit]); 11] = [
        ("light", &[("mass-kg = 2.132", "mass-kg = 0.001")]),
        (
            "thin",
            &[(
                "inertia-kgm2 = [0.043, 0.055, 0.092]",
                "inertia-kgm2 = [1e-7, 1e-7, 1e-7]",
            )],
        ),
        (
            "short-arm",
            &[("arm-length-m = 0.36", "arm-length-m = 0.001")],
        ),
        ("low-g", &[("gravity-mps2 = 9.81", "gravity-mps2 = 1.0")]),
        ("high-g", &[("gravity-mps2 = 9.81", "gravity-mps2 = 50.0")]),
        (
            "stiff",
            &[
                ("k1 = 225.0", "k1 = 5e4"),
                ("k2 = 30.0", "k2 = 500.0"),
                ("k3 = 225.0", "k3 = 5e4"),
                ("k4 = 30.0", "k4 = 500.0"),
            ],
        ),
        (
            "fast",
            &[(
                "velocity-mps = [0.0, 0.0, 0.0]",
                "velocity-mps = [100.0, -100.0, 100.0]",
            )],
        ),
        (
            "spinning",
            &[(
                "body-rates-radps = [0.0, 0.0, 0.0]",
                "body-rates-radps = [100.0, -100.0, 100.0]",
            )],
        ),
        (
            "far",
            &[(
                "t-s = 0.0\nposition-m = [1.0, 0.0, 1.0]",
                "t-s = 0.0\nposition-m = [1e4, 0.0, 1.0]",
            )],
        ),
        ("drag", &[("ktau = 5.997e-7", "ktau = 1.0")]),
        (
            "stiff-limited",
            &[
                ("actuator-limits = false", "actuator-limits = true"),
                ("k1 = 225.0", "k1 = 5e4"),
                ("k2 = 30.0", "k2 = 500.0"),
            ],
        ),
    ];
    let mut flown = 0;
    for (name, edits) in cases {
        let file = mutant(name, edits);
        let id = run_id(&format!("range-{name}"));
        let out = start_output(&file, &id, &[], Duration::from_secs(60));
        match out.code {
            2 => {
                eprintln!("{name}: refused: {}", out.stderr.trim());
                assert!(
                    out.stderr.contains("key `") && !out.stderr.contains("panicked"),
                    "{name}: refused without a key:\n{}",
                    out.stderr
                )
            }
            0 | 1 => {
                let j = out.json();
                // Every field of the true state, on every tick of the flight.
                let truth = e2e::recorded(&e2e::recording(&id), "/plant/truth");
                let ticks = (e2e::num(&j, "sim_time_s") * 1000.0).round() as usize + 1;
                assert_eq!(truth.len(), ticks, "{name}: ticks recorded");
                for m in &truth {
                    assert!(finite(m), "{name}: {m}");
                }
                let _ = std::fs::remove_file(e2e::test_logs().join(format!("{id}.mcap")));
                // It flew: to the wayset and its hold, or to the time limit.
                let t = e2e::num(&j, "sim_time_s");
                assert!(
                    t >= 0.5 || j["reached_wayset"] == true,
                    "{name}: ended at {t} s"
                );
                eprintln!(
                    "{name}: exit {}, t = {t:.3} s, reached {}, max spin {:.0}, every tick finite",
                    out.code,
                    j["reached_wayset"],
                    e2e::num(&j, "max_spin_applied_radps")
                );
                flown += 1;
            }
            c => panic!(
                "{name}: exit {c}\nstdout:\n{}\nstderr:\n{}",
                out.stdout, out.stderr
            ),
        }
    }
    assert!(flown >= 8, "only {flown} of the edge cases flew");
}

/// The README's ranges, just past each end: a mass above a tonne, a gain above 5e4 s^-2, a
/// speed above 100 m/s, a position beyond 10 km. Each is refused before anything starts,
/// naming its key; on the bound itself, the key takes it.
#[test]
fn just_past_each_physical_range_is_refused_by_key() {
    let cases: [(&str, Edit, Edit, &str); 4] = [
        (
            "heavy",
            ("mass-kg = 2.132", "mass-kg = 1000.0"),
            ("mass-kg = 2.132", "mass-kg = 1000.001"),
            "vehicle.mass-kg",
        ),
        (
            "stiffer",
            ("k1 = 225.0", "k1 = 5e4"),
            ("k1 = 225.0", "k1 = 5.0001e4"),
            "controller.k1",
        ),
        (
            "faster",
            (
                "velocity-mps = [0.0, 0.0, 0.0]",
                "velocity-mps = [100.0, 0.0, 0.0]",
            ),
            (
                "velocity-mps = [0.0, 0.0, 0.0]",
                "velocity-mps = [100.001, 0.0, 0.0]",
            ),
            "initial.velocity-mps",
        ),
        (
            "farther",
            (
                "t-s = 0.0\nposition-m = [1.0, 0.0, 1.0]",
                "t-s = 0.0\nposition-m = [1e4, 0.0, 1.0]",
            ),
            (
                "t-s = 0.0\nposition-m = [1.0, 0.0, 1.0]",
                "t-s = 0.0\nposition-m = [10000.01, 0.0, 1.0]",
            ),
            "position-m",
        ),
    ];
    for (name, on, past, key) in cases {
        let taken = mutant(&format!("{name}-on"), &[on]);
        let out = e2e::launcher(&["check", &taken], Duration::from_secs(30));
        // The key itself takes it (a tonne on paper-b's rotors is refused, for its hover
        // spin, by another key).
        assert!(
            out.code == 0 || (out.code == 2 && !out.stderr.contains(key)),
            "{name}: on the bound: {}",
            out.stderr
        );
        let refused = mutant(&format!("{name}-past"), &[past]);
        let out = e2e::launcher(&["check", &refused], Duration::from_secs(30));
        assert_eq!(out.code, 2, "{name}: past the bound: {}", out.stdout);
        assert!(
            out.stderr.contains(key) && !out.stderr.contains("panicked"),
            "{name}: not refused by {key}: {}",
            out.stderr
        );
    }
}
