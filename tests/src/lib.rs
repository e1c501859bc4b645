//! Fixtures of the end-to-end tests: the built binaries, a child guard that kills on drop,
//! a watchdog against hangs, per-test run ids, and the check that a run left no shared
//! memory behind.
//!
//! The tests run the release binaries of the workspace (`cargo build --release` first; the
//! README's test command does both).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A shipped scenario file.
pub fn scenario(name: &str) -> PathBuf {
    workspace().join("scenarios").join(name)
}

/// A binary of the workspace, from the profile directory the test itself was built into.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: build the binaries first (cargo build --release --workspace)",
        path.display()
    );
    path
}

/// Where the tests' recordings go (not the workspace's `logs/`).
pub fn test_logs() -> PathBuf {
    std::env::temp_dir().join(format!("fs-test-logs-{}", std::process::id()))
}

/// A run id unique to this test and process.
pub fn run_id(test: &str) -> String {
    format!("t-{test}-{}", std::process::id())
}

/// Kills the child on drop, so a failing test leaves no process behind.
pub struct ChildGuard(pub Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// What a finished command gave.
#[derive(Debug)]
pub struct Output {
    /// Exit code (-1 when killed by a signal).
    pub code: i32,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

impl Output {
    /// The JSON object on the last line of stdout.
    pub fn json(&self) -> serde_json::Value {
        let line = self
            .stdout
            .lines()
            .last()
            .unwrap_or_else(|| panic!("no stdout; stderr:\n{}", self.stderr));
        serde_json::from_str(line).unwrap_or_else(|e| {
            panic!(
                "last line is not JSON ({e}): {line}\nstderr:\n{}",
                self.stderr
            )
        })
    }
}

/// Runs `launcher <args>` to its end; a watchdog kills it (and fails the test) after
/// `watchdog`. This bounds a hang, it does not measure speed.
pub fn launcher(args: &[&str], watchdog: Duration) -> Output {
    launcher_on(None, args, watchdog)
}

/// [`launcher`], its process (and so its children) allowed only on the cores `cpus`.
pub fn launcher_on(cpus: Option<&[usize]>, args: &[&str], watchdog: Duration) -> Output {
    let mut cmd = Command::new(bin("launcher"));
    if let Some(cpus) = cpus {
        // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes within it.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        for &c in cpus {
            unsafe { libc::CPU_SET(c, &mut set) };
        }
        // SAFETY: between fork and exec only sched_setaffinity, async-signal-safe.
        unsafe {
            use std::os::unix::process::CommandExt;
            cmd.pre_exec(move || {
                if libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    // A service a scenario plays in Python (`[external.<service>]`, "python3") runs in
    // FS_PYTHON's environment: its directory first on PATH, as an activated venv.
    if let Some(dir) = std::env::var_os("FS_PYTHON")
        .map(PathBuf::from)
        .and_then(|p| p.parent().map(Path::to_path_buf))
    {
        let path = std::env::var_os("PATH").unwrap_or_default();
        let mut dirs = vec![dir];
        dirs.extend(std::env::split_paths(&path));
        cmd.env("PATH", std::env::join_paths(dirs).expect("PATH"));
    }
    let child = cmd
        .args(args)
        .current_dir(workspace())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting the launcher");
    let mut guard = ChildGuard(child);
    let mut out = guard.0.stdout.take().expect("stdout");
    let mut err = guard.0.stderr.take().expect("stderr");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = guard.0.try_wait().expect("waiting for the launcher") {
            break s;
        }
        if t0.elapsed() > watchdog {
            // SIGTERM first so the launcher stops its children, then the guard kills.
            // SAFETY: kill(2) on our own unreaped child.
            unsafe { libc::kill(guard.0.id() as libc::pid_t, libc::SIGTERM) };
            std::thread::sleep(Duration::from_secs(5));
            drop(guard);
            panic!("launcher {args:?} hung: watchdog of {watchdog:?} fired");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Output {
        code: status.code().unwrap_or(-1),
        stdout: t_out.join().unwrap_or_default(),
        stderr: t_err.join().unwrap_or_default(),
    }
}

/// Asserts that nothing of run `run_id` is left in shared memory, then removes anything that
/// is (so one failure does not leak into the next run).
pub fn assert_no_resources(run_id: &str) {
    let left = runtime::run_resources(run_id);
    runtime::remove_run_resources(run_id);
    assert!(
        left.is_empty(),
        "run {run_id} left shared-memory resources: {left:?}"
    );
}

/// Runs `launcher start <scenario> --json --run-id <id> <extra>` to its end, checks that it
/// exited 0 and left no shared memory, and returns the JSON summary.
pub fn start_json(file: &str, id: &str, extra: &[&str], watchdog: Duration) -> serde_json::Value {
    let out = start_output(file, id, extra, watchdog);
    assert_eq!(
        out.code, 0,
        "launcher failed:\nstdout:\n{}\nstderr:\n{}",
        out.stdout, out.stderr
    );
    out.json()
}

/// A number of a JSON summary.
pub fn num(j: &serde_json::Value, key: &str) -> f64 {
    j[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {j}"))
}

/// The messages of one topic of a recording, as JSON whatever the recording's encoding (CDR
/// decoded into the wire type named by the channel), in log-time order.
pub fn recorded(bytes: &[u8], topic: &str) -> Vec<serde_json::Value> {
    let mut out: Vec<(u64, serde_json::Value)> = mcap::MessageStream::new(bytes)
        .expect("an MCAP file")
        .map(|m| m.expect("a message"))
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            let v = recorder::read::to_json(&m).unwrap_or_else(|e| panic!("{e}"));
            (m.log_time, v)
        })
        .collect();
    out.sort_by_key(|(t, _)| *t);
    out.into_iter().map(|(_, v)| v).collect()
}

/// The topics a `launcher diff --json` or `launcher replay --json` report compared, in order.
pub fn compared_topics(report: &serde_json::Value) -> Vec<&str> {
    report["topics"]
        .as_array()
        .expect("a report's topics")
        .iter()
        .filter_map(|t| t["topic"].as_str())
        .collect()
}

/// The comparison of `topic` in such a report.
pub fn compared_topic<'a>(
    report: &'a serde_json::Value,
    topic: &str,
) -> Option<&'a serde_json::Value> {
    report["topics"]
        .as_array()
        .expect("a report's topics")
        .iter()
        .find(|t| t["topic"] == topic)
}

/// The main recording of run `id` (in the tests' log directory), read whole.
pub fn recording(id: &str) -> Vec<u8> {
    let f = test_logs().join(format!("{id}.mcap"));
    std::fs::read(&f).unwrap_or_else(|e| panic!("the recording {}: {e}", f.display()))
}

/// The simulated time of a decoded message's header (ns).
pub fn sim_ns(m: &serde_json::Value) -> u64 {
    m["header"]["sim_time_ns"]
        .as_u64()
        .unwrap_or_else(|| panic!("no header in {m}"))
}

/// A numeric array field of a decoded message.
pub fn floats(v: &serde_json::Value, key: &str) -> Vec<f64> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} is not an array in {v}"))
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// The run's `truth_digest`: present, and 16 hex digits (so two runs compared by it cannot
/// agree by both lacking it).
pub fn digest(j: &serde_json::Value) -> String {
    let d = j["truth_digest"]
        .as_str()
        .unwrap_or_else(|| panic!("truth_digest missing in {j}"));
    assert!(
        d.len() == 16 && d.chars().all(|c| c.is_ascii_hexdigit()),
        "truth_digest {d:?} is not 16 hex digits"
    );
    d.to_string()
}

/// A whole number of a JSON summary.
pub fn count(j: &serde_json::Value, key: &str) -> u64 {
    j[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} missing or not a count in {j}"))
}

/// Holds the machine-wide lock of the realtime end-to-end tests (and of anything that must
/// not run beside one): realtime runs are judged on a simulated time that follows the wall
/// clock, and two at once on two cores starve each other, as does a lockstep flight beside
/// one. A file lock, so it holds across the test binaries too (`cargo nextest` runs them in
/// parallel): a realtime run takes it alone ([`realtime_lock`]), lockstep flights take it
/// shared (every [`start_output`] and [`flight`] that is not realtime), so they may fly
/// beside each other but never beside a realtime run. Released on drop.
pub struct RealtimeLock(#[allow(dead_code)] std::fs::File);

thread_local! {
    /// How many of the run locks this thread holds: a test holding the realtime lock flies
    /// its runs under it (a second flock of the same file would wait for itself).
    static HELD: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}

impl Drop for RealtimeLock {
    fn drop(&mut self) {
        HELD.with(|h| h.set(h.get() - 1));
    }
}

fn run_lock(exclusive: bool) -> RealtimeLock {
    use std::os::fd::AsRawFd;
    let path = std::env::temp_dir().join("flightstack-e2e-realtime.lock");
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let how = if exclusive {
        libc::LOCK_EX
    } else {
        libc::LOCK_SH
    };
    // SAFETY: flock(2) on a descriptor this function owns.
    let rc = unsafe { libc::flock(f.as_raw_fd(), how) };
    assert_eq!(rc, 0, "flock {}", path.display());
    HELD.with(|h| h.set(h.get() + 1));
    RealtimeLock(f)
}

/// Takes [`RealtimeLock`] alone, waiting for it.
pub fn realtime_lock() -> RealtimeLock {
    assert_eq!(
        HELD.with(std::cell::Cell::get),
        0,
        "the realtime lock is taken before any run of the test"
    );
    run_lock(true)
}

/// Marks the calling thread, one that a test holding the realtime lock has spawned, as under
/// that lock while the mark lives: a run it starts takes no lock of its own (which would
/// wait for the test's).
pub struct UnderLock(());

impl UnderLock {
    /// The mark; `_lock` is the test's, borrowed as proof that it is held.
    pub fn of(_lock: &RealtimeLock) -> impl FnOnce() -> UnderLock + Send + 'static {
        || {
            HELD.with(|h| h.set(h.get() + 1));
            UnderLock(())
        }
    }
}

impl Drop for UnderLock {
    fn drop(&mut self) {
        HELD.with(|h| h.set(h.get() - 1));
    }
}

/// The shared side of [`RealtimeLock`], for a lockstep run a test starts itself with
/// [`launcher`] (a re-flight `--from` a recording), so it never flies beside a realtime run
/// (its chain under SCHED_FIFO on the last core would freeze that run's: the commander
/// tests' re-flights once stalled the next test's realtime plant for 1.3-2.4 s); none when
/// this thread holds a lock already.
pub fn lockstep_lock() -> Option<RealtimeLock> {
    (HELD.with(std::cell::Cell::get) == 0).then(|| run_lock(false))
}

/// The lock a run of `file` with `extra` flies under: none when this thread holds one
/// already, alone for a realtime run, shared for a lockstep one.
fn lock_for(file: &Path, extra: &[&str]) -> Option<RealtimeLock> {
    if HELD.with(std::cell::Cell::get) > 0 {
        return None;
    }
    let text = std::fs::read_to_string(file).unwrap_or_default();
    let realtime = match extra.windows(2).find(|w| w[0] == "--mode") {
        Some(w) => w[1] == "realtime",
        None => text.contains("mode = \"realtime\""),
    };
    Some(run_lock(realtime))
}

/// A scenario derived from a shipped one: `edit` gets its text and returns the new text,
/// written to the tests' log directory as `<name>.toml` (its `extends`, relative to the
/// shipped file, made absolute). Returns its absolute path.
pub fn variant(base: &str, name: &str, edit: impl FnOnce(String) -> String) -> String {
    let path = scenario(base);
    let mut text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{base}: {e}"));
    if let Some(start) = text.find("extends = \"") {
        let from = start + "extends = \"".len();
        let len = text[from..].find('"').expect("a closing quote");
        let dir = path.parent().expect("a directory");
        let absolute = dir.join(&text[from..from + len]);
        text.replace_range(from..from + len, absolute.to_str().expect("utf-8 path"));
    }
    let dir = test_logs();
    std::fs::create_dir_all(&dir).expect("the tests' log directory");
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, edit(text)).expect("writing the variant");
    file.to_str().expect("utf-8 path").to_string()
}

/// Replaces `from` by `to` in a scenario's text, which must contain it.
pub fn replace(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from:?} not in the scenario");
    text.replacen(from, to, 1)
}

