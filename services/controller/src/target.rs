//! The commander's run-time targets as the controller knows them (`commander/target`): each
//! supersedes the mission and every earlier target from its tick on, and moves the commanded
//! position toward its own at its speed at most, from where the command was when it took
//! effect. For a trajectory-tracking law (the quad-X's) a position target is a
//! minimum-snap leg instead ([`vehicle::trajectory::Leg`]): from the reference in force (its
//! position, velocity, acceleration and jerk: a leg before it goes on smoothly) to rest on
//! the target, peaking at the target's speed, so the law gets the velocity, acceleration,
//! jerk and snap it feeds forward instead of a point moving at a constant speed.

use ipc_types::{Target, target_kind};
use vehicle::OutputCommand;
use vehicle::Vector3;
use vehicle::rotation::euler_123_of_zyx;
use vehicle::trajectory::{FlatOutput, Leg};

/// A wrench's `setpoint_index` while target `seq` is in force: `TARGET_INDEX + seq`
/// (mission items are numbered below it).
pub const TARGET_INDEX: u32 = Target::SEQ_LIMIT;

/// What a target commands at a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// No thrust.
    Idle,
    /// A position and attitude to hold (a position target's level, at its heading).
    Position(OutputCommand),
    /// Each motor's throttle (0-100 %): seed 003's manual mode.
    Manual([f64; 4]),
}

/// The target in force and where its ramp started (or its leg, and when).
#[derive(Debug, Clone, Copy)]
struct Active {
    target: Target,
    from: Vector3<f64>,
    leg: Option<(u64, Leg)>,
}

/// The targets received, and the one in force.
#[derive(Debug, Default)]
pub struct Targets {
    items: Vec<Target>,
    active: Option<Active>,
    /// Position targets are flown as legs (a trajectory-tracking law).
    legs: bool,
}

impl Targets {
    /// The targets of a trajectory-tracking law: position targets flown as legs.
    pub fn with_legs() -> Self {
        Self {
            legs: true,
            ..Self::default()
        }
    }

    /// The leg in force (for a trajectory-tracking law), and the tick it started at.
    pub fn leg(&self) -> Option<(u64, &Leg)> {
        self.active
            .as_ref()
            .and_then(|a| a.leg.as_ref().map(|(t0, l)| (*t0, l)))
    }

    /// Adds a target (one of the same `seq` replaces it); false when it is refused.
    pub fn insert(&mut self, t: Target) -> bool {
        if !t.valid() {
            return false;
        }
        match self.items.iter_mut().find(|i| i.seq == t.seq) {
            Some(slot) => *slot = t,
            None => self.items.push(t),
        }
        self.items.sort_by_key(|i| (i.valid_from_ns, i.seq));
        true
    }

    /// The target in force at `t_ns`, if any.
    pub fn due(&self, t_ns: u64) -> Option<&Target> {
        self.items.iter().rev().find(|i| i.valid_from_ns <= t_ns)
    }

