//! Where a campaign's files go, and how each is written.

use crate::Failure;
use std::path::{Path, PathBuf};

/// Where run `k`'s summary goes: `<out>/runs/<k, six digits>.json`.
pub fn summary_path(out: &Path, k: u64) -> PathBuf {
    out.join("runs").join(format!("{k:06}.json"))
}

/// Writes `text` to `path` whole or not at all (a temporary file renamed): a campaign
/// killed mid-write leaves no half summary for a resume to trust.
pub fn write_whole(path: &Path, text: &str) -> Result<(), Failure> {
    // This process's own: jobs of a scheduler may write one file at once.
    let tmp = path.with_extension(format!("{}.tmp", std::process::id()));
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| Failure::failed(format!("{}: {e}", path.display())))
}