/// Runs `launcher start <file> --json --run-id <id> --output-dir <test logs> <extra>` to its
/// end, checks that it left no shared memory, and returns its output (whatever its exit).
pub fn start_output(file: &str, id: &str, extra: &[&str], watchdog: Duration) -> Output {
    let path_buf = scenario(file);
    let path = path_buf.to_str().expect("utf-8 path");
    let logs = test_logs();
    let logs = logs.to_str().expect("utf-8 path");
    let mut args = vec![
        "start",
        path,
        "--json",
        "--run-id",
        id,
        "--output-dir",
        logs,
    ];
    args.extend_from_slice(extra);
    let _lock = lock_for(&path_buf, extra);
    let out = launcher(&args, watchdog);
    assert_no_resources(id);
    out
}

/// The pid of `<service>` of run `id`, found by its command line in /proc.
pub fn service_pid(id: &str, service: &str) -> Option<i32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let exe = args
            .first()
            .map(|a| a.rsplit('/').next().unwrap_or("").to_string());
        if exe.as_deref() == Some(service) && args.iter().any(|a| a == id) {
            return Some(pid);
        }
    }
    None
}

/// Waits until run `id` exists (its shared-memory files) and its plant has ticked for
/// `flown` more of wall time; panics after 30 s without the run.
pub fn wait_flying(id: &str, flown: Duration) {
    let t0 = Instant::now();
    while runtime::run_resources(id).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "run {id} never appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(flown);
}

