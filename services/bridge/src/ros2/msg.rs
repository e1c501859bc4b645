//! ROS 2 message definitions the bridge speaks, their type descriptions and type hashes.
//!
//! A definition is the field list of its `.msg` file (constants and default values left
//! out: neither enters the hash). [`type_hash`] computes REP-2011's RIHS01 hash from it: the
//! type description of the message and of every type it refers to (sorted by name), as
//! rosidl writes it to JSON (`", "` and `": "` separators, no default values), hashed with
//! SHA-256.

use anyhow::{Result, bail};
use sha2::{Digest, Sha256};

/// A message: its full name (`nav_msgs/msg/Odometry`) and fields, one `<type> <name>` a line
/// (a line starting with `#` is a comment).
#[derive(Debug, Clone, Copy)]
pub struct MsgDef<'a> {
    /// `package/msg/Name`.
    pub name: &'a str,
    /// The fields.
    pub fields: &'a str,
}

/// The standard messages of ROS 2 the bridge publishes and takes, and what they refer to.
pub const STANDARD: &[MsgDef<'static>] = &[
    MsgDef {
        name: "builtin_interfaces/msg/Time",
        fields: "int32 sec\nuint32 nanosec",
    },
    MsgDef {
        name: "std_msgs/msg/Header",
        fields: "builtin_interfaces/Time stamp\nstring frame_id",
    },
    MsgDef {
        name: "std_msgs/msg/String",
        fields: "string data",
    },
    MsgDef {
        name: "geometry_msgs/msg/Point",
        fields: "float64 x\nfloat64 y\nfloat64 z",
    },
    MsgDef {
        name: "geometry_msgs/msg/Vector3",
        fields: "float64 x\nfloat64 y\nfloat64 z",
    },
    MsgDef {
        name: "geometry_msgs/msg/Quaternion",
        fields: "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    },
    MsgDef {
        name: "geometry_msgs/msg/Pose",
        fields: "Point position\nQuaternion orientation",
    },
    MsgDef {
        name: "geometry_msgs/msg/PoseStamped",
        fields: "std_msgs/Header header\nPose pose",
    },
    MsgDef {
        name: "geometry_msgs/msg/PoseWithCovariance",
        fields: "Pose pose\nfloat64[36] covariance",
    },
    MsgDef {
        name: "geometry_msgs/msg/Twist",
        fields: "Vector3 linear\nVector3 angular",
    },
    MsgDef {
        name: "geometry_msgs/msg/TwistWithCovariance",
        fields: "Twist twist\nfloat64[36] covariance",
    },
    MsgDef {
        name: "geometry_msgs/msg/Transform",
        fields: "Vector3 translation\nQuaternion rotation",
    },
    MsgDef {
        name: "geometry_msgs/msg/TransformStamped",
        fields: "std_msgs/Header header\nstring child_frame_id\nTransform transform",
    },
    MsgDef {
        name: "nav_msgs/msg/Odometry",
        fields: "std_msgs/Header header\nstring child_frame_id\n\
                 geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist",
    },
    MsgDef {
        name: "nav_msgs/msg/Path",
        fields: "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
    },
    MsgDef {
        name: "sensor_msgs/msg/Imu",
        fields: "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n\
                 float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n\
                 float64[9] angular_velocity_covariance\n\
                 geometry_msgs/Vector3 linear_acceleration\n\
                 float64[9] linear_acceleration_covariance",
    },
    MsgDef {
        name: "sensor_msgs/msg/BatteryState",
        fields: "std_msgs/Header header\nfloat32 voltage\nfloat32 temperature\n\
                 float32 current\nfloat32 charge\nfloat32 capacity\nfloat32 design_capacity\n\
                 float32 percentage\nuint8 power_supply_status\nuint8 power_supply_health\n\
                 uint8 power_supply_technology\nbool present\nfloat32[] cell_voltage\n\
                 float32[] cell_temperature\nstring location\nstring serial_number",
    },
    MsgDef {
        name: "tf2_msgs/msg/TFMessage",
        fields: "geometry_msgs/TransformStamped[] transforms",
    },
    MsgDef {
        name: "rcl_interfaces/msg/Log",
        fields: "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\n\
                 string file\nstring function\nuint32 line",
    },
    MsgDef {
        name: "rosgraph_msgs/msg/Clock",
        fields: "builtin_interfaces/Time clock",
    },
];

/// The primitive types and their `FieldType` ids (type_description_interfaces).
const PRIMITIVES: [(&str, u8); 17] = [
    ("int8", 2),
    ("uint8", 3),
    ("int16", 4),
    ("uint16", 5),
    ("int32", 6),
    ("uint32", 7),
    ("int64", 8),
    ("uint64", 9),
    ("float32", 10),
    ("float64", 11),
    ("char", 13),
    ("wchar", 14),
    ("bool", 15),
    ("byte", 16),
    ("string", 17),
    ("wstring", 18),
    ("long double", 12),
];
/// A nested type's id.
const NESTED: u8 = 1;
/// Added to an element's id for a fixed array, and for an unbounded sequence.
const ARRAY: u8 = 48;
const SEQUENCE: u8 = 144;

/// One field of a type description.
#[derive(Debug, Clone, PartialEq)]
struct Field {
    name: String,
    type_id: u8,
    capacity: u64,
    nested: String,
}

/// The fields of `def`, as type_description_interfaces/Field describes them.
fn fields(def: &MsgDef) -> Result<Vec<Field>> {
    let pkg = def.name.split('/').next().unwrap_or_default();
    let mut out = Vec::new();
    for line in lines(def) {
        let Some((ty, name)) = line.split_once(' ') else {
            bail!("{}: '{line}' is not '<type> <name>'", def.name);
        };
        let (base, suffix) = match ty.find('[') {
            Some(i) => (&ty[..i], Some(&ty[i + 1..ty.len() - 1])),
            None => (ty, None),
        };
        let (mut type_id, nested) = match PRIMITIVES.iter().find(|p| p.0 == base) {
            Some(p) => (p.1, String::new()),
            None => {
                let full = match base.split('/').collect::<Vec<_>>()[..] {
                    [p, "msg", n] | [p, n] => format!("{p}/msg/{n}"),
                    _ => format!("{pkg}/msg/{base}"),
                };
                (NESTED, full)
            }
        };
        let capacity = match suffix {
            None => 0,
            Some("") => {
                type_id += SEQUENCE;
                0
            }
            Some(n) => {
                type_id += ARRAY;
                n.parse()
                    .map_err(|_| anyhow::anyhow!("{}: bad array size in '{line}'", def.name))?
            }
        };
        out.push(Field {
            name: name.trim().to_string(),
            type_id,
            capacity,
            nested,
        });
    }
    Ok(out)
}

/// The field lines of `def`: comments and blank lines left out.
fn lines<'a>(def: &MsgDef<'a>) -> impl Iterator<Item = &'a str> {
    def.fields
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
}

