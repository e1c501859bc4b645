//! JSON Schemas of the wire types, generated from the types themselves: the JSON of a
//! default value names every field and fixes every array length, and each leaf's JSON type
//! follows from the Rust field's (floats are `number`, integers `integer`).

use serde::Serialize;
use serde_json::{Value, json};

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

/// A JSON Schema of Foxglove's `foxglove.SceneUpdate`, for the parts the recorder writes
/// (entities with arrows).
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
    json!({
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": time, "frame_locked": {"type": "boolean"}, "metadata": {"type": "array"},
                "arrows": {"type": "array", "items": arrow}
            }}}
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