/// The `truth_digest` of every shipped lockstep scenario (`scenarios/<name>.toml`, or
/// `scenarios/faults/<name>.toml`), pinned from a run of this tree; `tests/tests/digests.rs`
/// flies each and compares. `timing` flies paper-a-sensors (its `[realtime]` settings are
/// for realtime runs); `kill-recorder` and `restart-controller` fly the clean mission
/// flight (a recorder changes nothing, a restart at a breakpoint takes no simulated time).
/// `restart-mixer` is not here: its kill lands mid-tick, as a real crash would, so it is not
/// reproducible.
pub const DIGESTS: &[(&str, &str)] = &[
    ("guidance-3d-yaw", "c6d49ff5e0fc74c5"),
    ("guidance-far", "4b383fc9bbed8650"),
    ("guidance-tilted", "ccabde7bf7001332"),
    ("guidance-waypoints", "c2c1c3392f760f90"),
    ("guidance-long", "6d5173d850e5b1fa"),
    ("guidance-moving-start", "2ec834c507d7a830"),
    ("paper-a-deadline", "9e2c4bc5e38a8c59"),
    ("paper-a-mocap-dropout", "33aaebf539cfa5fd"),
    ("paper-a-sensors", "05f64158188249be"),
    ("paper-a", "6d62a94c849ac07f"),
    ("paper-b-limited", "57f61502478f3d93"),
    ("paper-b", "f143bfa7d80fbb59"),
    // Played by a Python controller (python/examples/pd_controller.py): the Rust
    // controller's flights, to the bit.
    ("paper-b-python", "f143bfa7d80fbb59"),
    ("paper-a-python", "6d62a94c849ac07f"),
    // Its estimator played in Python (python/examples/complementary.py): within 1e-12 m of
    // quad-plus-hover-complementary's flight, not to the bit (libm against nalgebra's
    // rotations).
    ("quad-plus-complementary-python", "bcafae59f420d237"),
    ("bench-lockstep", "398e7a5ff955ab74"),
    ("timing", "05f64158188249be"),
    ("corrupt-state", "df9efde8f614baa8"),
    ("corrupt-wrench", "55ab51e6202b97d3"),
    ("force-torque", "aa712f1f389e521a"),
    ("freeze-mocap", "7e9879fe5a49c95e"),
    ("kill-controller-descend", "3a83793ed27320d0"),
    ("kill-controller", "e87a9b0b290d86e4"),
    ("kill-controller-fall", "f9731bf0ad3c480a"),
    ("kill-estimator", "29ee89452c016051"),
    ("kill-guidance", "864ba420409cf1c7"),
    ("kill-recorder", "8190c926859bbd3f"),
    ("restart-controller", "8190c926859bbd3f"),
    ("restart-ctrl-guided", "f9cefb2a6dd3d7c3"),
    ("restart-estimator", "eff74d881e13a071"),
    ("restart-guidance", "416a1756d4a5ebe1"),
    ("rotor-lost", "be621de78e3fe097"),
    ("rotor-stuck", "6f3d9f9ac33b6974"),
    ("wind-gust", "7903fee85bc00f16"),
    ("quadx-hover", "54df7a88c9dd7f2c"),
    ("quadx-circle", "d3f7c0e7bdbc6dd9"),
    ("quadx-circle-nocomp", "60067b4592fefda0"),
    ("quadx-lemniscate", "2abbe01d4a01da09"),
    ("quadx-lemniscate-nocomp", "312da32b74c9fe9c"),
    ("quadx-lemniscate-pred", "4e3953513ac40896"),
    ("quadx-saturation", "bb10c2b2365c481f"),
    ("quadx-saturation-clip", "2831fbca3ddf4b8d"),
    ("quadx-battery", "6948df1225251694"),
    ("quadx-battery-nocomp", "5364e43f32910276"),
    ("quadx-sensors", "8cc24ccc829bb199"),
    ("quadx-circle-identified", "131877a3cfd5b321"),
    ("quadx-loadcell", "b8205f9721076f92"),
    ("quadx-loadcell-voltages", "6d417a1cb68002b6"),
    ("quadx-hover-discharge", "5588e76af294154f"),
    ("quad-plus-throttle-map", "3d0f13877c36c7ab"),
    ("quad-plus-roll-step", "59d9717d1b56d397"),
    ("quad-plus-pitch-step", "7071a28987893a50"),
    ("quad-plus-yaw-step", "0388962c3047c158"),
    ("quad-plus-combined", "15fc150a9731ebd2"),
    ("quad-plus-hover-calibrated", "d5faa25b66665dee"),
    ("quad-plus-sensors-stop", "2ba2a241a7c30d0e"),
    ("quadx-takeoff", "4f39bf91e62b7b3d"),
    ("quad-plus-roll-step-perturbed", "87b01c3d5db9a434"),
    ("quad-plus-hover-complementary", "a30bda4343afbc75"),
    ("quad-plus-link-loss", "1d1b8c1b03bb2290"),
    ("quad-plus-identify", "45a22240aaf5d497"),
    ("quad-plus-manual", "e5295c6861034d21"),
    ("quad-plus-accel-complementary", "f0a83e80679c561c"),
];

