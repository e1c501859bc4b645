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

fn finite(j: &serde_json::Value, key: &str) -> bool {
    match &j[key] {
        serde_json::Value::Number(_) => true,
        serde_json::Value::Array(a) => a.iter().all(serde_json::Value::is_number),
        _ => false,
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
        let out = start_output(
            &file,
            &run_id(&format!("range-{name}")),
            &["--no-record"],
            Duration::from_secs(60),
        );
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
                for key in ["max_spin_applied_radps", "max_tilt_rad", "sim_time_s"] {
                    assert!(finite(&j, key), "{name}: {key} = {}", j[key]);
                }
                for key in ["min_position_m", "max_position_m", "max_tilt_rad"] {
                    assert!(
                        finite(&j["envelope"], key),
                        "{name}: envelope.{key} = {}",
                        j["envelope"][key]
                    );
                }
                // It flew: to the wayset and its hold, or to the time limit.
                let t = e2e::num(&j, "sim_time_s");
                assert!(
                    t >= 0.5 || j["reached_wayset"] == true,
                    "{name}: ended at {t} s"
                );
                eprintln!(
                    "{name}: exit {}, t = {t:.3} s, reached {}, max spin {:.0}",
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
