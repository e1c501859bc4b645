//! The run as a ROS 2 node (`flightstack`, in the run's namespace) on a graph of rmw_zenoh:
//! its topics published in ROS 2's standard types, goals taken from ROS 2 and passed to the
//! commander as the requests of source `ros2`.

use super::graph::{self, Node};
use super::messages as m;
use super::msg::{STANDARD, dds_name, type_hash};
use super::views::{View, Views};
use crate::report::{GoalRefusal, Ros2Report, Ros2Topic};
use anyhow::{Context, Result};
use ipc_types::{
    Battery, Decision, EstimatedState, Imu, Plan, Request, Topic, Truth, command_source,
    mission_action, refusal, request_kind,
};
use runtime::{Bus, Delivery, Pub, Sub};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::{Sample, SampleKind};

/// The node's name.
pub const NODE: &str = "flightstack";
pub use super::messages::MAP;
/// How often the link to ROS 2 is said alive to the commander while a ROS 2 node is there.
const ALIVE_PERIOD: Duration = Duration::from_millis(100);

/// One ROS 2 topic the node publishes.
struct Out {
    name: String,
    ros_type: &'static str,
    hash: String,
    publisher: Publisher<'static>,
    gid: [u8; 16],
    seq: i64,
}

impl Out {
    fn put(&mut self, bytes: Vec<u8>) -> Result<()> {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        self.seq += 1;
        self.publisher
            .put(bytes)
            .attachment(graph::attachment(self.seq, now, &self.gid))
            .wait()
            .map_err(|e| anyhow::anyhow!("publishing {}: {e}", self.name))
    }
}

/// The topics an inbound sample may come on.
#[derive(Clone, Copy, PartialEq)]
enum Inbound {
    Goal,
    Waypoints,
}

/// The ROS 2 node of a run.
pub struct Ros2Node {
    session: zenoh::Session,
    report: Ros2Report,
    views: Views,
    outs: Vec<Out>,
    /// The index in `outs` of each view the run has, and of `/rosout`.
    view_out: std::collections::BTreeMap<View, usize>,
    clock: usize,
    rosout: usize,
    _tokens: Vec<LivelinessToken>,
    truth: Sub<Truth>,
    estimate: Sub<EstimatedState>,
    imu: Sub<Imu>,
    battery: Option<Sub<Battery>>,
    plan: Option<Sub<Plan>>,
    decisions: Sub<Decision>,
    inbound: Vec<(
        Inbound,
        String,
        String,
        Subscriber<FifoChannelHandler<Sample>>,
    )>,
    graph: Subscriber<FifoChannelHandler<Sample>>,
    /// Other ROS 2 nodes alive on the domain (their tokens).
    nodes: std::collections::BTreeSet<String>,
    requests: Pub<Request>,
    request_seq: u32,
    last_alive: Option<Instant>,
    /// The newest simulated time seen (ns).
    clock_ns: u64,
    newest: Option<EstimatedState>,
    /// The session's id (its own node tokens are not another node).
    zid: String,
}