/// The definitions of a `ros2msg` schema (the root's fields, then each nested type's after
/// a line of `=` and `MSG: <package>/<Type>`), the root named `name`.
pub fn defs_of_ros2msg<'a>(name: &'a str, text: &'a str) -> Vec<MsgDef<'a>> {
    let mut out = Vec::new();
    let mut rest = text;
    let mut current = name;
    loop {
        let (section, next) = match rest.find("\n===") {
            Some(i) => (&rest[..i], Some(&rest[i + 1..])),
            None => (rest, None),
        };
        out.push(MsgDef {
            name: current,
            fields: section,
        });
        let Some(next) = next else { break };
        // The separator line, then `MSG: pkg/Type`, then the fields.
        let after_sep = next.find('\n').map_or("", |i| &next[i + 1..]);
        let (header, fields) = after_sep.split_once('\n').unwrap_or((after_sep, ""));
        current = header.trim().strip_prefix("MSG: ").unwrap_or(header.trim());
        rest = fields;
    }
    out
}

/// The `ros2msg` text of `name` among `defs`, as ROS 2 bags and MCAP store it: its fields,
/// then each type it refers to after a line of `=` and `MSG: <package>/<Type>`; nested types
/// named with their package.
pub fn ros2msg(defs: &[MsgDef], name: &str) -> Result<String> {
    let mut text = render(find(defs, name)?)?;
    for r in referenced(defs, name)? {
        let short = r.replacen("/msg/", "/", 1);
        text.push_str(&format!("{}\nMSG: {short}\n", "=".repeat(80)));
        text.push_str(&render(find(defs, &r)?)?);
    }
    Ok(text)
}

