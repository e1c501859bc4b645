//! Turning TOML values into typed tables, an error naming the file and the dotted key it
//! is at (a missing field named in the key); a table whose shape depends on a choice
//! (`kind = "..."`) split from its tag first.

use crate::ScenarioError;
use serde::de::DeserializeOwned;
use std::path::Path;
use toml::{Table, Value};

/// A `ScenarioError::Parse` from serde's error at `key`: a missing field is named in the
/// key, not only in the reason.
fn shape_error(file: &Path, key: String, message: &str) -> ScenarioError {
    let message = message.trim();
    let key = match message
        .strip_prefix("missing field `")
        .and_then(|m| m.split('`').next())
    {
        Some(field) if key == "(top level)" => field.to_string(),
        Some(field) => format!("{key}.{field}"),
        None => key,
    };
    ScenarioError::Parse {
        file: file.into(),
        key,
        reason: message.to_string(),
    }
}

/// Deserializes `value` into `T`, naming the dotted key of any error below `prefix`.
pub(crate) fn decode<T: DeserializeOwned>(
    file: &Path,
    prefix: &str,
    value: Value,
) -> Result<T, ScenarioError> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let inner = match e.path().to_string() {
            k if k == "." => String::new(),
            k => k,
        };
        let key = match (prefix.is_empty(), inner.is_empty()) {
            (true, true) => "(top level)".to_string(),
            (true, false) => inner,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{inner}"),
        };
        shape_error(file, key, &e.into_inner().to_string())
    })
}

/// Splits the table at `path` into its choice (the value of key `tag`, as `K`) and the rest.
pub(crate) fn tagged<K: DeserializeOwned>(
    file: &Path,
    path: &str,
    tag: &str,
    mut table: Table,
) -> Result<(K, Value), ScenarioError> {
    let key = format!("{path}.{tag}");
    let Some(choice) = table.remove(tag) else {
        return Err(ScenarioError::Parse {
            file: file.into(),
            key,
            reason: format!("missing: [{path}] must say its {tag}"),
        });
    };
    Ok((decode(file, &key, choice)?, Value::Table(table)))
}
