//! `--set KEY=VALUE`: a change to a scenario's table (its `extends` resolved) by the path of
//! a key, for `launcher start`, `start --from` and `replay`.
//!
//! A key path is names joined by dots, each name followed by any number of `[N]` indices into
//! an array: `wayset.center-position-m=[1.2, 0, 1]`, `faults[0].at-s=1.5`,
//! `wayset.center-position-m[2]=1.5`, `mission[1].position-m=[0, 0, 2]`. The value is TOML.
//!
//! A missing table along the path is made (a scenario may leave a whole table to its
//! defaults); an index must name an element the array has. What the path ends at is then the
//! scenario's to judge: the caller parses the changed table, and a key that the scenario does
//! not have (`wayset.centre-position-m`), or a value of the wrong type, is refused there with
//! the key's path.

use toml::{Table, Value};

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Step {
    Key(String),
    Index(usize),
}

/// Applies each of `sets` (`KEY=VALUE`) to `table`, in order.
pub fn apply_all(table: &mut Table, sets: &[String]) -> Result<(), String> {
    for s in sets {
        apply(table, s).map_err(|e| format!("--set {s}: {e}"))?;
    }
    Ok(())
}

/// Applies the sets to the scenario text `text` (a resolved table): the changed text.
pub fn apply_to_text(text: &str, sets: &[String]) -> Result<String, String> {
    let mut table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("the scenario: {}", e.message().trim()))?;
    apply_all(&mut table, sets)?;
    toml::to_string(&table).map_err(|e| format!("--set: {e}"))
}

/// Applies one `KEY=VALUE`.
pub fn apply(table: &mut Table, set: &str) -> Result<(), String> {
    let (key, value) = set
        .split_once('=')
        .ok_or("expected KEY=VALUE (wayset.center-position-m=[1.2, 0, 1])")?;
    let path = parse_path(key.trim())?;
    let value = parse_value(value.trim())?;
    let mut root = Value::Table(std::mem::take(table));
    let result = set_in(&mut root, &path, value);
    if let Value::Table(t) = root {
        *table = t;
    }
    result
}

/// Sets what `path` names in `root` (a table) to `value`.
fn set_in(root: &mut Value, path: &[Step], value: Value) -> Result<(), String> {
    let (last, along) = path.split_last().ok_or("no key")?;
    let mut at = root;
    let mut seen = String::new();
    for (i, step) in along.iter().enumerate() {
        let next_is_key = matches!(path[i + 1], Step::Key(_));
        at = descend(at, step, &seen, next_is_key)?;
        seen = joined(&seen, step);
    }
    match (last, at) {
        (Step::Key(k), Value::Table(t)) => {
            t.insert(k.clone(), value);
            Ok(())
        }
        (Step::Index(n), Value::Array(a)) => {
            let len = a.len();
            let slot = a.get_mut(*n).ok_or_else(|| no_element(&seen, *n, len))?;
            *slot = value;
            Ok(())
        }
        (Step::Key(_), v) => Err(format!("{seen} is {}, not a table", v.type_str())),
        (Step::Index(_), v) => Err(format!("{seen} is {}, not an array", v.type_str())),
    }
}

/// The child of `at` that `step` names; a missing table is made when a name follows.
fn descend<'a>(
    at: &'a mut Value,
    step: &Step,
    seen: &str,
    next_is_key: bool,
) -> Result<&'a mut Value, String> {
    match (step, at) {
        (Step::Key(k), Value::Table(t)) => {
            if !t.contains_key(k) && !next_is_key {
                return Err(format!(
                    "{} does not exist: an index needs an array the scenario has",
                    joined(seen, step)
                ));
            }
            Ok(t.entry(k.clone())
                .or_insert_with(|| Value::Table(Table::new())))
        }
        (Step::Index(n), Value::Array(a)) => {
            let len = a.len();
            a.get_mut(*n).ok_or_else(|| no_element(seen, *n, len))
        }
        (Step::Key(_), v) => Err(format!("{seen} is {}, not a table", v.type_str())),
        (Step::Index(_), v) => Err(format!("{seen} is {}, not an array", v.type_str())),
    }
}

fn no_element(seen: &str, n: usize, len: usize) -> String {
    format!("{seen} has no element {n}: it has {len}")
}