/// The fields of `def`, each nested type with its package (`std_msgs/Header header`).
fn render(def: &MsgDef) -> Result<String> {
    let pkg = def.name.split('/').next().unwrap_or_default();
    let mut out = String::new();
    for line in lines(def) {
        let (ty, name) = line
            .split_once(' ')
            .ok_or_else(|| anyhow::anyhow!("{}: '{line}' is not '<type> <name>'", def.name))?;
        let base = ty.split('[').next().unwrap_or(ty);
        let primitive = PRIMITIVES.iter().any(|p| p.0 == base);
        match (primitive, base.contains('/')) {
            (false, false) => out.push_str(&format!("{pkg}/{ty} {}\n", name.trim())),
            _ => out.push_str(&format!("{ty} {}\n", name.trim())),
        }
    }
    Ok(out)
}

/// The types `name` refers to, directly or not, sorted.
fn referenced(defs: &[MsgDef], name: &str) -> Result<Vec<String>> {
    let top = fields(find(defs, name)?)?;
    let mut refs: Vec<String> = Vec::new();
    let mut queue: Vec<String> = top.iter().map(|f| f.nested.clone()).collect();
    while let Some(n) = queue.pop() {
        if n.is_empty() || refs.contains(&n) {
            continue;
        }
        queue.extend(fields(find(defs, &n)?)?.into_iter().map(|f| f.nested));
        refs.push(n);
    }
    refs.sort();
    Ok(refs)
}

/// The definition named `name` among `defs` (`pkg/msg/Type`, or `pkg/Type`).
fn find<'a, 'b>(defs: &'b [MsgDef<'a>], name: &str) -> Result<&'b MsgDef<'a>> {
    let full = |n: &str| match n.split('/').count() {
        2 => n.replacen('/', "/msg/", 1),
        _ => n.to_string(),
    };
    let want = full(name);
    match defs.iter().find(|d| full(d.name) == want) {
        Some(d) => Ok(d),
        None => bail!("no definition of {name}"),
    }
}

/// The JSON of one type description, rosidl's layout.
fn description_json(name: &str, fields: &[Field]) -> String {
    let fields: Vec<String> = fields
        .iter()
        .map(|f| {
            format!(
                "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": 0, \"nested_type_name\": \"{}\"}}}}",
                f.name, f.type_id, f.capacity, f.nested
            )
        })
        .collect();
    format!(
        "{{\"type_name\": \"{name}\", \"fields\": [{}]}}",
        fields.join(", ")
    )
}

/// The hashed form of `name`'s type description among `defs`: the type, then every type
/// it refers to, directly or not, sorted by name.
pub fn hashable_json(defs: &[MsgDef], name: &str) -> Result<String> {
    let top = fields(find(defs, name)?)?;
    let refs = referenced(defs, name)?;
    let referenced: Vec<String> = refs
        .iter()
        .map(|r| Ok(description_json(r, &fields(find(defs, r)?)?)))
        .collect::<Result<_>>()?;
    Ok(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        description_json(name, &top),
        referenced.join(", ")
    ))
}

/// The RIHS01 type hash of message `name` among `defs` (`RIHS01_<64 hex digits>`).
pub fn type_hash(defs: &[MsgDef], name: &str) -> Result<String> {
    let digest = Sha256::digest(hashable_json(defs, name)?.as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("RIHS01_{hex}"))
}

