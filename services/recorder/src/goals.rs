//! Goals from the live view: a pose a Foxglove client publishes (its 3D panel's "Publish
//! pose" on `/goal_pose`, a `geometry_msgs/msg/PoseStamped` in JSON or CDR) checked as the
//! bridge's ROS 2 side checks one, then asked of the commander as source `foxglove`. While a
//! client advertises the goal topic the commander is told the link is alive.

use crate::live::{GoalsReport, Live, Published, Refused};
use anyhow::Result;
use bridge::ros2::messages::{self as m, Goal};
use ipc_types::{EstimatedState, Request, Topic, command_source, request_kind};
use runtime::{Bus, Delivery, Pub, Sub};
use std::time::{Duration, Instant};

/// The topic goals come on (Foxglove's default for a ROS 2 pose).
pub const GOAL_TOPIC: &str = "/goal_pose";
/// How often the link is said alive while a client advertises the goal topic.
const ALIVE_PERIOD: Duration = Duration::from_millis(100);

/// The live view's goals of a run.
pub struct Goals {
    requests: Pub<Request>,
    estimate: Sub<EstimatedState>,
    newest_z: Option<f64>,
    seq: u32,
    last_alive: Option<Instant>,
    /// What they came to.
    pub report: GoalsReport,
}

impl Goals {
    /// The goals of the run on `bus`.
    pub fn new(bus: &Bus) -> Result<Self> {
        Ok(Self {
            requests: bus.publisher(Topic::CommanderRequest, Delivery::BestEffort)?,
            estimate: bus.subscriber_unwoken(Topic::EstimatorState)?,
            newest_z: None,
            seq: 0,
            last_alive: None,
            report: GoalsReport::default(),
        })
    }

    /// Takes what the clients published, at simulated time `t_ns`.
    pub fn step(&mut self, live: &Live, t_ns: u64) -> Result<()> {
        while let Some(e) = self.estimate.try_recv()? {
            self.newest_z = Some(e.x[2]);
        }
        for p in live.take_published() {
            match self.goal(&p) {
                Ok((pos, yaw)) => {
                    self.report.passed += 1;
                    let nan = f64::NAN;
                    self.ask(
                        t_ns,
                        request_kind::GOTO,
                        [pos[0], pos[1], pos[2], yaw, nan, nan, nan],
                    )?;
                }
                Err(reason) => {
                    tracing::warn!("live view: goal of client {} refused: {reason}", p.client);
                    self.report.refused.push(Refused {
                        t_s: t_ns as f64 * 1e-9,
                        client: p.client,
                        reason,
                    });
                }
            }
        }
        if live.publishers_of(GOAL_TOPIC) > 0
            && self.last_alive.is_none_or(|t| t.elapsed() >= ALIVE_PERIOD)
        {
            self.ask(t_ns, request_kind::LINK_ALIVE, [0.0; 7])?;
            self.last_alive = Some(Instant::now());
        }
        Ok(())
    }

    /// The position and heading of a published goal, or why not.
    fn goal(&self, p: &Published) -> Result<([f64; 3], f64), String> {
        if p.topic != GOAL_TOPIC {
            return Err(format!("{} is not the goal topic ({GOAL_TOPIC})", p.topic));
        }
        if !matches!(
            p.schema.as_str(),
            "geometry_msgs/msg/PoseStamped" | "geometry_msgs/PoseStamped"
        ) {
            return Err(format!(
                "another type, {} (it takes geometry_msgs/msg/PoseStamped)",
                p.schema
            ));
        }
        let g = match p.encoding.as_str() {
            "json" => goal_of_json(&p.data)?,
            "cdr" => m::read_goal(&p.data).map_err(|e| format!("not a PoseStamped: {e}"))?,
            e => return Err(format!("encoding {e} (json or cdr)")),
        };
        let yaw = m::check_goal(&g)?;
        // A goal on the panel's ground plane (z = 0, a 2D goal) is flown at the altitude of
        // the moment.
        let z = match g.pos[2] {
            0.0 => self.newest_z.unwrap_or(0.0),
            z => z,
        };
        Ok(([g.pos[0], g.pos[1], z], yaw))
    }

    fn ask(&mut self, t_ns: u64, kind: u32, params: [f64; 7]) -> Result<()> {
        self.seq += 1;
        let seq = self.seq;
        self.requests.publish(t_ns, t_ns, |r| {
            r.source = command_source::FOXGLOVE;
            r.seq = seq;
            r.kind = kind;
            r.params = params;
        })?;
        Ok(())
    }
}

/// A PoseStamped in JSON (`{"header": {"frame_id": ...}, "pose": {"position": {...},
/// "orientation": {...}}}`); a number that is `null` (JSON has no NaN) is NaN, and refused.
fn goal_of_json(data: &[u8]) -> Result<Goal, String> {
    let v: serde_json::Value =
        serde_json::from_slice(data).map_err(|e| format!("not JSON: {e}"))?;
    let num = |path: &[&str]| -> Result<f64, String> {
        let mut x = &v;
        for k in path {
            x = x
                .get(k)
                .ok_or_else(|| format!("no {} in the PoseStamped", path.join(".")))?;
        }
        Ok(x.as_f64().unwrap_or(f64::NAN))
    };
    let frame = v
        .pointer("/header/frame_id")
        .and_then(|f| f.as_str())
        .unwrap_or_default()
        .to_string();
    let pos = [
        num(&["pose", "position", "x"])?,
        num(&["pose", "position", "y"])?,
        num(&["pose", "position", "z"])?,
    ];
    let q = |k: &str| num(&["pose", "orientation", k]);
    Ok(Goal {
        frame,
        pos,
        quat: [q("w")?, q("x")?, q("y")?, q("z")?],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_json_pose_stamped_by_hand() {
        let g = goal_of_json(
            br#"{"header":{"stamp":{"sec":1,"nsec":0},"frame_id":"map"},
                 "pose":{"position":{"x":1.5,"y":-0.5,"z":1.0},
                         "orientation":{"x":0,"y":0,"z":0.7071067811865476,"w":0.7071067811865476}}}"#,
        )
        .expect("a goal");
        assert_eq!(g.frame, "map");
        assert_eq!(g.pos, [1.5, -0.5, 1.0]);
        assert!((m::heading(g.quat) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let nan = goal_of_json(
            br#"{"header":{"frame_id":"map"},"pose":{"position":{"x":null,"y":0,"z":1},
                 "orientation":{"x":0,"y":0,"z":0,"w":1}}}"#,
        )
        .expect("read");
        assert!(
            m::check_goal(&nan)
                .expect_err("refused")
                .contains("not finite")
        );
        assert!(goal_of_json(b"{\"pose\": {}}").is_err());
    }
}