/// The pinned digest of a shipped lockstep scenario ([`DIGESTS`]).
pub fn pinned_digest(name: &str) -> &'static str {
    DIGESTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, d)| *d)
        .unwrap_or_else(|| panic!("no pinned digest for {name}"))
}

/// Starts `launcher start <scenario> <args>` in the background, its output discarded (a run
/// the test watches from outside, then stops with [`terminate`]).
pub fn spawn_start(file: &str, args: &[&str]) -> ChildGuard {
    ChildGuard(
        Command::new(bin("launcher"))
            .arg("start")
            .arg(scenario(file))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("launcher starts"),
    )
}

/// SIGTERM to a launcher started by the test, and waits (20 s at most) for it to stop.
pub fn terminate(run: &mut ChildGuard) {
    // SAFETY: kill(2) on our own child, not reaped yet.
    unsafe { libc::kill(run.0.id() as libc::pid_t, libc::SIGTERM) };
    let t0 = Instant::now();
    while run.0.try_wait().expect("wait").is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the launcher did not stop on SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A Python that imports `modules`: `FS_PYTHON` (`.ci/run` makes a venv with
/// `tests/python/requirements.txt`), or the `python3` on the path if it has them. `None` when
/// neither does; a CI run (`CI` set) fails instead, naming what is missing.
pub fn python_with(modules: &[&str]) -> Option<String> {
    let candidates = std::env::var("FS_PYTHON")
        .into_iter()
        .chain(["python3".to_string()]);
    let import = format!("import {}", modules.join(", "));
    for p in candidates {
        let ok = Command::new(&p)
            .args(["-c", &import])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(p);
        }
    }
    skip(&format!("no Python with {modules:?} (set FS_PYTHON)"));
    None
}

/// Says that a test skips what this machine cannot do (`why`); under CI (`CI` set), which
/// runs as root with every tool installed, a skip is a failure instead: nothing the suite
/// checks may go unchecked there.
pub fn skip(why: &str) {
    assert!(
        std::env::var_os("CI").is_none(),
        "CI skips nothing, and this test would: {why}"
    );
    eprintln!("skipped: {why}");
}

/// A TCP port of the loopback that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// Flattens nested arrays (ROS 2 has no arrays of arrays: the definition flattens them).
pub fn ros2_flat(v: &serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => {
            serde_json::Value::Object(m.iter().map(|(k, v)| (k.clone(), ros2_flat(v))).collect())
        }
        serde_json::Value::Array(a) if a.iter().any(serde_json::Value::is_array) => {
            serde_json::Value::Array(
                a.iter()
                    .flat_map(|x| match ros2_flat(x) {
                        serde_json::Value::Array(inner) => inner,
                        other => vec![other],
                    })
                    .collect(),
            )
        }
        other => other.clone(),
    }
}