/// The DDS name of a ROS 2 type, as rmw_zenoh keys carry it: `nav_msgs/msg/Odometry` is
/// `nav_msgs::msg::dds_::Odometry_`.
pub fn dds_name(ros: &str) -> String {
    let mut parts: Vec<&str> = ros.split('/').collect();
    let last = parts.pop().unwrap_or_default();
    format!("{}::dds_::{last}_", parts.join("::"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pinned from ROS 2 itself: the hashes rmw_zenoh puts in the keys of a Jazzy system
    /// (`ros2 topic info -v` shows them; std_msgs/String's is the one of rmw_zenoh's README
    /// example of `ros2 run demo_nodes_cpp talker`).
    #[test]
    fn standard_hashes_equal_ros_2_s() {
        assert_eq!(
            type_hash(STANDARD, "std_msgs/msg/String").expect("hash"),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
    }

    /// The hashes the `rosbags` package (an independent implementation, its typestore of
    /// Jazzy) computes for every type the bridge publishes or takes:
    /// `get_typestore(Stores.ROS2_JAZZY).hash_rihs01(name)`, rosbags 0.11.9.
    #[test]
    fn standard_hashes_equal_rosbags_s() {
        for (name, want) in [
            (
                "builtin_interfaces/msg/Time",
                "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
            ),
            (
                "std_msgs/msg/Header",
                "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
            ),
            (
                "nav_msgs/msg/Odometry",
                "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
            ),
            (
                "geometry_msgs/msg/PoseStamped",
                "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
            ),
            (
                "sensor_msgs/msg/Imu",
                "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
            ),
            (
                "sensor_msgs/msg/BatteryState",
                "RIHS01_4bee5dfce981c98faa6828b868307a0a73f992ed0789f374ee96c8f840e69741",
            ),
            (
                "tf2_msgs/msg/TFMessage",
                "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
            ),
            (
                "nav_msgs/msg/Path",
                "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
            ),
            (
                "rosgraph_msgs/msg/Clock",
                "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
            ),
            (
                "rcl_interfaces/msg/Log",
                "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
            ),
        ] {
            assert_eq!(type_hash(STANDARD, name).expect("hash"), want, "{name}");
        }
    }

    /// A schema's text read back into definitions hashes as the definitions do.
    #[test]
    fn a_ros2msg_text_reads_back_to_the_same_hash() {
        for name in [
            "nav_msgs/msg/Odometry",
            "tf2_msgs/msg/TFMessage",
            "sensor_msgs/msg/BatteryState",
        ] {
            let text = ros2msg(STANDARD, name).expect("text");
            let defs = defs_of_ros2msg(name, &text);
            assert_eq!(
                type_hash(&defs, name).expect("hash"),
                type_hash(STANDARD, name).expect("hash"),
                "{name}:\n{text}"
            );
        }
        let t = ros2msg(STANDARD, "geometry_msgs/msg/PoseStamped").expect("text");
        assert!(
            t.starts_with("std_msgs/Header header\ngeometry_msgs/Pose pose\n"),
            "{t}"
        );
        assert!(t.contains("\nMSG: geometry_msgs/Point\nfloat64 x\n"), "{t}");
    }

    #[test]
    fn every_standard_type_has_a_hash_and_a_dds_name() {
        for d in STANDARD {
            let h = type_hash(STANDARD, d.name).expect("hash");
            assert_eq!(h.len(), 7 + 64, "{}", d.name);
        }
        assert_eq!(
            dds_name("nav_msgs/msg/Odometry"),
            "nav_msgs::msg::dds_::Odometry_"
        );
    }

    #[test]
    fn a_description_lists_what_it_refers_to_once_sorted() {
        let j = hashable_json(STANDARD, "geometry_msgs/msg/PoseStamped").expect("json");
        let order = [
            "\"type_name\": \"geometry_msgs/msg/PoseStamped\"",
            "\"type_name\": \"builtin_interfaces/msg/Time\"",
            "\"type_name\": \"geometry_msgs/msg/Point\"",
            "\"type_name\": \"geometry_msgs/msg/Pose\"",
            "\"type_name\": \"geometry_msgs/msg/Quaternion\"",
            "\"type_name\": \"std_msgs/msg/Header\"",
        ];
        let at: Vec<usize> = order
            .iter()
            .map(|s| j.find(s).unwrap_or_else(|| panic!("{s} not in {j}")))
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{j}");
        assert_eq!(j.matches("geometry_msgs/msg/Point\"").count(), 2, "{j}");
        // A fixed array: the element's id plus 48, its size the capacity.
        let c = hashable_json(STANDARD, "geometry_msgs/msg/PoseWithCovariance").expect("json");
        assert!(
            c.contains("{\"name\": \"covariance\", \"type\": {\"type_id\": 59, \"capacity\": 36,"),
            "{c}"
        );
    }
}
