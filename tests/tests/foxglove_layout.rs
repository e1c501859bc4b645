//! The shipped Foxglove layout (`foxglove/flightstack.json`) shows what the recordings hold:
//! every topic it names is a channel of a tilt-quad or a quad-x recording (the 3D view's
//! scene topics, the plots' message paths, the events table), and every message path
//! resolves to a number in that channel's messages, as Foxglove decodes them (ROS 2
//! flattens arrays of arrays).

use e2e::workspace;
use serde_json::Value;
use std::collections::BTreeMap;

/// Each channel's first message, decoded as Foxglove sees it (null: none in the flight).
fn first_messages(bytes: &[u8], into: &mut BTreeMap<String, Value>) {
    let summary = mcap::Summary::read(bytes)
        .expect("a summary")
        .expect("a finished file");
    for c in summary.channels.values() {
        into.entry(c.topic.clone()).or_insert(Value::Null);
    }
    for m in mcap::MessageStream::new(bytes).expect("MCAP") {
        let m = m.expect("a message");
        if !into[&m.channel.topic].is_null() {
            continue;
        }
        let v = recorder::read::to_json(&m).expect("decoded");
        into.insert(m.channel.topic.clone(), e2e::ros2_flat(&v));
    }
}

/// `/topic.a.b[2]` split into the topic and its field path.
fn split(path: &str) -> (&str, Vec<(String, Option<usize>)>) {
    let dot = path.find('.').unwrap_or(path.len());
    let fields = path[dot..]
        .split('.')
        .filter(|f| !f.is_empty())
        .map(|f| match f.split_once('[') {
            Some((name, idx)) => (
                name.to_string(),
                Some(idx.trim_end_matches(']').parse().expect("an index")),
            ),
            None => (f.to_string(), None),
        })
        .collect();
    (&path[..dot], fields)
}

#[test]
fn every_path_of_the_shipped_layout_resolves_in_a_recording() {
    let text = std::fs::read_to_string(workspace().join("foxglove/flightstack.json"))
        .expect("foxglove/flightstack.json");
    let layout: Value = serde_json::from_str(&text).expect("the layout is JSON");
    let mut first = BTreeMap::new();
    // A tilt-quad on its sensors, a quad-x, and a flight with events (a fault's).
    for file in [
        "paper-a-sensors.toml",
        "quadx-hover.toml",
        "faults/kill-guidance.toml",
    ] {
        first_messages(&e2e::flight(file, &[]).mcap(), &mut first);
    }
    let config = layout["configById"].as_object().expect("configById");
    // The scenes of the 3D view and the events table: channels.
    let scenes = config["3D!vehicle"]["topics"]
        .as_object()
        .expect("3D topics");
    let mut topics: Vec<&str> = scenes.keys().map(String::as_str).collect();
    topics.push(config["Table!events"]["topicPath"].as_str().expect("table"));
    for t in topics {
        assert!(
            first.get(t).is_some_and(|m| !m.is_null()),
            "{t} is no channel with a message: {:?}",
            first.keys()
        );
    }
    // The derived paths are drawn: each scene's first update has a line of points.
    for t in ["/plan/path", "/reference/path"] {
        let points = first[t]["entities"][0]["lines"][0]["points"]
            .as_array()
            .map_or(0, Vec::len);
        assert!(points >= 2, "{t}: {} has no line to draw", first[t]);
    }
    // Every message path of the plots and state transitions: a number.
    let mut n = 0;
    for (panel, c) in config {
        for p in c["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().expect("a path");
            let (topic, fields) = split(path);
            if topic.starts_with("/studio_script/") {
                // The layout's own user script: its inputs must be channels.
                continue;
            }
            let mut v = first
                .get(topic)
                .unwrap_or_else(|| panic!("{panel}: {topic} is no channel"));
            for (name, idx) in &fields {
                v = &v[name.as_str()];
                if let Some(k) = idx {
                    v = &v[*k];
                }
            }
            assert!(v.is_number(), "{panel}: {path} is {v}, not a number");
            n += 1;
        }
    }
    assert!(n >= 20, "{n} paths");
    let script = layout["userNodes"]["estimation-error"]["sourceCode"]
        .as_str()
        .expect("the user script");
    for input in ["/estimator/state", "/plant/truth"] {
        assert!(
            script.contains(input) && first.contains_key(input),
            "{input}"
        );
    }
}
