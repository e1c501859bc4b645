//! Loading a scenario, in three stages: [`crate::file`] reads the TOML and resolves
//! `extends`, [`crate::raw`] is what serde reads, [`crate::validate`] checks every value
//! into the typed [`Scenario`].

use crate::{Scenario, ScenarioError, file, raw, validate};
use std::path::Path;

impl Scenario {
    /// Reads and validates a scenario file (its `extends` chain resolved).
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        Self::from_table(path, file::read(path)?)
    }

    /// Parses and validates scenario text; `path` names it in errors and anchors `extends`.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ScenarioError> {
        Self::from_table(path, file::resolve(path, text)?)
    }

    /// Validates a resolved TOML table; `path` names it in errors.
    pub fn from_table(path: &Path, table: toml::Table) -> Result<Self, ScenarioError> {
        validate::validate(path, raw::parse(path, table)?)
    }
}

/// The scenario of `path` as one TOML text, its `extends` chain resolved: what
/// `launcher check --print` shows, what a recording stores, and what derived scenarios
/// (the timing run's, the fault table's clean twin) start from.
pub fn resolved_text(path: &Path) -> Result<String, ScenarioError> {
    let table = file::read(path)?;
    toml::to_string(&table).map_err(|e| ScenarioError::Parse {
        file: path.into(),
        key: "(file)".into(),
        reason: e.to_string(),
    })
}
