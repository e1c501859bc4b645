//! The mission as the controller knows it: the setpoints received, ordered by the time
//! from which each holds.

use ipc_types::Setpoint;
use vehicle::OutputCommand;
use vehicle::Vector3;

/// Setpoints received, by mission index.
#[derive(Debug, Default)]
pub struct Mission {
    items: Vec<Setpoint>,
}

/// Whether a setpoint can be used.
pub fn valid(s: &Setpoint) -> bool {
    s.pos_g_m
        .iter()
        .chain(&s.euler_rad)
        .all(|v| v.is_finite() && v.abs() < 1e6)
}

impl Mission {
    /// Adds (or replaces, by index) a setpoint.
    pub fn insert(&mut self, s: Setpoint) {
        match self.items.iter_mut().find(|i| i.index == s.index) {
            Some(slot) => *slot = s,
            None => self.items.push(s),
        }
        self.items.sort_by_key(|i| (i.valid_from_ns, i.index));
    }

    /// The setpoint in force at `t_ns`: the latest one whose time has come.
    pub fn active(&self, t_ns: u64) -> Option<(u32, OutputCommand)> {
        self.items
            .iter()
            .rev()
            .find(|i| i.valid_from_ns <= t_ns)
            .map(|i| {
                (
                    i.index,
                    OutputCommand {
                        pos_g: Vector3::from(i.pos_g_m),
                        euler: Vector3::from(i.euler_rad),
                    },
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sp(index: u32, t_ns: u64, x: f64) -> Setpoint {
        Setpoint {
            valid_from_ns: t_ns,
            pos_g_m: [x, 0.0, 1.0],
            index,
            count: 2,
            ..Setpoint::default()
        }
    }

    #[test]
    fn the_latest_due_setpoint_is_in_force() {
        let mut m = Mission::default();
        assert!(m.active(0).is_none());
        m.insert(sp(1, 2_000_000_000, 2.0));
        m.insert(sp(0, 0, 1.0));
        assert_eq!(m.active(0).map(|a| a.0), Some(0));
        assert_eq!(m.active(1_999_999_999).map(|a| a.1.pos_g[0]), Some(1.0));
        assert_eq!(m.active(2_000_000_000).map(|a| a.1.pos_g[0]), Some(2.0));
        m.insert(sp(1, 2_000_000_000, 3.0));
        assert_eq!(m.active(3_000_000_000).map(|a| a.1.pos_g[0]), Some(3.0));
    }
}
