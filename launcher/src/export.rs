//! `launcher export <recording> --rosbag2 DIR`: a recording as a ROS 2 bag (rosbag2, its
//! MCAP storage): every CDR channel as it is (the stack's own types, `flightstack/msg/*`),
//! and the views a ROS 2 user expects in ROS 2's standard types, made from them as the
//! bridge's ROS 2 side publishes them live: odometry of the estimate and of the truth, the
//! pose, the IMU, `/tf`, `/clock`, the battery, the guidance's plan as a path.
//!
//! The JSON channels of the live view's (Foxglove's scene, its own `/tf`) are left out:
//! rosbag2 holds CDR alone, and the standard views replace them. `metadata.yaml` is
//! rosbag2's version 9 (Jazzy's), each topic with its RIHS01 type hash.

use anyhow::{Context, Result, bail};
use bridge::ros2::messages as m;
use bridge::ros2::msg::{self, STANDARD};
use ipc_types::{Battery, EstimatedState, Imu, Plan, Truth};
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

/// A standard view's channel: its topic and type.
struct View {
    topic: String,
    ros_type: &'static str,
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
    let body = format!("{}/base_link", ns.trim_start_matches('/'));
    let views = [
        ("odom", format!("{ns}/odom"), "nav_msgs/msg/Odometry"),
        (
            "truth_odom",
            format!("{ns}/truth/odom"),
            "nav_msgs/msg/Odometry",
        ),
        (
            "pose",
            format!("{ns}/pose"),
            "geometry_msgs/msg/PoseStamped",
        ),
        ("imu", format!("{ns}/imu"), "sensor_msgs/msg/Imu"),
        ("tf", "/tf".into(), "tf2_msgs/msg/TFMessage"),
        ("clock", "/clock".into(), "rosgraph_msgs/msg/Clock"),
        (
            "battery",
            format!("{ns}/battery"),
            "sensor_msgs/msg/BatteryState",
        ),
        ("plan", format!("{ns}/plan"), "nav_msgs/msg/Path"),
    ];
    let mut view_ch: BTreeMap<&str, u16> = BTreeMap::new();
    let has = |topic: &str| summary.channels.values().any(|c| c.topic == topic);
    for (key, topic, ros_type) in &views {
        let source = match *key {
            "odom" | "pose" | "tf" => "/estimator/state",
            "truth_odom" | "clock" => "/plant/truth",
            "imu" => "/plant/imu",
            "battery" => "/plant/battery",
            _ => "/guidance/plan",
        };
        if !has(source) {
            continue;
        }
        let v = View {
            topic: topic.clone(),
            ros_type,
        };
        let text = msg::ros2msg(STANDARD, v.ros_type)?;
        let schema = w.add_schema(v.ros_type, "ros2msg", text.as_bytes())?;
        let ch = w.add_channel(schema, &v.topic, "cdr", &no_meta)?;
        view_ch.insert(key, ch);
        meta.push((
            ch,
            v.topic,
            v.ros_type.into(),
            msg::type_hash(STANDARD, v.ros_type)?,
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
        let view = |k: &str| view_ch.get(k).copied();
        match message.channel.topic.as_str() {
            "/plant/truth" => {
                let t: Truth = pod(data)?;
                let ns_t = t.header.sim_time_ns;
                let o = m::Odometry {
                    sim_ns: ns_t,
                    pos: t.pos_g_m,
                    quat: t.quat_gb,
                    vel_g: t.vel_g_mps,
                    omega_b: t.omega_b_radps,
                    pose_var: [0.0; 6],
                    twist_var: [0.0; 6],
                };
                if let Some(c) = view("truth_odom") {
                    put(
                        &mut w,
                        c,
                        log,
                        publish,
                        &m::odometry(&o, bridge_map(), &body),
                    )?;
                }
                if let Some(c) = view("clock") {
                    put(&mut w, c, log, publish, &m::clock(ns_t))?;
                }
            }
            "/estimator/state" => {
                let e: EstimatedState = pod(data)?;
                let t = e.header.sim_time_ns;
                let pos = [e.x[0], e.x[1], e.x[2]];
                let v = e.variance;
                let o = m::Odometry {
                    sim_ns: t,
                    pos,
                    quat: e.quat_gb,
                    vel_g: [e.x[6], e.x[7], e.x[8]],
                    omega_b: [e.x[9], e.x[10], e.x[11]],
                    pose_var: [v[0], v[1], v[2], v[3], v[4], v[5]],
                    twist_var: [v[6], v[7], v[8], v[9], v[10], v[11]],
                };
                if let Some(c) = view("odom") {
                    put(
                        &mut w,
                        c,
                        log,
                        publish,
                        &m::odometry(&o, bridge_map(), &body),
                    )?;
                }
                if let Some(c) = view("pose") {
                    put(
                        &mut w,
                        c,
                        log,
                        publish,
                        &m::pose_stamped(t, bridge_map(), pos, e.quat_gb),
                    )?;
                }
                if let Some(c) = view("tf") {
                    put(
                        &mut w,
                        c,
                        log,
                        publish,
                        &m::tf(t, bridge_map(), &body, pos, e.quat_gb),
                    )?;
                }
            }
            "/plant/imu" => {
                let i: Imu = pod(data)?;
                if let Some(c) = view("imu") {
                    let b = m::imu(i.header.sim_time_ns, &body, i.gyro_radps, i.accel_mps2);
                    put(&mut w, c, log, publish, &b)?;
                }
            }
            "/plant/battery" => {
                let b: Battery = pod(data)?;
                if let Some(c) = view("battery") {
                    let bytes = m::battery(b.header.sim_time_ns, &body, b.voltage_v, b.current_a);
                    put(&mut w, c, log, publish, &bytes)?;
                }
            }
            "/guidance/plan" => {
                let p: Plan = pod(data)?;
                if let Some(c) = view("plan") {
                    let poses = m::plan_poses(&p);
                    put(
                        &mut w,
                        c,
                        log,
                        publish,
                        &m::path(p.header.sim_time_ns, bridge_map(), &poses),
                    )?;
                }
            }
            _ => {}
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

/// The ground frame of the standard views.
fn bridge_map() -> &'static str {
    m::MAP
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
