//! `launcher sweep`: a campaign's runs in parallel, their table the same on every reading of
//! the campaign (run twice, stopped and resumed, planned and run through GNU parallel then
//! collected), and a bad campaign refused before any run.

use e2e::run_id;
use std::path::{Path, PathBuf};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(600);

/// The wayset the take-off holds on its filter's noise.
const WIDE: &str = "\"wayset.half-width-position-m=[0.05, 0.05, 0.05]\", \
    \"wayset.half-width-euler-rad=[0.05, 0.05, 0.05]\", \
    \"wayset.half-width-velocity-mps=[0.1, 0.1, 0.1]\", \
    \"wayset.half-width-body-rates-radps=[0.3, 0.3, 0.3]\"";

/// The test campaign: the quad-X's take-off on its filter, over two climb times and two
/// draws of the noise seed each.
fn campaign(dir: &Path, name: &str, extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir).expect("the campaign's directory");
    let file = dir.join(format!("{name}.toml"));
    let text = format!(
        "[campaign]\n\
         scenario = {:?}\n\
         draws = 2\n\
         seed = 3\n\
         figures = [\"time_to_wayset_s\", \"estimation_rms.position_m\", \"envelope.max_tilt_rad\", \"realtime_factor\"]\n\
         set = [\"estimator.mode=\\\"filter\\\"\", {WIDE}]\n\
         [[vary]]\n\
         key = \"trajectory.duration-s\"\n\
         values = [1.5, 3.0]\n\
         [[vary]]\n\
         key = \"run.seed\"\n\
         integers = [0, 1000000]\n\
         [[success]]\n\
         figure = \"time_to_wayset_s\"\n\
         at-most = 5.0\n\
         {extra}",
        e2e::workspace()
            .join("scenarios/quadx-takeoff.toml")
            .display()
            .to_string()
    );
    std::fs::write(&file, text).expect("the campaign file");
    file
}

