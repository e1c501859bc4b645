//! Every shipped lockstep scenario flies the same `plant/truth` sequence, to the bit, as
//! when its digest was pinned (`e2e::DIGESTS`). A change of behaviour anywhere in the chain
//! (the plant's integration, a sensor's noise, the estimator, the controller, the mixer, the
//! guidance, a fault's timing) changes a digest; a change meant to alter a flight updates
//! the table in the same commit, and says why.

use e2e::{DIGESTS, digest, recorded, recording, run_id, sim_ns, start_json};
use std::time::Duration;

#[test]
fn every_lockstep_scenario_flies_its_pinned_truth() {
    let mut wrong = Vec::new();
    for (name, pinned) in DIGESTS {
        let file = if e2e::scenario(&format!("{name}.toml")).exists() {
            format!("{name}.toml")
        } else {
            format!("faults/{name}.toml")
        };
        // A service played in Python needs the flightstack package (FS_PYTHON); without it
        // the scenario is skipped, said, and under CI that fails.
        let text = std::fs::read_to_string(e2e::scenario(&file)).unwrap_or_default();
        if text.contains("[external.") && e2e::python_with(&["flightstack._native"]).is_none() {
            continue;
        }
        // Flown once for the whole suite: the tests that check its figures share the run.
        let j = e2e::flown(&file, &[]);
        assert_eq!(j["mode"], "lockstep", "{name}");
        let d = digest(&j);
        if d != *pinned {
            wrong.push(format!("{name}: {d}, pinned {pinned}"));
        }
    }
    assert!(wrong.is_empty(), "digests changed:\n{}", wrong.join("\n"));
    // Every lockstep scenario shipped is in the table.
    for dir in ["scenarios", "scenarios/faults"] {
        for e in std::fs::read_dir(e2e::workspace().join(dir))
            .expect(dir)
            .flatten()
        {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            let name = e
                .path()
                .file_stem()
                .expect("a name")
                .to_string_lossy()
                .into_owned();
            let reproducible =
                !text.contains("mode = \"realtime\"") && !text.contains("mid-tick = true");
            if e.path().extension().is_some_and(|x| x == "toml") && reproducible {
                assert!(
                    DIGESTS.iter().any(|(n, _)| *n == name),
                    "{dir}/{name}.toml is not pinned"
                );
            }
        }
    }
}

/// A lockstep flight does not depend on when its processes run. Here the mixer, the
/// mixer and the estimator each pause 3 ms (wall time) right after each output, for one
/// second of the flight each: the rest of the chain flies the next tick meanwhile, as when
/// a loaded machine preempts a process just after it publishes, and the paused one takes
/// its next input late. The flight must be the pinned one. (The mixer and the controller once
/// took the battery, ESC and IMU samples once per wakeup instead of once per input: a
/// preempted one flew the next tick on the samples of the tick before, about one flight in
/// ten of this scenario on a loaded machine, and in every flight with these pauses.)
#[test]
fn a_lockstep_flight_does_not_depend_on_when_its_processes_run() {
    let _rt = e2e::realtime_lock();
    let name = "quadx-sensors";
    let pinned = DIGESTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, d)| *d)
        .expect("pinned");
    let file = e2e::variant(&format!("{name}.toml"), "quadx-sensors-paused", |t| {
        let mut t = t;
        for (k, topic) in ["mixer/actuators", "controller/wrench", "estimator/state"]
            .iter()
            .enumerate()
        {
            t += &format!(
                "\n[[faults]]\nkind = \"topic-pause\"\ntopic = \"{topic}\"\nat-s = {}\nduration-s = 1.0\npause-s = 0.003\n",
                2 + 2 * k
            );
        }
        t
    });
    let id = run_id("paused");
    let j = start_json(&file, &id, &[], Duration::from_secs(300));
    assert_eq!(digest(&j), pinned, "{name} with its processes paused");
    // The pauses happened: inside its second, each paused topic was sent at most once per
    // 3 ms of wall time (the header's publish clock), and outside it far faster.
    let mcap = recording(&id);
    for (k, topic) in ["/mixer/actuators", "/controller/wrench", "/estimator/state"]
        .iter()
        .enumerate()
    {
        let from = (2 + 2 * k) as u64 * 1_000_000_000;
        let msgs = recorded(&mcap, topic);
        let (mut inside, mut outside) = (Vec::new(), Vec::new());
        for w in msgs.windows(2) {
            let wall =
                |m: &serde_json::Value| m["header"]["wall_publish_ns"].as_u64().expect("wall");
            let gap = wall(&w[1]).saturating_sub(wall(&w[0]));
            let t = sim_ns(&w[0]);
            if (from..from + 999_000_000).contains(&t) {
                inside.push(gap);
            } else if t < 1_000_000_000 {
                outside.push(gap);
            }
        }
        inside.sort_unstable();
        outside.sort_unstable();
        assert!(
            inside.len() >= 990,
            "{topic}: {} messages in its second",
            inside.len()
        );
        assert!(
            inside[0] >= 3_000_000,
            "{topic}: a gap of {} ns in its pause",
            inside[0]
        );
        let median = outside[outside.len() / 2];
        assert!(
            median < 3_000_000,
            "{topic}: median gap {median} ns unpaused"
        );
    }
}
