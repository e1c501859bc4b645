//! The wire types as Python `ctypes` structures, generated from the types themselves
//! (`serde-reflection`, as the ROS 2 definitions are), never written by hand: the module
//! `python/flightstack/wire.py` that the Python package subscribes with.
//!
//! And [`leaf_offsets`], the byte offset of every scalar of a wire type as it lies in
//! memory, found by changing one scalar at a time and looking for the first changed byte:
//! a check of the generated layout that does not share its arithmetic.

use ipc_types::{Payload, Topic, TopicVisitor};
use serde_json::Value;
use serde_reflection::{ContainerFormat, Format, Named, Registry, Tracer, TracerConfig};
use std::fmt::Write as _;

/// One wire type: its name, the structures it is made of (nested first), its size.
struct Traced {
    wire_name: &'static str,
    root: String,
    size: usize,
    registry: Registry,
}

fn trace<T: Payload>() -> Result<Traced, String> {
    let mut tracer = Tracer::new(TracerConfig::default());
    let what = std::any::type_name::<T>();
    let (format, _) = tracer
        .trace_simple_type::<T>()
        .map_err(|e| format!("tracing {what}: {e}"))?;
    let registry = tracer
        .registry()
        .map_err(|e| format!("tracing {what}: {e}"))?;
    let Format::TypeName(root) = format else {
        return Err(format!("{what} is not a struct"));
    };
    Ok(Traced {
        wire_name: T::wire_name(),
        root,
        size: size_of::<T>(),
        registry,
    })
}

fn fields<'a>(registry: &'a Registry, name: &str) -> Result<&'a [Named<Format>], String> {
    match registry.get(name) {
        Some(ContainerFormat::Struct(f)) => Ok(f),
        Some(other) => Err(format!("{name}: {other:?} is not a struct of named fields")),
        None => Err(format!("{name}: not traced")),
    }
}

fn ctype(f: &Format) -> Result<String, String> {
    Ok(match f {
        Format::I8 => "ctypes.c_int8".into(),
        Format::I16 => "ctypes.c_int16".into(),
        Format::I32 => "ctypes.c_int32".into(),
        Format::I64 => "ctypes.c_int64".into(),
        Format::U8 => "ctypes.c_uint8".into(),
        Format::U16 => "ctypes.c_uint16".into(),
        Format::U32 => "ctypes.c_uint32".into(),
        Format::U64 => "ctypes.c_uint64".into(),
        Format::F32 => "ctypes.c_float".into(),
        Format::F64 => "ctypes.c_double".into(),
        Format::TypeName(n) => n.clone(),
        Format::TupleArray { content, size } => format!("({}) * {size}", ctype(content)?),
        other => return Err(format!("{other:?} has no ctypes type")),
    })
}

/// The structures of `root` in dependency order (nested before use), appended to `order`.
fn visit_order(
    registry: &Registry,
    name: &str,
    order: &mut Vec<String>,
    seen: &mut Vec<String>,
) -> Result<(), String> {
    if seen.iter().any(|s| s == name) {
        return Ok(());
    }
    seen.push(name.to_string());
    for f in fields(registry, name)? {
        let mut fmt = &f.value;
        while let Format::TupleArray { content, .. } = fmt {
            fmt = content;
        }
        if let Format::TypeName(n) = fmt {
            visit_order(registry, n, order, seen)?;
        }
    }
    order.push(name.to_string());
    Ok(())
}

struct Collect {
    types: Vec<Traced>,
    topics: Vec<(String, &'static str)>,
    error: Option<String>,
}

impl TopicVisitor for Collect {
    type Error = String;
    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), String> {
        self.topics.push((topic.path(), T::wire_name()));
        if !self.types.iter().any(|t| t.wire_name == T::wire_name()) {
            match trace::<T>() {
                Ok(t) => self.types.push(t),
                Err(e) => self.error = Some(e),
            }
        }
        Ok(())
    }
}

