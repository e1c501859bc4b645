//! The commander's run-time targets as the controller knows them (`commander/target`): each
//! supersedes the mission and every earlier target from its tick on, and moves the commanded
//! position toward its own at its speed at most, from where the command was when it took
//! effect.

use ipc_types::{Target, target_kind};
use vehicle::OutputCommand;
use vehicle::Vector3;
use vehicle::rotation::euler_123_of_zyx;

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

/// The target in force and where its ramp started.
#[derive(Debug, Clone, Copy)]
struct Active {
    target: Target,
    from: Vector3<f64>,
}

/// The targets received, and the one in force.
#[derive(Debug, Default)]
pub struct Targets {
    items: Vec<Target>,
    active: Option<Active>,
}

impl Targets {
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
            _ => {
                let a = Active {
                    target: due,
                    from: commanded,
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