/// Starts `launcher start paper-a.toml --mode realtime` as run `id`, recorded into the tests'
/// log directory, in the background: a live system for a test to join from outside.
pub fn spawn_realtime_paper_a(id: &str) -> ChildGuard {
    let logs = test_logs();
    spawn_start(
        "paper-a.toml",
        &[
            "--run-id",
            id,
            "--mode",
            "realtime",
            "--output-dir",
            logs.to_str().expect("a UTF-8 path"),
        ],
    )
}

/// Waits for `child` to exit, at most `watchdog`.
pub fn wait_child(
    child: &mut ChildGuard,
    watchdog: Duration,
    what: &str,
) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.0.try_wait().expect("wait") {
            return st;
        }
        assert!(
            t0.elapsed() < watchdog,
            "{what} did not end within {watchdog:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The binaries a run starts: what a flight's result depends on besides its scenario.
const STACK: [&str; 8] = [
    "launcher",
    "plant",
    "estimator",
    "controller",
    "mixer",
    "guidance",
    "recorder",
    "bridge",
];

/// The test session this process belongs to: its parent (the `cargo test` or `cargo
/// nextest` that runs every test binary of one invocation) by pid and start time, so two
/// invocations never share flights, even when a pid is reused.
fn session() -> String {
    // SAFETY: getppid(2) has no preconditions.
    let ppid = unsafe { libc::getppid() };
    format!("{ppid}-{}", start_time(ppid).unwrap_or(0))
}

/// A process's start time in clock ticks since boot (field 22 of /proc/<pid>/stat).
fn start_time(pid: i32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after it.
    let rest = &stat[stat.rfind(')')? + 2..];
    rest.split(' ').nth(19)?.parse().ok()
}

/// Where the flights of this test session are kept; the directories of sessions whose
/// parent is gone are removed on the way.
fn flights_dir() -> PathBuf {
    let root = std::env::temp_dir().join("fs-e2e-flights");
    let me = session();
    if let Ok(entries) = std::fs::read_dir(&root) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let alive = name.split_once('-').is_some_and(|(pid, t)| {
                pid.parse::<i32>()
                    .ok()
                    .and_then(start_time)
                    .is_some_and(|st| st.to_string() == t)
            });
            if name != me && !alive {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    root.join(me)
}

/// FNV-1a, 64 bits: a key that is the same in every test binary (std's hasher promises no
/// stable output).
fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What a flight of `file` with `extra` depends on: the scenario's text and every shipped
/// scenario's (it may extend them), the arguments, and the binaries (by size and time).
fn flight_key(file: &Path, extra: &[&str]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325;
    let text = std::fs::read(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    h = fnv1a(&text, h);
    for a in extra {
        h = fnv1a(a.as_bytes(), fnv1a(&[0], h));
    }
    let mut shipped = Vec::new();
    for dir in ["scenarios", "scenarios/faults"] {
        for e in std::fs::read_dir(workspace().join(dir))
            .expect(dir)
            .flatten()
        {
            if e.path().extension().is_some_and(|x| x == "toml") {
                shipped.push(e.path());
            }
        }
    }
    shipped.sort();
    for p in shipped {
        h = fnv1a(&std::fs::read(&p).unwrap_or_default(), h);
    }
    for b in STACK {
        let m = std::fs::metadata(bin(b)).expect("a binary");
        let t = m
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos());
        h = fnv1a(&t.to_le_bytes(), fnv1a(&m.len().to_le_bytes(), h));
    }
    h
}

/// One flight of a scenario, flown once per test session whoever asks first: every test of
/// any binary that asks for the same scenario (same text, same arguments, same binaries)
/// gets the same result instead of flying it again. For the figures of a deterministic
/// flight (lockstep) only: a test that must see its own run (a realtime one, one it
/// disturbs from outside) starts it itself.
pub struct Flight {
    /// The launcher's exit code, stdout and stderr.
    pub out: Output,
    /// The run's id.
    pub id: String,
    /// Its recording, where it was recorded.
    pub recording: Option<PathBuf>,
}

impl Flight {
    /// The JSON summary, which the flight must have ended with exit 0.
    pub fn json(&self) -> serde_json::Value {
        assert_eq!(
            self.out.code, 0,
            "launcher failed:\nstdout:\n{}\nstderr:\n{}",
            self.out.stdout, self.out.stderr
        );
        self.out.json()
    }

    /// The recording's path.
    pub fn mcap_path(&self) -> PathBuf {
        self.recording.clone().expect("the flight was recorded")
    }

    /// The recording, read whole.
    pub fn mcap(&self) -> Vec<u8> {
        let f = self.recording.as_ref().expect("the flight was recorded");
        std::fs::read(f).unwrap_or_else(|e| panic!("the recording {}: {e}", f.display()))
    }
}

/// [`Flight`] of `file` (shipped, or a [`variant`]'s absolute path) with `extra` arguments
/// after `launcher start <file> --json --run-id <id> --output-dir <dir>`, whatever its exit.
/// The first caller flies it (holding a lock on it, so the others wait) and checks that it
/// left no shared memory.
pub fn flight(file: &str, extra: &[&str]) -> Flight {
    use std::os::fd::AsRawFd;
    let path = scenario(file);
    let key = flight_key(&path, extra);
    let dir = flights_dir().join(format!("{key:016x}"));
    let done = dir.join("flight.json");
    if let Some(f) = stored_flight(&done) {
        return f;
    }
    // The run lock before the flight's own: a test that holds the realtime lock and asks for
    // a flight another test is flying waits for nothing that waits for it.
    let run_lock = lock_for(&path, extra);
    std::fs::create_dir_all(&dir).expect("the flights' directory");
    let lock = std::fs::File::create(dir.join("lock")).expect("a lock file");
    // SAFETY: flock(2) on a descriptor this function owns; released when `lock` drops.
    let rc = unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) };
    assert_eq!(rc, 0, "flock {}", dir.display());
    if let Some(f) = stored_flight(&done) {
        return f;
    }
    // At most 40 characters, unique to the flight and the session.
    let id = format!("f-{key:016x}-{}", std::process::id() % 100_000);
    let p = path.to_str().expect("utf-8 path");
    let d = dir.to_str().expect("utf-8 path");
    let mut args = vec!["start", p, "--json", "--run-id", &id, "--output-dir", d];
    args.extend_from_slice(extra);
    let out = launcher(&args, Duration::from_secs(300));
    drop(run_lock);
    assert_no_resources(&id);
    let rec = dir.join(format!("{id}.mcap"));
    let recording = rec.exists().then_some(rec);
    let stored = serde_json::json!({
        "code": out.code,
        "stdout": out.stdout,
        "stderr": out.stderr,
        "id": id,
        "recording": recording.as_ref().map(|r| r.to_string_lossy().into_owned()),
    });
    // Whole or not at all: a reader that finds the file finds all of it.
    let part = dir.join("flight.json.part");
    std::fs::write(&part, stored.to_string()).expect("storing the flight");
    std::fs::rename(&part, &done).expect("storing the flight");
    Flight { out, id, recording }
}