/// The text of `python/flightstack/wire.py`.
pub fn python_module() -> Result<String, String> {
    let mut c = Collect {
        types: Vec::new(),
        topics: Vec::new(),
        error: None,
    };
    ipc_types::visit_topics(&mut c)?;
    if let Some(e) = c.error {
        return Err(e);
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\"\"\"The flightstack wire types as ctypes structures, and the topic table.\n\n\
         Generated from the Rust types of `ipc-types` by `launcher python-types`: do not edit.\n\
         Each structure has the memory layout of its Rust type (`#[repr(C)]`, no padding), so\n\
         its bytes are a message's shared-memory bytes, and a recording's CDR payload after\n\
         the 4-byte encapsulation header.\n\"\"\"\n\nimport ctypes\n"
    );
    let mut written: Vec<String> = Vec::new();
    for t in &c.types {
        let mut order = Vec::new();
        visit_order(&t.registry, &t.root, &mut order, &mut Vec::new())?;
        for name in order {
            if written.contains(&name) {
                continue;
            }
            let _ = writeln!(out, "\nclass {name}(ctypes.Structure):");
            if name == t.root {
                let _ = writeln!(
                    out,
                    "    \"\"\"`{}`, {} bytes.\"\"\"\n",
                    t.wire_name, t.size
                );
            }
            let _ = writeln!(out, "    _fields_ = [");
            for f in fields(&t.registry, &name)? {
                let _ = writeln!(out, "        (\"{}\", {}),", f.name, ctype(&f.value)?);
            }
            let _ = writeln!(out, "    ]");
            if name == t.root {
                let _ = writeln!(
                    out,
                    "\n    @staticmethod\n    def type_name():\n        \"\"\"The iceoryx2 type name, as every process of the stack gives it.\"\"\"\n        return \"{}\"",
                    t.wire_name
                );
            }
            written.push(name);
        }
    }
    let _ = writeln!(
        out,
        "\n\n# The wire types by iceoryx2 type name, with their sizes in bytes.\nTYPES = {{"
    );
    for t in &c.types {
        let _ = writeln!(out, "    \"{}\": ({}, {}),", t.wire_name, t.root, t.size);
    }
    let _ = writeln!(
        out,
        "}}\n\n# The topics of a run (`ipc_types::visit_topics`): path -> iceoryx2 type name.\n\
         # Service `flightstack/<run-id>/<path>`, config prefix `fs_<run-id>_`.\nTOPICS = {{"
    );
    for (path, name) in &c.topics {
        let _ = writeln!(out, "    \"{path}\": \"{name}\",");
    }
    let _ = writeln!(out, "}}");
    Ok(out)
}

/// Every scalar of `T` by path (`header.seq`, `pos_g_m[2]`), with its byte offset in `T`'s
/// memory: each scalar is changed in its lowest bit, in turn, through serde, and the first
/// byte of `T` that changed is its offset (every wire type is little-endian).
pub fn leaf_offsets<T: Payload>() -> Result<Vec<(String, usize)>, String> {
    let t = trace::<T>()?;
    let base = T::default();
    let value = serde_json::to_value(base).map_err(|e| e.to_string())?;
    let mut leaves = Vec::new();
    collect_leaves(
        &t.registry,
        &Format::TypeName(t.root.clone()),
        "",
        &mut leaves,
    )?;
    let mut out = Vec::new();
    for (path, ptr, format) in leaves {
        let mut v = value.clone();
        match v.pointer_mut(&ptr) {
            Some(slot) => {
                *slot =
                    flipped(slot, &format).ok_or_else(|| format!("{path}: {format:?} {slot}"))?;
            }
            None => {
                // A NUL-padded text field (`[u8; N]`, a string in JSON): byte k set to 1 by
                // a text of k NULs and a 1.
                let (parent, k) = ptr
                    .rsplit_once('/')
                    .and_then(|(p, k)| Some((p, k.parse::<usize>().ok()?)))
                    .ok_or_else(|| format!("{path}: not in the JSON of a default value"))?;
                let slot = v
                    .pointer_mut(parent)
                    .filter(|s| s.is_string())
                    .ok_or_else(|| format!("{path}: not in the JSON of a default value"))?;
                *slot = Value::String(format!("{}\u{1}", "\0".repeat(k)));
            }
        }
        let changed: T = serde_json::from_value(v).map_err(|e| format!("{path}: {e}"))?;
        let offset = bytemuck::bytes_of(&changed)
            .iter()
            .zip(bytemuck::bytes_of(&base))
            .position(|(a, b)| a != b)
            .ok_or_else(|| format!("{path}: no byte changed"))?;
        out.push((path, offset));
    }
    Ok(out)
}