impl Ros2Node {
    /// The node of run `run_id` of scenario `sc` on `bus`, as `cfg` says. In lockstep a put
    /// waits for a slow subscriber (congestion control `Block`: nothing is lost, and
    /// simulated time follows the slowest, as the flightstack link's exports do); in
    /// realtime it is dropped rather than hold the run.
    pub fn open(
        bus: &Bus,
        run_id: &str,
        cfg: &scenario::Ros2Config,
        sc: &scenario::Scenario,
    ) -> Result<Self> {
        let congestion = match sc.mode {
            scenario::TimeMode::Lockstep => zenoh::qos::CongestionControl::Block,
            scenario::TimeMode::Realtime => zenoh::qos::CongestionControl::Drop,
        };
        let battery = sc.vehicle.has_topic(Topic::PlantBattery);
        let plan = sc.guidance.is_some();
        let has = |t: Topic| match t {
            Topic::PlantBattery => battery,
            Topic::GuidancePlan => plan,
            _ => true,
        };
        let ns = cfg.namespace_of(run_id);
        let views = Views::new(&ns, sc.trajectory.as_ref());
        let session = open_session(cfg)?;
        let zid = session.zid().to_string();
        let node = Node {
            domain: cfg.domain,
            zid: &zid,
            id: 0,
            ns: &ns,
            name: NODE,
        };
        let liveliness = session.liveliness();
        let mut tokens = vec![
            liveliness
                .declare_token(node.token())
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring the node's token: {e}"))?,
        ];
        let mut report = Ros2Report {
            domain: cfg.domain,
            namespace: ns.clone(),
            listen: cfg.listen.clone(),
            connect: cfg.connect.clone(),
            ..Ros2Report::default()
        };
        let mut outs: Vec<Out> = Vec::new();
        let mut entity = 0u32;
        let mut add = |name: String, ros_type: &'static str| -> Result<usize> {
            entity += 1;
            let hash = type_hash(STANDARD, ros_type)?;
            let dds = dds_name(ros_type);
            tokens.push(
                liveliness
                    .declare_token(node.endpoint_token(entity, true, &name, &dds, &hash))
                    .wait()
                    .map_err(|e| anyhow::anyhow!("declaring {name}'s token: {e}"))?,
            );
            let publisher = session
                .declare_publisher(graph::topic_key(cfg.domain, &name, &dds, &hash))
                .congestion_control(congestion)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring {name}: {e}"))?;
            let mut gid = [0u8; 16];
            let z = zid.as_bytes();
            for (i, g) in gid.iter_mut().enumerate() {
                *g = z.get(i).copied().unwrap_or(0) ^ (entity as u8).wrapping_mul(31);
            }
            outs.push(Out {
                name,
                ros_type,
                hash,
                publisher,
                gid,
                seq: 0,
            });
            Ok(outs.len() - 1)
        };
        let mut view_out = std::collections::BTreeMap::new();
        for v in View::ALL {
            if views.has(v, has) {
                view_out.insert(v, add(v.topic(&ns), v.ros_type())?);
            }
        }
        let clock = view_out[&View::Clock];
        let rosout = add("/rosout".into(), "rcl_interfaces/msg/Log")?;
        let mut inbound = Vec::new();
        if cfg.goals {
            for (kind, name, ros_type) in [
                (
                    Inbound::Goal,
                    format!("{ns}/goal_pose"),
                    "geometry_msgs/msg/PoseStamped",
                ),
                (
                    Inbound::Waypoints,
                    format!("{ns}/waypoints"),
                    "nav_msgs/msg/Path",
                ),
            ] {
                entity += 1;
                let hash = type_hash(STANDARD, ros_type)?;
                let dds = dds_name(ros_type);
                tokens.push(
                    liveliness
                        .declare_token(node.endpoint_token(entity, false, &name, &dds, &hash))
                        .wait()
                        .map_err(|e| anyhow::anyhow!("declaring {name}'s token: {e}"))?,
                );
                // Every type on the topic's name: another type is refused, and said.
                let sub = session
                    .declare_subscriber(format!(
                        "{}/{}/*/*",
                        cfg.domain,
                        name.trim_start_matches('/')
                    ))
                    .wait()
                    .map_err(|e| anyhow::anyhow!("subscribing to {name}: {e}"))?;
                report.topics.push(Ros2Topic {
                    name: name.clone(),
                    ros_type: ros_type.into(),
                    type_hash: hash.clone(),
                    direction: "subscribe".into(),
                    count: 0,
                });
                inbound.push((kind, format!("{dds}/{hash}"), name, sub));
            }
        }
        let graph = liveliness
            .declare_subscriber(format!("{}/{}/**", graph::ADMIN, cfg.domain))
            .history(true)
            .wait()
            .map_err(|e| anyhow::anyhow!("watching the ROS 2 graph: {e}"))?;
        Ok(Self {
            session,
            report,
            views,
            outs,
            view_out,
            clock,
            rosout,
            _tokens: tokens,
            truth: bus.subscriber(Topic::PlantTruth)?,
            estimate: bus.subscriber_unwoken(Topic::EstimatorState)?,
            imu: bus.subscriber_unwoken(Topic::PlantImu)?,
            battery: battery
                .then(|| bus.subscriber_unwoken(Topic::PlantBattery))
                .transpose()?,
            plan: plan
                .then(|| bus.subscriber_unwoken(Topic::GuidancePlan))
                .transpose()?,
            decisions: bus.subscriber_unwoken(Topic::CommanderDecision)?,
            inbound,
            graph,
            nodes: Default::default(),
            requests: bus.publisher(Topic::CommanderRequest, Delivery::BestEffort)?,
            request_seq: 0,
            last_alive: None,
            clock_ns: 0,
            newest: None,
            zid,
        })
    }

    /// Waits for the plant's next tick, at most `timeout`.
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        Ok(self.truth.wait(timeout)?)
    }

    /// Whether `/clock` has a subscriber on the graph.
    pub fn clock_matched(&self) -> bool {
        self.outs[self.clock]
            .publisher
            .matching_status()
            .wait()
            .is_ok_and(|m| m.matching())
    }

    /// The newest simulated time seen (ns).
    pub fn clock_ns(&self) -> u64 {
        self.clock_ns
    }

    /// Publishes what the run published since the last call, takes what ROS 2 sent.
    pub fn pump(&mut self) -> Result<()> {
        self.watch_graph();
        // Each view's bytes, put on its topic (a view the run lacks is never made).
        let mut made: Vec<(View, Vec<u8>)> = Vec::new();
        while let Some(t) = self.truth.try_recv()? {
            self.clock_ns = self.clock_ns.max(t.header.sim_time_ns);
            self.views.of_truth(&t, &mut |v, b| made.push((v, b)));
            self.put_views(&mut made)?;
        }
        while let Some(e) = self.estimate.try_recv()? {
            self.views.of_estimate(&e, &mut |v, b| made.push((v, b)));
            self.put_views(&mut made)?;
            self.newest = Some(e);
        }
        while let Some(i) = self.imu.try_recv()? {
            made.push((View::Imu, self.views.of_imu(&i)));
            self.put_views(&mut made)?;
        }
        if let Some(sub) = &self.battery {
            while let Some(b) = sub.try_recv()? {
                made.push((View::Battery, self.views.of_battery(&b)));
            }
        }
        if let Some(sub) = &self.plan {
            while let Some(p) = sub.try_recv()? {
                made.push((View::Plan, self.views.of_plan(&p)));
            }
        }
        self.put_views(&mut made)?;
        while let Some(d) = self.decisions.try_recv()? {
            if d.source != command_source::ROS2 {
                continue;
            }
            let reason = refusal::TEXTS
                .get(d.refusal as usize)
                .copied()
                .unwrap_or("refused");
            let kind = request_kind::NAMES
                .get(d.kind as usize)
                .copied()
                .unwrap_or("?");
            let (level, text) = match d.refusal {
                refusal::NONE => (LOG_INFO, format!("{kind} accepted")),
                _ => (LOG_WARN, format!("{kind} refused: {reason}")),
            };
            self.log(level, &text)?;
            self.report.decisions.push(GoalRefusal {
                t_s: d.header.sim_time_ns as f64 * 1e-9,
                topic: kind.into(),
                reason: reason.into(),
            });
        }
        let mut samples = Vec::new();
        for (kind, want, name, sub) in &self.inbound {
            while let Ok(Some(s)) = sub.try_recv() {
                samples.push((*kind, want.clone(), name.clone(), s));
            }
        }
        for (kind, want, name, s) in samples {
            self.take(kind, &want, &name, &s)?;
        }
        if !self.nodes.is_empty() && self.last_alive.is_none_or(|t| t.elapsed() >= ALIVE_PERIOD) {
            self.ask(request_kind::LINK_ALIVE, [0.0; 7])?;
            self.last_alive = Some(Instant::now());
        }
        Ok(())
    }

    /// Puts each view of `made` on its topic, in order, and empties it.
    fn put_views(&mut self, made: &mut Vec<(View, Vec<u8>)>) -> Result<()> {
        for (v, bytes) in made.drain(..) {
            if let Some(&k) = self.view_out.get(&v) {
                self.outs[k].put(bytes)?;
            }
        }
        Ok(())
    }

    /// The other ROS 2 nodes of the domain, from the graph's tokens.
    fn watch_graph(&mut self) {
        while let Ok(Some(s)) = self.graph.try_recv() {
            let key = s.key_expr().as_str().to_string();
            let Some((kind, zid, _)) = graph::parse_token(&key) else {
                continue;
            };
            if kind != "NN" || zid == self.zid {
                continue;
            }
            match s.kind() {
                SampleKind::Put => {
                    self.nodes.insert(key);
                }
                SampleKind::Delete => {
                    self.nodes.remove(&key);
                }
            }
        }
    }

    /// A sample of an inbound topic: checked, then passed to the commander.
    fn take(&mut self, kind: Inbound, want: &str, name: &str, s: &Sample) -> Result<()> {
        // `<domain>/<topic>/<DDS type>/<hash>`: the type and hash are the last two parts.
        let mut parts = s.key_expr().as_str().rsplitn(3, '/');
        let (hash, dds) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        let got = format!("{dds}/{hash}");
        let bytes = s.payload().to_bytes();
        let goals = if got != want {
            Err(format!("another type, {got} (it takes {want})"))
        } else {
            match kind {
                Inbound::Goal => m::read_goal(&bytes)
                    .map(|g| vec![g])
                    .map_err(|e| format!("not a PoseStamped: {e}")),
                Inbound::Waypoints => match m::read_path(&bytes) {
                    Ok((_, poses)) if poses.is_empty() => Err("a path of no pose".into()),
                    Ok((frame, _)) if frame != MAP && !frame.is_empty() => Err(format!(
                        "the path is in frame '{frame}': goals are in '{MAP}'"
                    )),
                    Ok((_, poses)) => Ok(poses),
                    Err(e) => Err(format!("not a Path: {e}")),
                },
            }
        };
        // A goal on a panel's ground plane (z = 0: RViz's "2D Goal Pose") is flown at the
        // altitude of the moment.
        let now_z = self.newest.map(|e| e.x[2]);
        let checked = goals.and_then(|g| {
            g.iter()
                .map(|g| {
                    m::check_goal(g).map(|yaw| {
                        let z = match g.pos[2] {
                            0.0 => now_z.unwrap_or(0.0),
                            z => z,
                        };
                        ([g.pos[0], g.pos[1], z], yaw)
                    })
                })
                .collect::<Result<Vec<_>, String>>()
        });
        match checked {
            Err(reason) => {
                tracing::warn!("bridge: ROS 2 goal on {name} refused: {reason}");
                self.log(LOG_WARN, &format!("goal on {name} refused: {reason}"))?;
                self.report.goals_refused.push(GoalRefusal {
                    t_s: self.clock_ns as f64 * 1e-9,
                    topic: name.into(),
                    reason,
                });
            }
            Ok(goals) => {
                if let Some(t) = self.report.topics.iter_mut().find(|t| t.name == name) {
                    t.count += 1;
                }
                self.report.goals_passed += goals.len() as u64;
                match kind {
                    Inbound::Goal => {
                        let (p, yaw) = goals[0];
                        let nan = f64::NAN;
                        self.ask(request_kind::GOTO, [p[0], p[1], p[2], yaw, nan, nan, nan])?;
                    }
                    Inbound::Waypoints => {
                        self.ask(request_kind::MISSION_CLEAR, [0.0; 7])?;
                        for (i, (p, yaw)) in goals.iter().enumerate() {
                            let item = [
                                i as f64,
                                f64::from(mission_action::WAYPOINT),
                                p[0],
                                p[1],
                                p[2],
                                *yaw,
                                f64::NAN,
                            ];
                            self.ask(request_kind::MISSION_ITEM, item)?;
                        }
                        self.ask(
                            request_kind::MISSION_START,
                            [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                        )?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Sends the commander a request of source `ros2`.
    fn ask(&mut self, kind: u32, params: [f64; 7]) -> Result<()> {
        self.request_seq += 1;
        let seq = self.request_seq;
        let t = self.clock_ns;
        self.requests.publish(t, t, |r| {
            r.source = command_source::ROS2;
            r.seq = seq;
            r.kind = kind;
            r.params = params;
        })?;
        Ok(())
    }

    /// A line on `/rosout` (rcl_interfaces/Log) from the node.
    fn log(&mut self, level: u8, text: &str) -> Result<()> {
        let mut w = super::cdr::Writer::new();
        m::time(&mut w, self.clock_ns);
        w.u8(level);
        w.string(&format!(
            "{}.{NODE}",
            self.report.namespace.trim_start_matches('/')
        ));
        w.string(text);
        w.string(file!());
        w.string("take");
        w.u32(line!());
        self.outs[self.rosout].put(w.finish())
    }

    /// What the node did; the session closed.
    pub fn close(mut self) -> Result<Ros2Report> {
        self.pump()?;
        let mut r = self.report;
        for o in &self.outs {
            r.topics.push(Ros2Topic {
                name: o.name.clone(),
                ros_type: o.ros_type.into(),
                type_hash: o.hash.clone(),
                direction: "publish".into(),
                count: o.seq as u64,
            });
        }
        drop(self._tokens);
        self.session
            .close()
            .wait()
            .map_err(|e| anyhow::anyhow!("closing the ROS 2 session: {e}"))?;
        Ok(r)
    }
}

/// rcl_interfaces/Log levels.
const LOG_INFO: u8 = 20;
const LOG_WARN: u8 = 30;

/// The session on the ROS 2 graph: its router (listening where rmw_zenoh's nodes look for
/// one), or a peer of a router already there. Multicast scouting off, as rmw_zenoh's.
fn open_session(cfg: &scenario::Ros2Config) -> Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow::anyhow!("zenoh config {k} = {v}: {e}"))
    };
    let router = cfg.connect.is_empty();
    set(
        &mut c,
        "mode",
        if router { "\"router\"" } else { "\"peer\"" },
    )?;
    set(&mut c, "listen/endpoints", &json(&cfg.listen))?;
    set(&mut c, "connect/endpoints", &json(&cfg.connect))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    zenoh::open(c)
        .wait()
        .map_err(|e| {
            anyhow::anyhow!(
                "opening the ROS 2 session ({:?} {:?}): {e}",
                cfg.listen,
                cfg.connect
            )
        })
        .context("the bridge's ROS 2 side")
}
