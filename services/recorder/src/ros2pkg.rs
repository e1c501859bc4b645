//! The ROS 2 message package of the wire types, `ros2/flightstack/`: one `msg/<Type>.msg` a
//! type (every topic's and every type nested in one), `package.xml` and `CMakeLists.txt`,
//! generated from `ipc-types` as the recordings' schemas are ([`crate::schema`]), so a ROS 2
//! user who builds the package (`colcon build`) can echo every topic of a run or a bag.

use crate::schema::{ROS2_PACKAGE, ros2msg_types};
use ipc_types::{Payload, Topic, TopicVisitor};
use std::collections::BTreeMap;

/// A note at the top of each generated file.
const GENERATED: &str = "Generated from ipc-types by `launcher ros2-package`: do not edit.";

/// The package's files: each one's path inside the package and its text.
pub fn files() -> Result<Vec<(String, String)>, String> {
    struct V(BTreeMap<String, String>);
    impl TopicVisitor for V {
        type Error = String;
        fn visit<T: Payload>(&mut self, _: Topic) -> Result<(), String> {
            for (name, fields) in ros2msg_types::<T>()?.1 {
                self.0.insert(name, fields);
            }
            Ok(())
        }
    }
    let mut v = V(BTreeMap::new());
    ipc_types::visit_topics(&mut v)?;
    let mut out: Vec<(String, String)> =
        v.0.iter()
            .map(|(name, fields)| {
                (
                    format!("msg/{name}.msg"),
                    format!("# {GENERATED}\n\n{fields}"),
                )
            })
            .collect();
    let msgs: Vec<String> = v.0.keys().map(|n| format!("  \"msg/{n}.msg\"")).collect();
    out.push((
        "CMakeLists.txt".into(),
        format!(
            "# {GENERATED}\ncmake_minimum_required(VERSION 3.8)\nproject({ROS2_PACKAGE})\n\n\
             find_package(ament_cmake REQUIRED)\nfind_package(rosidl_default_generators REQUIRED)\n\n\
             rosidl_generate_interfaces(${{PROJECT_NAME}}\n{}\n)\n\n\
             ament_export_dependencies(rosidl_default_runtime)\nament_package()\n",
            msgs.join("\n")
        ),
    ));
    out.push((
        "package.xml".into(),
        format!(
            "<?xml version=\"1.0\"?>\n<!-- {GENERATED} -->\n<package format=\"3\">\n  \
             <name>{ROS2_PACKAGE}</name>\n  <version>{}</version>\n  \
             <description>The wire types of flightstack's topics: what its runs publish, its \
             recordings and ROS 2 bags hold.</description>\n  \
             <maintainer email=\"flightstack@example.org\">flightstack</maintainer>\n  \
             <license>Apache-2.0 OR MIT</license>\n\n  \
             <buildtool_depend>ament_cmake</buildtool_depend>\n  \
             <buildtool_depend>rosidl_default_generators</buildtool_depend>\n  \
             <exec_depend>rosidl_default_runtime</exec_depend>\n  \
             <member_of_group>rosidl_interface_packages</member_of_group>\n\n  \
             <export>\n    <build_type>ament_cmake</build_type>\n  </export>\n</package>\n",
            env!("CARGO_PKG_VERSION")
        ),
    ));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_s_type_has_a_msg_file_and_the_cmake_lists_each() {
        let f = files().expect("files");
        let cmake = &f
            .iter()
            .find(|(p, _)| p == "CMakeLists.txt")
            .expect("cmake")
            .1;
        for name in [
            "Truth",
            "EstimatedState",
            "Header",
            "Plan",
            "Health",
            "Request",
        ] {
            let path = format!("msg/{name}.msg");
            assert!(f.iter().any(|(p, _)| *p == path), "{path}");
            assert!(cmake.contains(&format!("\"{path}\"")), "{cmake}");
        }
        let truth = &f
            .iter()
            .find(|(p, _)| p == "msg/Truth.msg")
            .expect("Truth")
            .1;
        assert!(
            truth.contains("\nflightstack/Header header\nfloat64[3] pos_g_m\n"),
            "{truth}"
        );
    }
}
