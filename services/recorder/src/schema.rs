//! Schemas of the wire types, generated from the types themselves, never written by hand:
//!
//! - [`ros2msg_of`]: the ROS 2 message definition of a type with its nested types, traced
//!   from its serde shape (`serde-reflection`), for the CDR channels;
//! - [`schema_of`]: a JSON Schema, for the JSON channels: the JSON of a default value names
//!   every field and fixes every array length, and each leaf's JSON type follows from the
//!   Rust field's (floats are `number`, integers `integer`).

use serde::Serialize;
use serde_json::{Value, json};
use serde_reflection::{ContainerFormat, Format, Registry, Tracer, TracerConfig};
use std::fmt::Write as _;

/// The ROS 2 package the wire types' message definitions belong to.
pub const ROS2_PACKAGE: &str = "flightstack";

/// A ROS 2 message definition (`ros2msg`): what Foxglove and the `mcap` readers decode CDR
/// messages with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Msg {
    /// The schema name, `flightstack/msg/<Type>`.
    pub name: String,
    /// The definition: the type's fields, then each nested type's after a separator line
    /// and `MSG: flightstack/<Type>`, as `ros2 bag` writes them.
    pub text: String,
}

/// The ROS 2 message definitions of `T` and of every type nested in it, one a type (its
/// name in the package, its fields), `T` first: `T`'s name and the list.
pub fn ros2msg_types<T: serde::de::DeserializeOwned>()
-> Result<(String, Vec<(String, String)>), String> {
    let mut tracer = Tracer::new(TracerConfig::default());
    let (format, _) = tracer
        .trace_simple_type::<T>()
        .map_err(|e| format!("tracing {}: {e}", std::any::type_name::<T>()))?;
    let registry = tracer
        .registry()
        .map_err(|e| format!("tracing {}: {e}", std::any::type_name::<T>()))?;
    let Format::TypeName(root) = format else {
        return Err(format!("{} is not a struct", std::any::type_name::<T>()));
    };
    // The root first, then the nested types in the order first met.
    let mut order = vec![root.clone()];
    let mut k = 0;
    while k < order.len() {
        for f in fields(&registry, &order[k])? {
            if let (_, Format::TypeName(n)) = leaf(&f.value)
                && !order.contains(n)
            {
                order.push(n.clone());
            }
        }
        k += 1;
    }
    let mut types = Vec::new();
    for name in &order {
        let mut text = String::new();
        for f in fields(&registry, name)? {
            let (shape, base) = leaf(&f.value);
            let base = match base {
                Format::TypeName(n) => format!("{ROS2_PACKAGE}/{n}"),
                p => primitive(p)
                    .ok_or_else(|| format!("{name}.{}: {p:?} has no ROS 2 type", f.name))?
                    .into(),
            };
            let field = &f.name;
            match shape.as_slice() {
                [] => {
                    let _ = writeln!(text, "{base} {field}");
                }
                [n] => {
                    let _ = writeln!(text, "{base}[{n}] {field}");
                }
                dims => {
                    let total: usize = dims.iter().product();
                    let shape: Vec<String> = dims.iter().map(|d| format!("[{d}]")).collect();
                    let _ = writeln!(text, "# {field}: {}, row-major", shape.concat());
                    let _ = writeln!(text, "{base}[{total}] {field}");
                }
            }
        }
        types.push((name.clone(), text));
    }
    Ok((root, types))
}

/// The ROS 2 message definition of `T`, from its serde shape.
///
/// A field `[f64; 3]` is `float64[3] name` (a fixed array: no length in CDR); an array of
/// arrays, which ROS 2 has not, is flattened row-major (`[[f64; 6]; 32]` is `float64[192]`,
/// the same bytes) with a comment giving its shape; a nested struct is `flightstack/<Type>`.
pub fn ros2msg_of<T: serde::de::DeserializeOwned>() -> Result<Ros2Msg, String> {
    let (root, types) = ros2msg_types::<T>()?;
    let mut text = String::new();
    for (k, (name, fields)) in types.iter().enumerate() {
        if k > 0 {
            let _ = write!(text, "{}\nMSG: {ROS2_PACKAGE}/{name}\n", "=".repeat(80));
        }
        text.push_str(fields);
    }
    Ok(Ros2Msg {
        name: format!("{ROS2_PACKAGE}/msg/{root}"),
        text,
    })
}

fn fields<'a>(
    registry: &'a Registry,
    name: &str,
) -> Result<&'a [serde_reflection::Named<Format>], String> {
    match registry.get(name) {
        Some(ContainerFormat::Struct(f)) => Ok(f),
        Some(other) => Err(format!("{name}: {other:?} is not a struct of named fields")),
        None => Err(format!("{name}: not traced")),
    }
}

/// The array dimensions of a field, outermost first, and its element's format.
fn leaf(f: &Format) -> (Vec<usize>, &Format) {
    match f {
        Format::TupleArray { content, size } => {
            let (mut dims, base) = leaf(content);
            dims.insert(0, *size);
            (dims, base)
        }
        other => (Vec::new(), other),
    }
}

fn primitive(f: &Format) -> Option<&'static str> {
    Some(match f {
        Format::Bool => "bool",
        Format::I8 => "int8",
        Format::I16 => "int16",
        Format::I32 => "int32",
        Format::I64 => "int64",
        Format::U8 => "uint8",
        Format::U16 => "uint16",
        Format::U32 => "uint32",
        Format::U64 => "uint64",
        Format::F32 => "float32",
        Format::F64 => "float64",
        _ => return None,
    })
}

