//! Bad scenario files are refused with the file, the key and the reason, before any
//! process starts.

use e2e::{assert_no_resources, launcher, run_id, scenario};
use std::time::Duration;

fn variant(name: &str, from: &str, to: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(scenario("paper-b.toml")).expect("paper-b.toml");
    assert!(text.contains(from), "paper-b.toml no longer holds {from:?}");
    let dir = std::env::temp_dir().join(format!("fs-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text.replacen(from, to, 1)).expect("write");
    path
}

#[test]
fn bad_scenarios_are_refused_before_anything_starts() {
    let cases = [
        (
            "unknown-key",
            "mass-kg = 2.132",
            "wingspan-m = 2.0\nmass-kg = 2.132",
            "vehicle.wingspan-m",
            "unknown field",
        ),
        (
            "wrong-type",
            "mass-kg = 2.132",
            "mass-kg = \"heavy\"",
            "vehicle.mass-kg",
            "invalid type",
        ),
        (
            "negative-mass",
            "mass-kg = 2.132",
            "mass-kg = -2.132",
            "vehicle.mass-kg",
            "must be positive",
        ),
        (
            "negative-wayset",
            "half-width-position-m = [0.05, 0.05, 0.05]",
            "half-width-position-m = [0.05, -0.05, 0.05]",
            "wayset.half-width-position-m",
            "must be positive",
        ),
        (
            "hover-above-max",
            "spin-max-radps = 754.0",
            "spin-max-radps = 300.0",
            "vehicle.spin-max-radps",
            "cannot hover",
        ),
    ];
    for (name, from, to, key, reason) in cases {
        let path = variant(name, from, to);
        let p = path.to_str().expect("utf-8");
        let id = run_id(&format!("bad-{name}"));
        for args in [
            vec!["check", p],
            vec!["start", p, "--json", "--run-id", &id],
        ] {
            let out = launcher(&args, Duration::from_secs(60));
            assert_eq!(
                out.code, 2,
                "{name} {args:?}: exit {}\n{}",
                out.code, out.stderr
            );
            for want in [p, key, reason] {
                assert!(
                    out.stderr.contains(want),
                    "{name}: stderr lacks {want:?}:\n{}",
                    out.stderr
                );
            }
            assert!(
                out.stdout.is_empty(),
                "{name}: nothing may run: {}",
                out.stdout
            );
            // Nothing was created in shared memory: no process or service started.
            assert!(
                runtime::run_resources(&id).is_empty(),
                "{name}: resources were created"
            );
        }
        assert_no_resources(&id);
    }
}

#[test]
fn shipped_scenarios_pass_check() {
    for name in ["paper-b.toml", "paper-b-limited.toml"] {
        let path = scenario(name);
        let out = launcher(
            &["check", path.to_str().expect("utf-8")],
            Duration::from_secs(60),
        );
        assert_eq!(out.code, 0, "{name}: {}", out.stderr);
        assert!(out.stdout.starts_with("ok:"), "{}", out.stdout);
    }
}

#[test]
fn a_missing_file_is_a_clear_error() {
    let out = launcher(
        &["start", "/nonexistent/scenario.toml"],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("/nonexistent/scenario.toml") && out.stderr.contains("cannot read"),
        "{}",
        out.stderr
    );
}

/// `launcher check --print` shows a variant resolved: its base's tables merged in, its own
/// values over them, no `extends` left; a base that is missing or extends itself is refused
/// with the key `extends`.
#[test]
fn extends_resolves_and_bad_bases_are_refused() {
    let path = scenario("faults/kill-controller.toml");
    let out = launcher(
        &["check", "--print", path.to_str().expect("utf-8")],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    for want in [
        "kind = \"tilt-quad\"",
        "mass-kg = 2.132",
        "name = \"kill-controller\"",
        "center-position-m = [1.0, 0.0, 2.0]",
    ] {
        assert!(out.stdout.contains(want), "lacks {want:?}:\n{}", out.stdout);
    }
    assert!(!out.stdout.contains("extends"), "{}", out.stdout);
    assert!(
        out.stdout
            .lines()
            .last()
            .is_some_and(|l| l.starts_with("ok:"))
    );

    let dir = std::env::temp_dir().join(format!("fs-extends-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    std::fs::write(dir.join("loop.toml"), "extends = \"loop.toml\"\n").expect("write");
    std::fs::write(dir.join("orphan.toml"), "extends = \"gone.toml\"\n").expect("write");
    for (file, reason) in [
        ("loop.toml", "extends itself"),
        ("orphan.toml", "cannot read"),
    ] {
        let p = dir.join(file);
        let out = launcher(
            &["check", p.to_str().expect("utf-8")],
            Duration::from_secs(60),
        );
        assert_eq!(out.code, 2, "{file}: {}", out.stderr);
        assert!(
            out.stderr.contains("key `extends`") && out.stderr.contains(reason),
            "{file}: {}",
            out.stderr
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