fn stored_flight(done: &Path) -> Option<Flight> {
    let text = std::fs::read_to_string(done).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).expect("a stored flight");
    let s = |k: &str| v[k].as_str().unwrap_or_default().to_string();
    Some(Flight {
        out: Output {
            code: v["code"].as_i64().unwrap_or(-1) as i32,
            stdout: s("stdout"),
            stderr: s("stderr"),
        },
        id: s("id"),
        recording: v["recording"].as_str().map(PathBuf::from),
    })
}

/// The summary of [`flight`] `file` flown with `extra`, which must have exited 0.
pub fn flown(file: &str, extra: &[&str]) -> serde_json::Value {
    flight(file, extra).json()
}

/// A UDP port of the loopback that was free a moment ago.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port()
}

/// What a ground-station flight gave: the station's JSON answer, the run's summary and its
/// recording.
pub struct StationFlight {
    /// The station's one line of JSON.
    pub answer: serde_json::Value,
    /// The run's summary.
    pub summary: serde_json::Value,
    /// The run's recording.
    pub mcap: Vec<u8>,
}

/// Flies `scenario` in realtime with the ground station `tests/python/<script>` (run with a
/// Python that has `package`, given its UDP port then `script_args`), the run started with
/// `--mavlink` at that port once the station prints `listening` on its stderr, `start_args`
/// after it. `None` (skipped) without such a Python. A station that fails panics with its
/// last words.
pub fn fly_station(
    script: &str,
    package: &str,
    script_args: &[&str],
    scenario: &str,
    id: &str,
    start_args: &[&str],
    watchdog: Duration,
) -> Option<StationFlight> {
    use std::io::BufRead;
    let py = python_with(&[package])?;
    // The realtime lock before the station starts: it waits for the vehicle's heartbeat
    // only so long, and a run queued behind another's would keep it waiting.
    let _lock = realtime_lock();
    let port = free_udp_port();
    let mut gcs = ChildGuard(
        Command::new(&py)
            .arg(workspace().join("tests/python").join(script))
            .arg(port.to_string())
            .args(script_args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python runs"),
    );
    // Its stderr drained to the end (MAVSDK logs there), the run started once it listens.
    let stderr = gcs.0.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    let said = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let lines = said.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            if line.trim() == "listening" {
                let _ = tx.send(());
            }
            lines.lock().expect("lines").push(line);
        }
    });
    rx.recv_timeout(Duration::from_secs(60))
        .expect("the ground station listens");
    let stdout = gcs.0.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::BufReader::new(stdout)
            .read_line(&mut s)
            .expect("its answer");
        s
    });
    let mavlink = format!("127.0.0.1:{port}");
    let mut args = vec!["--mavlink", &mavlink];
    args.extend_from_slice(start_args);
    let summary = start_json(scenario, id, &args, watchdog);
    let st = wait_child(&mut gcs, Duration::from_secs(60), "the ground station");
    let answer = reader.join().expect("read");
    if !st.success() {
        // Its last words (a Python traceback, a timeout) name what went wrong.
        std::thread::sleep(Duration::from_millis(200));
        let said = said.lock().expect("lines");
        let tail = said[said.len().saturating_sub(15)..].join("\n");
        panic!("the ground station failed: {st}: {answer}\n{tail}");
    }
    Some(StationFlight {
        answer: serde_json::from_str(&answer).expect("its JSON"),
        summary,
        mcap: recording(id),
    })
}