/// The JSON Schema of `T`, titled `title`.
pub fn schema_of<T: Serialize + Default>(title: &str) -> Value {
    let sample = serde_json::to_value(T::default()).unwrap_or(Value::Null);
    let mut s = node(&sample);
    if let Value::Object(m) = &mut s {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        m.insert("title".into(), json!(title));
    }
    s
}

fn node(v: &Value) -> Value {
    match v {
        Value::Object(m) => {
            let props: serde_json::Map<String, Value> =
                m.iter().map(|(k, v)| (k.clone(), node(v))).collect();
            let required: Vec<Value> = m.keys().map(|k| json!(k)).collect();
            json!({"type": "object", "properties": props, "required": required})
        }
        Value::Array(a) => {
            let items = a.first().map(node).unwrap_or(json!({}));
            json!({"type": "array", "items": items, "minItems": a.len(), "maxItems": a.len()})
        }
        // serde_json writes a float 0.0 as `0.0` (f64) and an integer 0 as `0` (u64).
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Null => json!({}),
    }
}

/// The JSON Schema of Foxglove's `foxglove.FrameTransform`.
pub fn frame_transform_schema() -> Value {
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    json!({
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": vec3,
            "rotation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}}
        }
    })
}

/// The JSON Schema of the `/rotors/spin` view: spin rates and thrusts with their bounds.
pub fn rotor_spin_schema() -> Value {
    let num = json!({"type": "number"});
    let four = json!({"type": "array", "items": num, "minItems": 4, "maxItems": 4});
    json!({
        "title": "flightstack.RotorSpin",
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "spin_radps": four, "spin_min_radps": num, "spin_max_radps": num,
            "thrust_n": four, "thrust_min_n": num, "thrust_max_n": num
        }
    })
}

/// A JSON Schema of Foxglove's `foxglove.SceneUpdate`, for the parts the recorder writes
/// (entities with arrows and line strips).
pub fn scene_update_schema() -> Value {
    let num = json!({"type": "number"});
    let vec3 = json!({"type": "object", "properties": {"x": num, "y": num, "z": num}});
    let quat = json!({"type": "object", "properties": {"x": num, "y": num, "z": num, "w": num}});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let arrow = json!({"type": "object", "properties": {
        "pose": {"type": "object", "properties": {"position": vec3, "orientation": quat}},
        "shaft_length": num, "shaft_diameter": num, "head_length": num, "head_diameter": num,
        "color": {"type": "object", "properties": {"r": num, "g": num, "b": num, "a": num}}
    }});
    let color = json!({"type": "object", "properties": {"r": num, "g": num, "b": num, "a": num}});
    let line = json!({"type": "object", "properties": {
        "type": {"type": "integer"},
        "pose": {"type": "object", "properties": {"position": vec3, "orientation": quat}},
        "thickness": num, "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": vec3},
        "color": color, "colors": {"type": "array"}, "indices": {"type": "array"}
    }});
    json!({
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": time, "frame_locked": {"type": "boolean"}, "metadata": {"type": "array"},
                "arrows": {"type": "array", "items": arrow},
                "lines": {"type": "array", "items": line}
            }}}
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros2msg_names_every_field_with_nested_types_after_it() {
        let m = ros2msg_of::<ipc_types::Truth>().expect("traced");
        assert_eq!(m.name, "flightstack/msg/Truth");
        let (main, rest) = m.text.split_once(&"=".repeat(80)).expect("a nested type");
        let lines: Vec<&str> = main.lines().collect();
        assert_eq!(lines[0], "flightstack/Header header");
        assert_eq!(lines[1], "float64[3] pos_g_m");
        assert!(lines.contains(&"uint64 clamp_count") && lines.contains(&"uint32 clamped_mask"));
        assert_eq!(
            rest.trim_start().lines().take(2).collect::<Vec<_>>(),
            ["MSG: flightstack/Header", "uint64 seq"]
        );
        let plan = ros2msg_of::<ipc_types::Plan>().expect("traced");
        assert!(
            plan.text
                .contains("# y_bar: [32][6], row-major\nfloat64[192] y_bar\n")
        );
        let event = ros2msg_of::<ipc_types::Event>().expect("traced");
        assert!(event.text.contains("uint8[96] detail"), "{}", event.text);
    }

    #[test]
    fn schema_names_every_field_with_its_type_and_length() {
        let s = schema_of::<ipc_types::Truth>("fs.plant.Truth.v2");
        assert_eq!(s["title"], "fs.plant.Truth.v2");
        let p = &s["properties"];
        assert_eq!(p["pos_g_m"]["type"], "array");
        assert_eq!(p["pos_g_m"]["minItems"], 3);
        assert_eq!(p["pos_g_m"]["items"]["type"], "number");
        assert_eq!(p["clamp_count"]["type"], "integer");
        assert_eq!(p["header"]["properties"]["seq"]["type"], "integer");
        let plan = schema_of::<ipc_types::Plan>("plan");
        assert_eq!(plan["properties"]["y_bar"]["items"]["maxItems"], 6);
        assert_eq!(plan["properties"]["y_bar"]["maxItems"], 32);
    }
}