fn sweep(args: &[&str]) -> e2e::Output {
    let _lock = e2e::lockstep_lock();
    let mut all = vec!["sweep"];
    all.extend_from_slice(args);
    e2e::launcher(&all, WATCHDOG)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// Four runs, two at once: every row there, each a success, the seeds' noise in the
/// estimate, the wall-clock figures in their own file; flown again into another directory,
/// the same table to the byte; the report names the worst runs' commands.
#[test]
fn a_campaign_flies_its_runs_in_parallel_and_gives_the_same_table_twice() {
    let dir = e2e::test_logs().join(run_id("sweep"));
    let _ = std::fs::remove_dir_all(&dir);
    let file = campaign(&dir, "takeoff", "");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let out = sweep(&[s(&file), "--out", s(&a), "--jobs", "2"]);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert!(out.stderr.contains("[4/4]"), "progress: {}", out.stderr);
    let table = std::fs::read_to_string(a.join("runs.csv")).expect("runs.csv");
    let rows: Vec<Vec<&str>> = table.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows[0],
        [
            "run",
            "trajectory.duration-s",
            "run.seed",
            "outcome",
            "time_to_wayset_s",
            "estimation_rms.position_m",
            "envelope.max_tilt_rad"
        ],
        "{table}"
    );
    assert_eq!(rows.len(), 5, "{table}");
    for (k, r) in rows[1..].iter().enumerate() {
        assert_eq!(r[0], k.to_string());
        assert_eq!(r[1], if k < 2 { "1.5" } else { "3.0" });
        assert_eq!(r[3], "success", "{table}");
        let rms: f64 = r[5].parse().expect("a figure");
        assert!(rms > 0.0 && rms < 0.05, "{rms}");
    }
    // Other seeds, other noise: the estimate's error differs between a point's draws.
    assert_ne!(rows[1][2], rows[2][2]);
    assert_ne!(rows[1][5], rows[2][5]);
    // A longer climb reaches later.
    let t = |r: &Vec<&str>| r[4].parse::<f64>().expect("a time");
    assert!(t(&rows[3]) > t(&rows[1]) + 0.5, "{table}");
    // What depends on the machine is apart.
    let wall = std::fs::read_to_string(a.join("wall.csv")).expect("wall.csv");
    assert!(wall.starts_with("run,wall_time_s,realtime_factor\n") && wall.lines().count() == 5);
    let report = std::fs::read_to_string(a.join("report.md")).expect("report.md");
    assert!(
        report.contains("4 of 4 runs flown, 4 successful (100.0 %)"),
        "{report}"
    );
    assert!(report.contains("launcher start ") && report.contains("--set 'run.seed="));
    // A histogram a figure, and each figure against each numeric varied key, linked.
    for plot in [
        "plots/time_to_wayset_s.svg",
        "plots/time_to_wayset_s-vs-trajectory.duration-s.svg",
        "plots/estimation_rms.position_m-vs-run.seed.svg",
    ] {
        let svg = std::fs::read_to_string(a.join(plot)).unwrap_or_else(|e| panic!("{plot}: {e}"));
        assert!(svg.starts_with("<svg"), "{plot}");
        assert!(report.contains(&format!("]({plot})")), "{report}");
    }
    let scatter = std::fs::read_to_string(a.join("plots/time_to_wayset_s-vs-run.seed.svg"))
        .expect("a scatter");
    assert_eq!(scatter.matches("<circle").count(), 4, "a point a run");
    // Each run's summary kept whole.
    let one: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("runs/000003.json")).expect("run 3"))
            .expect("its JSON");
    assert_eq!(one["summary"]["expectations_met"], true);
    assert_eq!(one["sets"][5], "trajectory.duration-s=3.0");

    let again = sweep(&[s(&file), "--out", s(&b), "--jobs", "1"]);
    assert_eq!(again.code, 0, "{}", again.stderr);
    assert_eq!(
        std::fs::read_to_string(b.join("runs.csv")).expect("runs.csv"),
        table,
        "the same campaign, the same table"
    );
    // A directory holds one campaign: this one changed is refused there.
    let changed = campaign(&dir, "takeoff", "# changed\n");
    let refused = sweep(&[s(&changed), "--out", s(&a)]);
    assert_eq!(refused.code, 2, "{}", refused.stderr);
    assert!(
        refused.stderr.contains("holds another campaign"),
        "{}",
        refused.stderr
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Stopped (SIGINT) after its first runs, then started again: the finished runs are not
/// flown again, and the table is the unbroken campaign's. Then the same campaign planned as
/// one command a run, run through GNU parallel into a directory of its own and collected:
/// the same table again.
#[test]
fn a_stopped_campaign_resumes_and_a_planned_one_is_collected_to_the_same_table() {
    let dir = e2e::test_logs().join(run_id("sweep-resume"));
    let _ = std::fs::remove_dir_all(&dir);
    let file = campaign(&dir, "takeoff", "");
    let whole = dir.join("whole");
    let out = sweep(&[s(&file), "--out", s(&whole), "--jobs", "2"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let want = std::fs::read_to_string(whole.join("runs.csv")).expect("runs.csv");

    let broken = dir.join("broken");
    let lock = e2e::lockstep_lock();
    let child = std::process::Command::new(e2e::bin("launcher"))
        .args(["sweep", s(&file), "--out", s(&broken), "--jobs", "1"])
        .current_dir(e2e::workspace())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the sweep");
    let t0 = std::time::Instant::now();
    while !broken.join("runs/000001.json").exists() {
        assert!(t0.elapsed() < WATCHDOG, "no second run");
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kill(2) of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let stopped = child.wait_with_output().expect("the sweep ends");
    drop(lock);
    let err = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(3), "{err}");
    assert!(err.contains("again resumes"), "{err}");
    let flown = std::fs::read_dir(broken.join("runs"))
        .expect("runs")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".json"))
        .count();
    assert!(
        (2..4).contains(&flown),
        "{flown} runs kept of the stopped campaign"
    );
    let resumed = sweep(&[s(&file), "--out", s(&broken), "--jobs", "2"]);
    assert_eq!(resumed.code, 0, "{}", resumed.stderr);
    assert!(
        resumed
            .stderr
            .contains(&format!("{flown} done before, {} to fly", 4 - flown)),
        "{}",
        resumed.stderr
    );
    assert_eq!(
        std::fs::read_to_string(broken.join("runs.csv")).expect("runs.csv"),
        want,
        "resumed, the unbroken table"
    );

    // The plan: one command a run, and a Slurm array job.
    let planned = dir.join("planned");
    let out = sweep(&[s(&file), "--out", s(&planned), "--plan"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let jobs = std::fs::read_to_string(planned.join("plan/jobs.txt")).expect("jobs.txt");
    assert_eq!(jobs.lines().count(), 4);
    assert!(
        jobs.lines()
            .all(|l| l.contains(" sweep ") && l.contains(" --run "))
    );
    let slurm = std::fs::read_to_string(planned.join("plan/slurm.sh")).expect("slurm.sh");
    assert!(slurm.contains("#SBATCH --array=0-3") && slurm.contains("$SLURM_ARRAY_TASK_ID"));
    if std::process::Command::new("parallel")
        .arg("--version")
        .output()
        .is_err()
    {
        e2e::skip("GNU parallel is not installed (apt-get install parallel)");
        return;
    }
    // Run through GNU parallel, into a machine's directory of its own, then collected.
    let machine = dir.join("machine");
    std::fs::create_dir_all(&machine).expect("its directory");
    let jobs = jobs.replace(s(&planned), s(&machine));
    {
        let _lock = e2e::lockstep_lock();
        let claim = sweep(&[s(&file), "--out", s(&machine), "--plan"]);
        assert_eq!(claim.code, 0, "{}", claim.stderr);
        let mut p = std::process::Command::new("parallel")
            .args(["--will-cite", "--jobs", "2"])
            .current_dir(e2e::workspace())
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("parallel");
        use std::io::Write;
        p.stdin
            .take()
            .expect("stdin")
            .write_all(jobs.as_bytes())
            .expect("the jobs");
        let done = p.wait_with_output().expect("parallel ends");
        assert!(
            done.status.success(),
            "{}",
            String::from_utf8_lossy(&done.stderr)
        );
    }
    let out = sweep(&[s(&file), "--out", s(&planned), "--collect", s(&machine)]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("4 runs' summaries merged"),
        "{}",
        out.stderr
    );
    assert_eq!(
        std::fs::read_to_string(planned.join("runs.csv")).expect("runs.csv"),
        want,
        "through parallel and collected, the same table"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A bad key, an impossible draw and an unknown figure are each refused before any run,
/// named.
#[test]
fn a_bad_campaign_is_refused_before_any_run_naming_what_is_wrong() {
    let dir = e2e::test_logs().join(run_id("sweep-bad"));
    let _ = std::fs::remove_dir_all(&dir);
    for (name, extra, says) in [
        (
            "key",
            "[[vary]]\nkey = \"vehicle.mass-kgg\"\nvalues = [1.0]\n",
            "mass-kgg",
        ),
        (
            "draw",
            "[[vary]]\nkey = \"vehicle.mass-kg\"\nuniform = [-1.0, -0.5]\n",
            "run 0 (--set",
        ),
        (
            "figure",
            "",
            "figure 'tracking.rms' is not a figure of the summary",
        ),
    ] {
        let extra = match name {
            "figure" => "[[success]]\nfigure = \"tracking.rms\"\nat-most = 1.0\n".to_string(),
            _ => extra.to_string(),
        };
        let file = campaign(&dir, name, &extra);
        let out_dir = dir.join(format!("out-{name}"));
        let out = sweep(&[s(&file), "--out", s(&out_dir)]);
        assert_eq!(out.code, 2, "{name}: {}", out.stderr);
        assert!(out.stderr.contains(says), "{name}: {}", out.stderr);
        assert!(
            !out_dir.exists(),
            "{name}: nothing written before the refusal"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
