//! `[bridge]`: the Zenoh endpoints and the topics a run exports and imports.

use crate::check::Checker;
use crate::raw::{self};
use crate::{ScenarioError, ServiceId, VehicleConfig};

/// Whether `ep` has the form of a Zenoh endpoint, `<protocol>/<address>`
/// (`tcp/192.168.1.2:7447`). Zenoh itself says whether it can open it.
pub fn is_zenoh_endpoint(ep: &str) -> bool {
    ep.split_once('/')
        .is_some_and(|(proto, addr)| !proto.is_empty() && !addr.is_empty())
}

/// `[bridge]`: topics of the table (`all`: every topic the run has, but the recorder's,
/// the bridge's and the MAVLink endpoint's own), each carried one way, on endpoints of Zenoh's
/// `<protocol>/<address>` form.
pub(super) fn bridge(
    c: &Checker,
    b: raw::RawBridge,
    vehicle: &VehicleConfig,
    guidance: bool,
) -> Result<crate::BridgeConfig, ScenarioError> {
    use ipc_types::Topic;
    let topics = |key: &str, list: &[String]| -> Result<Vec<Topic>, ScenarioError> {
        let mut out = Vec::new();
        for (i, name) in list.iter().enumerate() {
            if name == "all" {
                out.extend(
                    Topic::ALL
                        .into_iter()
                        .chain(ServiceId::ALL.map(Topic::Health))
                        .filter(|&t| {
                            vehicle.has_topic(t)
                                && (guidance
                                    || !matches!(
                                        t,
                                        Topic::GuidancePlan | Topic::Health(ServiceId::Guidance)
                                    ))
                                && !t.is_ground_link()
                                && !matches!(
                                    t,
                                    Topic::Health(ServiceId::Recorder | ServiceId::Bridge)
                                )
                        }),
                );
                continue;
            }
            let t = Topic::from_path(name).ok_or_else(|| {
                c.fail(
                    &format!("bridge.{key}[{i}]"),
                    format!(
                        "'{name}' is no topic of the stack (\"all\", or one of: {})",
                        Topic::paths_list()
                    ),
                )
            })?;
            if !vehicle.has_topic(t) {
                return Err(c.fail(
                    &format!("bridge.{key}[{i}]"),
                    format!("a {} has no {name}", vehicle.kind().name()),
                ));
            }
            out.push(t);
        }
        let mut once = Vec::new();
        for t in out {
            if !once.contains(&t) {
                once.push(t);
            }
        }
        Ok(once)
    };
    // `export = ["all"]` leaves out what is imported; a topic named in both is refused.
    let import = topics("import", &b.import)?;
    let export: Vec<Topic> = topics("export", &b.export)?
        .into_iter()
        .filter(|t| !import.contains(t))
        .collect();
    if let Some(t) = import.iter().find(|t| b.export.contains(&t.path())) {
        return Err(c.fail(
            "bridge.import",
            format!("{} is exported too: a topic goes one way", t.path()),
        ));
    }
    for (key, list) in [("listen", &b.listen), ("connect", &b.connect)] {
        for (i, ep) in list.iter().enumerate() {
            if !is_zenoh_endpoint(ep) {
                return Err(c.fail(
                    &format!("bridge.{key}[{i}]"),
                    format!("'{ep}' is not a Zenoh endpoint (<protocol>/<address>, \"tcp/192.168.1.2:7447\")"),
                ));
            }
        }
    }
    if b.wait_for_subscribers && export.is_empty() {
        return Err(c.fail(
            "bridge.wait-for-subscribers",
            "waits for subscribers of exported topics, and the bridge exports none",
        ));
    }
    let ros2 = b.ros2.map(|r| ros2(c, r)).transpose()?;
    Ok(crate::BridgeConfig {
        export,
        import,
        listen: b.listen,
        connect: b.connect,
        wait_for_subscribers: b.wait_for_subscribers,
        ros2,
    })
}

/// `[bridge.ros2]`: a domain of ROS 2's range, a ROS namespace, Zenoh endpoints.
fn ros2(c: &Checker, r: raw::RawRos2) -> Result<crate::Ros2Config, ScenarioError> {
    let domain = r.domain.unwrap_or(0);
    if domain > 232 {
        return Err(c.fail(
            "bridge.ros2.domain",
            format!("{domain} is no ROS domain id (0 to 232)"),
        ));
    }
    if let Some(ns) = &r.namespace
        && !crate::run::is_ros2_namespace(ns)
    {
        return Err(c.fail(
            "bridge.ros2.namespace",
            format!("'{ns}' is no ROS namespace (\"/\" and names of letters, digits and _, as \"/quad1\")"),
        ));
    }
    if r.listen.is_some() && !r.connect.is_empty() {
        return Err(c.fail(
            "bridge.ros2.connect",
            "the bridge is the graph's router (listen) or a peer of one (connect), not both",
        ));
    }
    let listen = match (&r.listen, r.connect.is_empty()) {
        (Some(l), _) => l.clone(),
        (None, true) => vec!["tcp/127.0.0.1:7447".to_string()],
        (None, false) => Vec::new(),
    };
    for (key, list) in [("listen", &listen), ("connect", &r.connect)] {
        for (i, ep) in list.iter().enumerate() {
            if !is_zenoh_endpoint(ep) {
                return Err(c.fail(
                    &format!("bridge.ros2.{key}[{i}]"),
                    format!("'{ep}' is not a Zenoh endpoint (<protocol>/<address>, \"tcp/127.0.0.1:7447\")"),
                ));
            }
        }
    }
    if listen.is_empty() && r.connect.is_empty() {
        return Err(c.fail(
            "bridge.ros2.listen",
            "no endpoint to listen on or connect to",
        ));
    }
    Ok(crate::Ros2Config {
        domain,
        namespace: r.namespace,
        listen,
        connect: r.connect,
        goals: r.goals.unwrap_or(true),
        wait_for_subscribers: r.wait_for_subscribers,
    })
}
