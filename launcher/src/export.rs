//! `launcher export <recording> --rosbag2 DIR`: a recording as a ROS 2 bag (rosbag2, its
//! MCAP storage): every CDR channel as it is (the stack's own types, `flightstack/msg/*`),
//! and the views a ROS 2 user expects in ROS 2's standard types, made from them as the
//! bridge's ROS 2 side publishes them live: odometry of the estimate and of the truth, the
//! pose, the IMU, `/tf`, `/clock`, the battery, the guidance's plan and the quad-X's
//! reference as paths (`bridge::ros2::views`: the same bytes as live).
//!
//! The JSON channels of the live view's (Foxglove's scene, its own `/tf`) are left out:
//! rosbag2 holds CDR alone, and the standard views replace them. `metadata.yaml` is
//! rosbag2's version 9 (Jazzy's), each topic with its RIHS01 type hash.

use anyhow::{Context, Result, bail};
use bridge::ros2::msg::{self, STANDARD};
use bridge::ros2::views::{View, Views};
use ipc_types::{Battery, EstimatedState, Imu, Plan, Topic, Truth};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `launcher export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The recording.
    pub file: PathBuf,
    /// Write a ROS 2 bag (a directory: `metadata.yaml` and the MCAP file) here; it must not
    /// exist.
    #[arg(long)]
    pub rosbag2: PathBuf,
    /// The namespace of the standard views (default: the ROS 2 side's, `/fs_<run id>`, the
    /// run id the recording's file name).
    #[arg(long)]
    pub namespace: Option<String>,
}

/// What an export wrote: per topic, its type and count.
#[derive(Debug, serde::Serialize)]
pub struct Exported {
    /// The bag's directory.
    pub bag: String,
    /// Topic, type, messages.
    pub topics: Vec<(String, String, u64)>,
}

/// `launcher export`.
pub fn export(a: &ExportArgs) -> crate::Outcome {
    let id = a
        .file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("run")
        .to_string();
    let ns = match &a.namespace {
        Some(ns) if !scenario::is_ros2_namespace(ns) => {
            return Err(crate::Failure::BadInput(anyhow::anyhow!(
                "--namespace '{ns}' is no ROS namespace (\"/\" and names of letters, digits and _)"
            )));
        }
        Some(ns) => ns.clone(),
        None => scenario::Ros2Config {
            domain: 0,
            namespace: None,
            listen: Vec::new(),
            connect: Vec::new(),
            goals: false,
            wait_for_subscribers: false,
        }
        .namespace_of(&id),
    };
    let bytes = std::fs::read(&a.file)
        .with_context(|| format!("reading {}", a.file.display()))
        .map_err(crate::Failure::BadInput)?;
    if a.rosbag2.exists() {
        return Err(crate::Failure::BadInput(anyhow::anyhow!(
            "{} exists: a bag is written to a new directory",
            a.rosbag2.display()
        )));
    }
    let out = write_bag(&bytes, &a.rosbag2, &ns, &id).map_err(crate::Failure::RunFailed)?;
    println!("{}", serde_json::to_string(&out).unwrap_or_default());
    Ok(crate::exit::OK)
}

/// The bag of `bytes` (a recording) in `dir`, the standard views under `ns`.
pub fn write_bag(bytes: &[u8], dir: &Path, ns: &str, name: &str) -> Result<Exported> {
    let summary = mcap::Summary::read(bytes)
        .context("the recording has no summary (an unfinished file: `launcher inspect` says what it holds)")?
        .context("the recording has no summary")?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let file_name = format!("{name}.mcap");
    let file = std::fs::File::create(dir.join(&file_name))?;
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(file))?;
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    let mut meta: Vec<(u16, String, String, String)> = Vec::new();
    let no_meta = BTreeMap::new();
    for (id, c) in &summary.channels {
        let Some(s) = c.schema.as_ref() else { continue };
        if c.message_encoding != "cdr" || s.encoding != "ros2msg" {
            continue;
        }
        let text = std::str::from_utf8(&s.data).context("a schema that is not UTF-8")?;
        let defs = msg::defs_of_ros2msg(&s.name, text);
        let hash = msg::type_hash(&defs, &s.name)
            .with_context(|| format!("the type hash of {}", s.name))?;
        let schema = w.add_schema(&s.name, "ros2msg", &s.data)?;
        let ch = w.add_channel(schema, &c.topic, "cdr", &no_meta)?;
        channels.insert(*id, ch);
        meta.push((ch, c.topic.clone(), s.name.clone(), hash));
    }
    // The recorded scenario's reference, when it has one (a recording without its scenario
    // still has every other view).
    let trajectory = crate::replay::recorded_scenario(Path::new(name), bytes)
        .ok()
        .and_then(|(text, _)| scenario::Scenario::parse(Path::new("scenario.toml"), &text).ok())
        .and_then(|sc| sc.trajectory);
    let mut views = Views::new(ns, trajectory.as_ref());
    let mut view_ch: BTreeMap<View, u16> = BTreeMap::new();
    let has = |t: Topic| {
        summary
            .channels
            .values()
            .any(|c| c.topic == format!("/{}", t.path()))
    };
    for v in View::ALL {
        if !views.has(v, has) {
            continue;
        }
        let text = msg::ros2msg(STANDARD, v.ros_type())?;
        let schema = w.add_schema(v.ros_type(), "ros2msg", text.as_bytes())?;
        let ch = w.add_channel(schema, &v.topic(ns), "cdr", &no_meta)?;
        view_ch.insert(v, ch);
        meta.push((
            ch,
            v.topic(ns),
            v.ros_type().into(),
            msg::type_hash(STANDARD, v.ros_type())?,
        ));
    }
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut seq: BTreeMap<u16, u32> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    let mut put = |w: &mut mcap::Writer<_>, ch: u16, log: u64, publish: u64, data: &[u8]| {
        let s = seq.entry(ch).or_insert(0);
        *s += 1;
        *counts.entry(ch).or_insert(0) += 1;
        first = first.min(log);
        last = last.max(log);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: *s,
                log_time: log,
                publish_time: publish,
            },
            data,
        )
    };
    for message in mcap::MessageStream::new(bytes)? {
        let message = message?;
        let Some(&ch) = channels.get(&message.channel.id) else {
            continue;
        };
        let (log, publish) = (message.log_time, message.publish_time);
        put(&mut w, ch, log, publish, &message.data)?;
        let data = &message.data;
        let mut made: Vec<(View, Vec<u8>)> = Vec::new();
        match message.channel.topic.as_str() {
            "/plant/truth" => views.of_truth(&pod::<Truth>(data)?, &mut |v, b| made.push((v, b))),
            "/estimator/state" => {
                views.of_estimate(&pod::<EstimatedState>(data)?, &mut |v, b| made.push((v, b)))
            }
            "/plant/imu" => made.push((View::Imu, views.of_imu(&pod::<Imu>(data)?))),
            "/plant/battery" => {
                made.push((View::Battery, views.of_battery(&pod::<Battery>(data)?)))
            }
            "/guidance/plan" => made.push((View::Plan, views.of_plan(&pod::<Plan>(data)?))),
            _ => {}
        }
        for (v, b) in made {
            if let Some(&c) = view_ch.get(&v) {
                put(&mut w, c, log, publish, &b)?;
            }
        }
    }
    w.finish()?;
    drop(w);
    if first == u64::MAX {
        first = 0;
    }
    let total: u64 = counts.values().sum();
    let topics: Vec<serde_json::Value> = meta
        .iter()
        .map(|(ch, topic, ty, hash)| {
            serde_json::json!({
                "topic_metadata": {
                    "name": topic,
                    "type": ty,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [],
                    "type_description_hash": hash,
                },
                "message_count": counts.get(ch).copied().unwrap_or(0),
            })
        })
        .collect();
    let duration = last.saturating_sub(first);
    let info = serde_json::json!({
        "rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "relative_file_paths": [file_name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": first},
            "message_count": total,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "files": [{
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": first},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }],
            "custom_data": {},
            "ros_distro": "jazzy",
        }
    });
    // JSON is YAML (its flow style): rosbag2's and rosbags' readers take it as it is.
    std::fs::write(
        dir.join("metadata.yaml"),
        serde_json::to_string_pretty(&info)?,
    )?;
    if meta.is_empty() {
        bail!(
            "the recording has no CDR channel (recorded with --encoding json?): nothing for a ROS 2 bag"
        );
    }
    Ok(Exported {
        bag: dir.display().to_string(),
        topics: meta
            .iter()
            .map(|(ch, t, ty, _)| (t.clone(), ty.clone(), counts.get(ch).copied().unwrap_or(0)))
            .collect(),
    })
}

/// A wire type from its CDR bytes (the encapsulation header, then the struct's bytes).
fn pod<T: bytemuck::Pod>(data: &[u8]) -> Result<T> {
    let body = data.get(4..4 + size_of::<T>()).with_context(|| {
        format!(
            "a message of {} bytes, not {}",
            data.len(),
            4 + size_of::<T>()
        )
    })?;
    Ok(bytemuck::pod_read_unaligned(body))
}