/// Leaves of `f` under `path` (dotted, with indexes), with their JSON pointer.
fn collect_leaves(
    registry: &Registry,
    f: &Format,
    path: &str,
    out: &mut Vec<(String, String, Format)>,
) -> Result<(), String> {
    collect(registry, f, path, "", out)
}

fn collect(
    registry: &Registry,
    f: &Format,
    path: &str,
    ptr: &str,
    out: &mut Vec<(String, String, Format)>,
) -> Result<(), String> {
    match f {
        Format::TypeName(n) => {
            for field in fields(registry, n)? {
                let p = if path.is_empty() {
                    field.name.clone()
                } else {
                    format!("{path}.{}", field.name)
                };
                collect(
                    registry,
                    &field.value,
                    &p,
                    &format!("{ptr}/{}", field.name),
                    out,
                )?;
            }
        }
        Format::TupleArray { content, size } => {
            for k in 0..*size {
                collect(
                    registry,
                    content,
                    &format!("{path}[{k}]"),
                    &format!("{ptr}/{k}"),
                    out,
                )?;
            }
        }
        other => out.push((path.to_string(), ptr.to_string(), other.clone())),
    }
    Ok(())
}

/// `v` with its lowest bit flipped, as the scalar type `f`.
fn flipped(v: &Value, f: &Format) -> Option<Value> {
    Some(match f {
        Format::F64 => Value::from(f64::from_bits(v.as_f64()?.to_bits() ^ 1)),
        Format::F32 => Value::from(f64::from(f32::from_bits(
            (v.as_f64()? as f32).to_bits() ^ 1,
        ))),
        Format::I8 | Format::I16 | Format::I32 | Format::I64 => Value::from(v.as_i64()? ^ 1),
        Format::U8 | Format::U16 | Format::U32 | Format::U64 => Value::from(v.as_u64()? ^ 1),
        _ => return None,
    })
}

/// One wire type's layout: its iceoryx2 type name, its size, its scalars' offsets.
pub type Layout = (&'static str, usize, Vec<(String, usize)>);

/// [`leaf_offsets`] of every wire type of the topic table.
pub fn all_leaf_offsets() -> Result<Vec<Layout>, String> {
    struct V(Vec<Layout>, Option<String>);
    impl TopicVisitor for V {
        type Error = String;
        fn visit<T: Payload>(&mut self, _: Topic) -> Result<(), String> {
            if self.0.iter().any(|(n, _, _)| *n == T::wire_name()) {
                return Ok(());
            }
            match leaf_offsets::<T>() {
                Ok(l) => self.0.push((T::wire_name(), size_of::<T>(), l)),
                Err(e) => self.1 = Some(e),
            }
            Ok(())
        }
    }
    let mut v = V(Vec::new(), None);
    ipc_types::visit_topics(&mut v)?;
    match v.1 {
        Some(e) => Err(e),
        None => Ok(v.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header's four u64 at 0, 8, 16, 24; the truth's position after it.
    #[test]
    fn offsets_of_a_hand_worked_case() {
        let l = leaf_offsets::<ipc_types::Truth>().expect("offsets");
        let at = |p: &str| l.iter().find(|(q, _)| q == p).map(|(_, o)| *o);
        assert_eq!(at("header.seq"), Some(0));
        assert_eq!(at("header.sim_time_ns"), Some(8));
        assert_eq!(at("header.wall_publish_ns"), Some(24));
        assert_eq!(at("pos_g_m[0]"), Some(32));
        assert_eq!(at("pos_g_m[2]"), Some(48));
    }

    #[test]
    fn the_module_names_every_topic() {
        let m = python_module().expect("module");
        let truth = <ipc_types::Truth as Payload>::wire_name();
        assert!(m.contains(&format!("\"plant/truth\": \"{truth}\"")), "{m}");
        assert!(m.contains("class Truth(ctypes.Structure):"));
    }
}