/// A copy of recording `src` at `dst`, each message as `edit` returns it (`None`: left out),
/// its scenario and metadata kept.
pub fn rewrite<'a>(
    src: &'a [u8],
    dst: &std::path::Path,
    edit: impl Fn(mcap::Message<'a>) -> Option<mcap::Message<'a>>,
) {
    if let Some(dir) = dst.parent() {
        std::fs::create_dir_all(dir).expect("the copy's directory");
    }
    let file = std::fs::File::create(dst).expect("create");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).expect("writer");
    let summary = mcap::Summary::read(src).expect("summary").expect("present");
    for idx in &summary.attachment_indexes {
        w.attach(&mcap::read::attachment(src, idx).expect("attachment"))
            .expect("attach");
    }
    for idx in &summary.metadata_indexes {
        w.write_metadata(&mcap::read::metadata(src, idx).expect("metadata"))
            .expect("metadata");
    }
    for m in mcap::MessageStream::new(src).expect("messages") {
        if let Some(m) = edit(m.expect("a message")) {
            w.write(&m).expect("write");
        }
    }
    w.finish().expect("finish");
}

/// A copy of recording `src` without the messages of `topic` (its scenario and metadata
/// kept), at `dst`.
pub fn without_topic(src: &[u8], topic: &str, dst: &std::path::Path) {
    rewrite(src, dst, |m| (m.channel.topic != topic).then_some(m));
}
