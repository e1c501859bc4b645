//! Reading a scenario file into one TOML table, `extends` resolved.
//!
//! `extends = "paper-a.toml"` (a path relative to the file) starts from another scenario:
//! the file's tables are merged into that one's key by key, recursively, so a variant states
//! only what differs. A key's value replaces the base's, a table merges with the base's, and
//! an array (`[[mission]]`, `[[faults]]`, ...) replaces the base's whole. Chains are
//! followed; a cycle, or more than [`MAX_DEPTH`] files, is refused.

use crate::ScenarioError;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// The longest `extends` chain.
pub const MAX_DEPTH: usize = 8;

fn parse_error(file: &Path, key: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Parse {
        file: file.into(),
        key: key.into(),
        reason: reason.into(),
    }
}

/// The table of `text` (read from `path`), with its `extends` chain merged in.
pub fn resolve(path: &Path, text: &str) -> Result<Table, ScenarioError> {
    resolve_chain(path, text, &mut Vec::new())
}

/// Reads `path` and resolves it.
pub fn read(path: &Path) -> Result<Table, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        file: path.into(),
        source,
    })?;
    resolve(path, &text)
}

/// The directory of the file at `path`, absolute.
fn dir_of(path: &Path) -> PathBuf {
    let parent = path.parent().unwrap_or(Path::new("."));
    std::path::absolute(parent).unwrap_or_else(|_| parent.into())
}

/// `[mavlink] signing-key-file`: a relative path is relative to the file that says it, made
/// absolute here as a command's arguments are.
fn anchor_key_file(path: &Path, table: &mut Table) {
    let Some(Value::Table(m)) = table.get_mut("mavlink") else {
        return;
    };
    if let Some(Value::String(f)) = m.get_mut("signing-key-file")
        && Path::new(&*f).is_relative()
    {
        *f = dir_of(path).join(&*f).to_string_lossy().into_owned();
    }
}

/// `[external.<service>] command`: an argument that starts with `./` or `../` is a path
/// relative to the file that says it, as `extends` is; it is made absolute here, so the
/// command means the same from every directory and in every copy of the resolved text.
fn anchor_commands(path: &Path, table: &mut Table) {
    let Some(Value::Table(external)) = table.get_mut("external") else {
        return;
    };
    let dir = dir_of(path);
    for (_, service) in external.iter_mut() {
        let Some(Value::Array(command)) = service.get_mut("command") else {
            continue;
        };
        for arg in command.iter_mut() {
            if let Value::String(a) = arg
                && (a.starts_with("./") || a.starts_with("../"))
            {
                *a = dir.join(&*a).to_string_lossy().into_owned();
            }
        }
    }
}

fn resolve_chain(path: &Path, text: &str, seen: &mut Vec<PathBuf>) -> Result<Table, ScenarioError> {
    let mut table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| parse_error(path, "(file)", e.message().trim()))?;
    anchor_commands(path, &mut table);
    anchor_key_file(path, &mut table);
    let Some(base) = table.remove("extends") else {
        return Ok(table);
    };
    let Value::String(base) = base else {
        return Err(parse_error(
            path,
            "extends",
            format!("must be a file name (a string), got {}", base.type_str()),
        ));
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(&base);
    let canonical = base_path.canonicalize().map_err(|e| {
        parse_error(
            path,
            "extends",
            format!("cannot read {}: {e}", base_path.display()),
        )
    })?;
    if seen.contains(&canonical) || seen.len() >= MAX_DEPTH {
        return Err(parse_error(
            path,
            "extends",
            format!(
                "{} extends itself, or the chain is longer than {MAX_DEPTH} files",
                base_path.display()
            ),
        ));
    }
    seen.push(canonical);
    let base_text = std::fs::read_to_string(&base_path).map_err(|e| {
        parse_error(
            path,
            "extends",
            format!("cannot read {}: {e}", base_path.display()),
        )
    })?;
    let mut merged = resolve_chain(&base_path, &base_text, seen)?;
    merge(&mut merged, table);
    Ok(merged)
}

/// Merges `over` into `base`: tables key by key, anything else replaced.
pub fn merge(base: &mut Table, over: Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        text.parse().expect("toml")
    }

    #[test]
    fn tables_merge_and_arrays_replace() {
        let mut base = table("a = 1\n[t]\nx = 1\ny = [1, 2]\n[[m]]\nk = 1\n[[m]]\nk = 2\n");
        merge(&mut base, table("[t]\ny = [3]\nz = 2\n[[m]]\nk = 9\n"));
        assert_eq!(
            base,
            table("a = 1\n[t]\nx = 1\ny = [3]\nz = 2\n[[m]]\nk = 9\n")
        );
    }

    #[test]
    fn a_cycle_is_refused() {
        let dir = std::env::temp_dir().join(format!("scenario-extends-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        std::fs::write(dir.join("a.toml"), "extends = \"b.toml\"\n").expect("write");
        std::fs::write(dir.join("b.toml"), "extends = \"a.toml\"\n").expect("write");
        let e = read(&dir.join("a.toml")).expect_err("a cycle");
        assert_eq!(e.key(), Some("extends"), "{e}");
        let e = resolve(&dir.join("c.toml"), "extends = \"missing.toml\"\n").expect_err("missing");
        assert!(e.to_string().contains("cannot read"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