    /// The command at `t_ns` and the `seq` of its target, or `None` before the first
    /// target's tick. `commanded` is the position commanded at the tick before (where a new
    /// target's ramp starts).
    pub fn command(&mut self, t_ns: u64, commanded: Vector3<f64>) -> Option<(u32, Command)> {
        let due = *self.due(t_ns)?;
        let a = match self.active {
            Some(a) if a.target.seq == due.seq => a,
            previous => {
                let leg = (self.legs && due.kind == target_kind::POSITION).then(|| {
                    // From the leg in force, else at rest where the command was.
                    let start = match previous.and_then(|p| p.leg) {
                        Some((t0, l)) => l.sample((t_ns - t0) as f64 * 1e-9),
                        None => FlatOutput {
                            pos: commanded,
                            ..FlatOutput::default()
                        },
                    };
                    let to = Vector3::from(due.pos_g_m);
                    let d = (to - start.pos).norm();
                    let leg =
                        Leg::new(&start, to, due.yaw_rad, Leg::duration_for(d, due.speed_mps));
                    (t_ns, leg)
                });
                let a = Active {
                    target: due,
                    from: commanded,
                    leg,
                };
                self.active = Some(a);
                a
            }
        };
        let t = a.target;
        match t.kind {
            target_kind::IDLE => return Some((t.seq, Command::Idle)),
            target_kind::MANUAL => return Some((t.seq, Command::Manual(t.throttle_pct))),
            _ => {}
        }
        let to = Vector3::from(t.pos_g_m);
        let d = to - a.from;
        let pos = match (t.speed_mps, d.norm()) {
            _ if a.leg.is_some() => {
                let (t0, l) = a.leg.expect("a leg");
                l.sample((t_ns - t0) as f64 * 1e-9).pos
            }
            (v, n) if v > 0.0 && n > 0.0 => {
                let s = (v * (t_ns.saturating_sub(t.valid_from_ns)) as f64 * 1e-9).min(n);
                a.from + d * (s / n)
            }
            _ => to,
        };
        Some((
            t.seq,
            Command::Position(OutputCommand {
                pos_g: pos,
                // The wire's Euler angles are 1-2-3; the target's, Z-Y-X.
                euler: euler_123_of_zyx(&Vector3::new(t.roll_rad, t.pitch_rad, t.yaw_rad)),
            }),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(seq: u32, t_ns: u64, pos: [f64; 3], speed: f64) -> Target {
        Target {
            valid_from_ns: t_ns,
            pos_g_m: pos,
            speed_mps: speed,
            kind: target_kind::POSITION,
            seq,
            ..Target::default()
        }
    }

    fn pos(c: Option<(u32, Command)>) -> [f64; 3] {
        match c {
            Some((_, Command::Position(y))) => y.pos_g.into(),
            other => panic!("no position: {other:?}"),
        }
    }

    /// A climb of 1 m at 0.5 m/s from the ground: 0.25 m after 0.5 s, 1 m from 2 s on,
    /// exactly (hand-worked), and a later target starts its own ramp from where the first
    /// one's command stood.
    #[test]
    fn a_target_ramps_at_its_speed_from_the_command_in_force() {
        let mut ts = Targets::default();
        assert!(ts.insert(target(1, 1_000_000_000, [0.0, 0.0, 1.0], 0.5)));
        let ground = Vector3::zeros();
        assert!(ts.command(999_999_999, ground).is_none());
        assert_eq!(pos(ts.command(1_000_000_000, ground)), [0.0, 0.0, 0.0]);
        assert_eq!(pos(ts.command(1_500_000_000, ground)), [0.0, 0.0, 0.25]);
        assert_eq!(pos(ts.command(3_000_000_000, ground)), [0.0, 0.0, 1.0]);
        assert_eq!(pos(ts.command(9_000_000_000, ground)), [0.0, 0.0, 1.0]);
        // 3-4-5: 2.5 m along (0.6, 0.8) after 2.5 s at 1 m/s.
        assert!(ts.insert(target(2, 10_000_000_000, [3.0, 4.0, 1.0], 1.0)));
        let at = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(ts.command(10_000_000_000, at).map(|c| c.0), Some(2));
        let p = pos(ts.command(12_500_000_000, at));
        for (got, want) in p.iter().zip([1.5, 2.0, 1.0]) {
            assert!((got - want).abs() < 1e-12, "{p:?}");
        }
        // A speed of 0 steps.
        assert!(ts.insert(target(3, 20_000_000_000, [-1.0, 0.0, 2.0], 0.0)));
        assert_eq!(pos(ts.command(20_000_000_000, at)), [-1.0, 0.0, 2.0]);
    }

    /// With legs (the quad-X): a climb of 1 m at 0.5 m/s takes 35/16 / 0.5 = 4.375 s, is
    /// half way at half time (the smooth step's symmetry) at its peak speed 0.5 m/s, and
    /// ends at rest on the target; a target mid-leg starts its leg on the first one's
    /// reference (position and velocity continuous), not at rest.
    #[test]
    fn with_legs_a_target_is_a_minimum_snap_leg_from_the_reference_in_force() {
        let mut ts = Targets::with_legs();
        let s = 1_000_000_000u64;
        assert!(ts.insert(target(1, s, [0.0, 0.0, 1.0], 0.5)));
        let ground = Vector3::zeros();
        assert_eq!(pos(ts.command(s, ground)), [0.0, 0.0, 0.0]);
        let (t0, leg) = ts.leg().map(|(t0, l)| (t0, *l)).expect("a leg");
        assert_eq!(t0, s);
        assert!((leg.duration_s() - 4.375).abs() < 1e-12);
        let half = s + 2_187_500_000;
        assert!((pos(ts.command(half, ground))[2] - 0.5).abs() < 1e-12);
        assert!((leg.sample(2.1875).vel[2] - 0.5).abs() < 1e-12);
        let end = pos(ts.command(s + 4_375_000_000, ground));
        assert!((end[2] - 1.0).abs() < 1e-12, "{end:?}");
        // A second target 1 s into a new climb.
        let mut ts = Targets::with_legs();
        assert!(ts.insert(target(1, s, [0.0, 0.0, 1.0], 0.5)));
        assert!(ts.insert(target(2, 2 * s, [1.0, 0.0, 1.0], 0.5)));
        let _ = ts.command(s, ground);
        let first = *ts.leg().expect("a leg").1;
        let before = first.sample(1.0);
        let _ = ts.command(2 * s, ground);
        let (t0, second) = ts.leg().map(|(t0, l)| (t0, *l)).expect("a leg");
        assert_eq!(t0, 2 * s);
        let after = second.sample(0.0);
        assert!((after.pos - before.pos).norm() < 1e-12);
        assert!((after.vel - before.vel).norm() < 1e-12 && before.vel.norm() > 0.1);
        let end = second.sample(second.duration_s());
        assert!((end.pos - Vector3::new(1.0, 0.0, 1.0)).norm() < 1e-9);
    }

    #[test]
    fn bad_targets_are_refused_and_idle_stops_the_motors() {
        let mut ts = Targets::default();
        for bad in [
            target(1, 0, [f64::NAN, 0.0, 1.0], 0.5),
            target(1, 0, [0.0, 0.0, 1e5], 0.5),
            target(1, 0, [0.0, 0.0, 1.0], -1.0),
            target(1, 0, [0.0, 0.0, 1.0], f64::INFINITY),
            target(0, 0, [0.0, 0.0, 1.0], 0.5),
            Target {
                kind: 7,
                ..target(1, 0, [0.0; 3], 0.0)
            },
            Target {
                kind: target_kind::ATTITUDE,
                roll_rad: 1.6,
                ..target(1, 0, [0.0; 3], 0.0)
            },
            Target {
                kind: target_kind::MANUAL,
                throttle_pct: [50.0, 50.0, 100.1, 50.0],
                ..target(1, 0, [0.0; 3], 0.0)
            },
        ] {
            assert!(!ts.insert(bad), "{bad:?}");
        }
        assert!(ts.command(0, Vector3::zeros()).is_none());
        assert!(ts.insert(Target {
            kind: target_kind::IDLE,
            ..target(4, 0, [0.0; 3], 0.0)
        }));
        assert_eq!(ts.command(5, Vector3::zeros()), Some((4, Command::Idle)));
        let u = [46.0, 47.0, 46.0, 45.0];
        assert!(ts.insert(Target {
            kind: target_kind::MANUAL,
            throttle_pct: u,
            ..target(5, 10, [0.0; 3], 0.0)
        }));
        assert_eq!(
            ts.command(10, Vector3::zeros()),
            Some((5, Command::Manual(u)))
        );
    }

    /// An attitude target's Z-Y-X angles become the wire's 1-2-3 ones: the same rotation
    /// (checked on the matrices, independently of the conversion), with its altitude ramped
    /// as a position's.
    #[test]
    fn an_attitude_target_holds_its_zyx_angles_as_the_same_rotation() {
        use vehicle::rotation::{attitude_matrix, zyx_matrix};
        let mut ts = Targets::default();
        let (roll, pitch, yaw) = (0.17, -0.1, 0.8);
        assert!(ts.insert(Target {
            kind: target_kind::ATTITUDE,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            ..target(1, 0, [0.0, 0.0, 2.0], 1.0)
        }));
        let Some((1, Command::Position(y))) = ts.command(500_000_000, Vector3::new(0.0, 0.0, 1.0))
        else {
            panic!("an attitude")
        };
        assert!((y.pos_g.z - 1.5).abs() < 1e-12, "{}", y.pos_g);
        let want = zyx_matrix(&Vector3::new(roll, pitch, yaw));
        // attitude_matrix is ground to body: its transpose is body to ground.
        let got = attitude_matrix(&y.euler).transpose();
        assert!((want - got).norm() < 1e-12, "{want} {got}");
    }
}
