//! Isolation: a run's shared memory belongs to the user who started it. Another user can see
//! that the files exist but can neither create a node in the run, nor subscribe to or publish
//! on its services, nor open any of its files. The same probe run as the run's own user gets
//! in, so the probe itself works.

use e2e::{bin, run_id};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The unprivileged user and group the probe runs as.
const NOBODY: u32 = 65534;

fn probe(exe: &std::path::Path, id: &str, as_nobody: bool) -> (i32, serde_json::Value) {
    let mut cmd = Command::new(exe);
    cmd.args(["probe", "--run-id", id])
        .current_dir(exe.parent().expect("a directory"))
        .stdin(Stdio::null());
    if as_nobody {
        cmd.uid(NOBODY).gid(NOBODY);
    }
    let out = cmd.output().expect("the probe runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_else(|| {
        panic!(
            "no output; stderr: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (
        out.status.code().unwrap_or(-1),
        serde_json::from_str(line).expect("a JSON report"),
    )
}

#[test]
fn another_user_cannot_open_or_publish_into_a_run() {
    let _rt = e2e::realtime_lock();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        e2e::skip("running a process as another user needs root");
        return;
    }
    let id = run_id("isolation");
    let mut run = e2e::spawn_start(
        "paper-a.toml",
        &["--mode", "realtime", "--no-record", "--run-id", &id],
    );
    let t0 = Instant::now();
    while runtime::run_resources(&id).len() < 20 && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1500));

    // A copy of the launcher that the other user may execute.
    let dir = std::env::temp_dir().join(format!("fs-isolation-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a directory");
    let exe = dir.join("launcher");
    std::fs::copy(bin("launcher"), &exe).expect("copying the launcher");
    for p in [&dir, &exe] {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    }

    let (code, other) = probe(&exe, &id, true);
    assert_eq!(other["uid"], NOBODY, "{other}");
    assert!(
        other["files"].as_u64().unwrap_or(0) > 0,
        "the probe must see the run's files: {other}"
    );
    assert_eq!(
        other["files_opened"], 0,
        "another user opened a run file: {other}"
    );
    for k in ["node", "subscribe", "publish"] {
        assert!(
            other[k].as_str().is_some_and(|s| s.starts_with("refused")),
            "another user got {k}: {other}"
        );
    }
    assert_eq!(code, 0, "{other}");

    let (code, own) = probe(&exe, &id, false);
    assert_eq!(own["node"], "opened", "{own}");
    assert_eq!(own["subscribe"], "opened", "{own}");
    assert_eq!(code, 1, "{own}");

    e2e::terminate(&mut run);
    let _ = std::fs::remove_dir_all(&dir);
    e2e::assert_no_resources(&id);
}

/// Without switching users (so also when not root): every file of a running system belongs
/// to its user alone, mode 0600 or stricter, the node counter that iceoryx2 makes
/// world-writable included.
#[test]
fn a_runs_files_are_private_to_its_user() {
    let _rt = e2e::realtime_lock();
    let id = run_id("private-files");
    let mut run = e2e::spawn_start(
        "paper-a.toml",
        &["--mode", "realtime", "--no-record", "--run-id", &id],
    );
    e2e::wait_flying(&id, Duration::from_millis(1500));
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid has no preconditions.
    let uid = unsafe { libc::geteuid() };
    let files: Vec<(std::path::PathBuf, u32, u32)> = runtime::run_resources(&id)
        .into_iter()
        .filter_map(|f| {
            let m = std::fs::metadata(&f).ok()?;
            m.is_file().then(|| (f, m.mode() & 0o7777, m.uid()))
        })
        .collect();
    assert!(files.len() >= 20, "{} files", files.len());
    for (f, mode, owner) in &files {
        assert_eq!(mode & 0o077, 0, "{}: mode {mode:o}", f.display());
        assert_eq!(*owner, uid, "{}", f.display());
    }
    e2e::terminate(&mut run);
    e2e::assert_no_resources(&id);
}
