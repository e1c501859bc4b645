//! A run's namespace from outside: its iceoryx2 config, its shared-memory files (listed,
//! restricted, removed), whether its processes are alive, and its end as an observer sees it.

use crate::Ipc;
use crate::error::{Context, Result};
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::time::Duration;

/// The iceoryx2 config of a run: the default one with the run's file prefix, under the
/// stack's root path ([`ipc_types::IOX_ROOT`]).
pub fn run_config(run_id: &str) -> Result<Config> {
    let mut config = Config::default();
    let prefix = ipc_types::config_prefix(run_id);
    config.global.prefix =
        FileName::new(prefix.as_bytes()).with_context(|| format!("config prefix '{prefix}'"))?;
    config
        .global
        .set_root_path(&Path::new(ipc_types::IOX_ROOT.as_bytes()).context("root path")?);
    Ok(config)
}

/// Removes every shared-memory and iceoryx2 file of a run (`/dev/shm/<prefix>*` and the
/// run's files under the root path, which is under `/dev/shm`). Returns how many were removed. Call it only when
/// no process of the run is alive.
pub fn remove_run_resources(run_id: &str) -> usize {
    let prefix = ipc_types::config_prefix(run_id);
    remove_prefixed(std::path::Path::new("/dev/shm"), &prefix)
}

fn remove_prefixed(dir: &std::path::Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut n = 0;
    for e in entries.flatten() {
        let path = e.path();
        let name = e.file_name();
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if name.to_string_lossy().starts_with(prefix) {
            let ok = if is_dir {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            if ok.is_ok() {
                n += 1;
            }
        } else if is_dir {
            n += remove_prefixed(&path, prefix);
        }
    }
    n
}

/// Whether run `run_id` is dead: every node it has is dead (its process is gone without
/// cleaning up), or it has no node left and its files are all older than 5 s (what a killed
/// launcher leaves once its children have stopped). A run with a live, inaccessible or
/// half-made node is not, nor a fresh one without nodes (it may be starting).
pub fn run_is_dead(run_id: &str) -> bool {
    let Ok(config) = run_config(run_id) else {
        return false;
    };
    let (mut dead, mut other) = (0, 0);
    let _ = Node::<Ipc>::list(&config, |state| {
        match state {
            NodeState::Dead(_) => dead += 1,
            _ => other += 1,
        }
        CallbackProgression::Continue
    });
    if other > 0 {
        return false;
    }
    if dead > 0 {
        return true;
    }
    let files = run_resources(run_id);
    !files.is_empty()
        && files.iter().all(|f| {
            std::fs::metadata(f)
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > Duration::from_secs(5))
        })
}

/// Removes what dead runs left behind (their launcher was killed): every run found in shared
/// memory other than `except` whose nodes are all dead. Returns (run id, files removed).
pub fn clean_dead_runs(except: &str) -> Vec<(String, usize)> {
    runs_present()
        .into_iter()
        .filter(|id| id != except && run_is_dead(id))
        .map(|id| {
            let n = remove_run_resources(&id);
            (id, n)
        })
        .collect()
}

/// Nodes of run `run_id` whose process is alive (another launcher's or an attached
/// recorder's, once this process's own are dropped).
pub fn nodes_alive(run_id: &str) -> usize {
    let Ok(config) = run_config(run_id) else {
        return 0;
    };
    let mut n = 0;
    let _ = Node::<Ipc>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

/// The runs that have iceoryx2 resources on this machine, by id, sorted.
pub fn runs_present() -> Vec<String> {
    let mut ids = std::collections::BTreeSet::new();
    let services = format!("{}services", ipc_types::IOX_ROOT);
    for dir in ["/dev/shm", services.as_str()] {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                if let Some(id) = ipc_types::run_id_of_file(&e.file_name().to_string_lossy()) {
                    ids.insert(id.to_string());
                }
            }
        }
    }
    ids.into_iter().collect()
}

/// Takes group and world access away from the run's shared-memory files. iceoryx2 makes
/// one file of a domain world-writable on purpose (the node counter, so any user may add
/// nodes to a shared domain); a run's domain is its own and belongs to its user alone.
/// Returns how many files were changed.
pub fn restrict_run_files(run_id: &str) -> usize {
    use std::os::unix::fs::PermissionsExt;
    let mut n = 0;
    for f in run_resources(run_id) {
        if let Ok(m) = std::fs::metadata(&f)
            && m.is_file()
            && m.permissions().mode() & 0o077 != 0
        {
            let mode = m.permissions().mode() & 0o700;
            if std::fs::set_permissions(&f, std::fs::Permissions::from_mode(mode)).is_ok() {
                n += 1;
            }
        }
    }
    n
}

/// Lists the run's leftover files (for tests and stale-run checks).
pub fn run_resources(run_id: &str) -> Vec<std::path::PathBuf> {
    let prefix = ipc_types::config_prefix(run_id);
    let mut out = Vec::new();
    list_prefixed(std::path::Path::new("/dev/shm"), &prefix, &mut out);
    out
}

fn list_prefixed(dir: &std::path::Path, prefix: &str, out: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(prefix) {
            out.push(e.path());
        } else if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            list_prefixed(&e.path(), prefix, out);
        }
    }
}

/// The end of a run seen from outside it: its plant's `plant/truth` publisher was seen, then
/// has been gone for half a second (an attached recorder, a bridge).
#[derive(Debug, Default)]
pub struct RunEnd {
    seen: bool,
    gone_since: Option<std::time::Instant>,
}

impl RunEnd {
    /// Whether the run has ended, given whether its plant publishes now.
    pub fn ended(&mut self, plant_alive: bool) -> bool {
        self.seen |= plant_alive;
        if self.seen && !plant_alive {
            self.gone_since
                .get_or_insert_with(std::time::Instant::now)
                .elapsed()
                > Duration::from_millis(500)
        } else {
            self.gone_since = None;
            false
        }
    }
}