/// The path `seen` and then `step`, as the user writes it.
fn joined(seen: &str, step: &Step) -> String {
    match step {
        Step::Key(k) if seen.is_empty() => k.clone(),
        Step::Key(k) => format!("{seen}.{k}"),
        Step::Index(n) => format!("{seen}[{n}]"),
    }
}

/// `a.b[0].c` into its steps.
fn parse_path(key: &str) -> Result<Vec<Step>, String> {
    let bad = |why: &str| format!("{key:?} is not a key path ({why}; e.g. faults[0].at-s)");
    if key.is_empty() {
        return Err(bad("empty"));
    }
    let mut steps = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        let bare = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
        if name.is_empty() || !name.chars().all(bare) {
            return Err(bad("each part is a bare key: letters, digits, - and _"));
        }
        steps.push(Step::Key(name.into()));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .filter(|_| rest.starts_with('['))
                .ok_or_else(|| bad("an index is [N]"))?;
            let n = rest[1..close]
                .parse::<usize>()
                .map_err(|_| bad("an index is a whole number"))?;
            steps.push(Step::Index(n));
            rest = &rest[close + 1..];
        }
    }
    Ok(steps)
}

fn parse_value(text: &str) -> Result<Value, String> {
    format!("v = {text}")
        .parse::<Table>()
        .map_err(|e| format!("the value {text:?} is not TOML: {}", e.message().trim()))?
        .remove("v")
        .ok_or_else(|| "no value".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Table {
        r#"
            [wayset]
            center-position-m = [1.0, 0.0, 1.0]
            [[faults]]
            kind = "mocap-dropout"
            at-s = 1.0
            duration-s = 0.5
        "#
        .parse()
        .expect("TOML")
    }

    fn set(t: &mut Table, s: &str) -> Result<(), String> {
        apply(t, s)
    }

    #[test]
    fn a_key_an_array_element_and_a_key_inside_an_element() {
        let mut t = table();
        set(&mut t, "wayset.center-position-m=[1.2, 0, 1]").expect("a key");
        set(&mut t, "wayset.center-position-m[2] = 1.5").expect("an element");
        set(&mut t, "faults[0].at-s=1.5").expect("a key of an element");
        assert_eq!(
            t["wayset"]["center-position-m"],
            Value::Array(vec![
                Value::Float(1.2),
                Value::Integer(0),
                Value::Float(1.5)
            ])
        );
        assert_eq!(t["faults"][0]["at-s"], Value::Float(1.5));
        assert_eq!(t["faults"][0]["duration-s"], Value::Float(0.5));
    }

    #[test]
    fn a_missing_table_is_made_and_a_top_level_key_is_replaced() {
        let mut t = table();
        set(&mut t, "guidance.horizon=8").expect("a new table");
        assert_eq!(t["guidance"]["horizon"], Value::Integer(8));
        set(&mut t, "run.name=\"x\"").expect("another");
        set(&mut t, "extra=1").expect("a top-level key");
        assert_eq!(t["extra"], Value::Integer(1));
    }

    #[test]
    fn what_cannot_be_set_is_refused_naming_the_path() {
        for (s, says) in [
            ("faults[1].at-s=2", "faults has no element 1: it has 1"),
            (
                "wayset.center-position-m[3]=0",
                "has no element 3: it has 3",
            ),
            ("wayset.center-position-m.x=0", "is array, not a table"),
            ("wayset[0]=1", "wayset is table, not an array"),
            ("mission[0].at-s=1", "mission does not exist"),
            ("wayset.center-position-m", "expected KEY=VALUE"),
            ("wayset..x=1", "not a key path"),
            ("faults[a].at-s=1", "whole number"),
            ("faults[0.at-s=1", "not a key path"),
            ("wayset.x=[1,", "is not TOML"),
            ("=1", "not a key path"),
        ] {
            let e = set(&mut table(), s).expect_err(s);
            assert!(e.contains(says), "{s}: {e}");
        }
    }

    #[test]
    fn apply_all_names_the_set_that_failed() {
        let mut t = table();
        let e = apply_all(&mut t, &["run.seed=3".into(), "faults[2].at-s=1".into()])
            .expect_err("the second");
        assert!(e.starts_with("--set faults[2].at-s=1: "), "{e}");
        assert_eq!(t["run"]["seed"], Value::Integer(3));
    }
}
