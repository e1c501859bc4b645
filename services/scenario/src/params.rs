//! The parameters a ground station lists, reads and sets: the commander's own
//! ([`crate::commander::PARAMS`]: take-off altitude, speeds, failsafe timeout and actions,
//! acceptance radius), then the gains of the vehicle's flight law, which the controller
//! flies from the tick the commander gives them (`commander/param`).
//!
//! The flight-law gains of each kind, in this order after the commander's:
//! - `tilt-quad` (seed 000's PD law (29)-(30)): `PD_K1`, `PD_K2` (attitude stiffness and
//!   damping), `PD_K3`, `PD_K4` (position stiffness and damping);
//! - `quad-x` (seed 002's cascade): `RPG_KPOS_X`/`_Y`/`_Z` (K_pos of (48), 1/s^2),
//!   `RPG_KVEL_X`/`_Y`/`_Z` (K_vel, 1/s), `RPG_K_RP`, `RPG_K_YAW` (k_rp, k_y of (59), 1/s);
//!   the body-rate LQR's Q is not among them (its gain is a Riccati solution made once);
//! - `quad-plus` (seed 003's PIDs): `PID_<AXIS>_P`, `_I`, `_D` for `ROLL`, `PITCH`, `YAW`
//!   and `ALT` (the anti-windup's tracking gain follows sqrt(ki / kd) as at start-up).
//!
//! The mixer's limits are not parameters: they are the actuators' physical range, which
//! the allocation respects whatever a station asks.

use crate::commander::{CommanderConfig, PARAMS, ParamType};
use crate::{Scenario, VehicleConfig};
use vehicle::quad_plus::pid::PidGains;
use vehicle::quad_x::control::RpgGains;
use vehicle::tilt_quad::Gains;

/// The gain names of the tilt-quad's PD law.
pub const TILT_QUAD_GAINS: [&str; 4] = ["PD_K1", "PD_K2", "PD_K3", "PD_K4"];

/// The gain names of the quad-X's cascade.
pub const QUAD_X_GAINS: [&str; 8] = [
    "RPG_KPOS_X",
    "RPG_KPOS_Y",
    "RPG_KPOS_Z",
    "RPG_KVEL_X",
    "RPG_KVEL_Y",
    "RPG_KVEL_Z",
    "RPG_K_RP",
    "RPG_K_YAW",
];

/// The gain names of the "+" quad's PIDs (roll, pitch, yaw, altitude; P, I, D each).
pub const QUAD_PLUS_GAINS: [&str; 12] = [
    "PID_ROLL_P",
    "PID_ROLL_I",
    "PID_ROLL_D",
    "PID_PITCH_P",
    "PID_PITCH_I",
    "PID_PITCH_D",
    "PID_YAW_P",
    "PID_YAW_I",
    "PID_YAW_D",
    "PID_ALT_P",
    "PID_ALT_I",
    "PID_ALT_D",
];

/// A flight law's gains, as its controller holds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LawGains {
    /// k1..k4.
    TiltQuad(Gains),
    /// K_pos, K_vel, k_rp, k_y (and the LQR's Q, not settable).
    QuadX(RpgGains),
    /// Roll, pitch, yaw, altitude.
    QuadPlus([PidGains; 4]),
}

impl LawGains {
    /// The gains a scenario flies with.
    pub fn of(sc: &Scenario) -> Self {
        match &sc.model {
            VehicleConfig::TiltQuad(_) => Self::TiltQuad(sc.gains),
            VehicleConfig::QuadX(q) => Self::QuadX(q.control.gains),
            VehicleConfig::QuadPlus(q) => Self::QuadPlus(q.control.axes),
        }
    }

    /// The gains' names, in their order.
    pub fn names(&self) -> &'static [&'static str] {
        match self {
            Self::TiltQuad(_) => &TILT_QUAD_GAINS,
            Self::QuadX(_) => &QUAD_X_GAINS,
            Self::QuadPlus(_) => &QUAD_PLUS_GAINS,
        }
    }

    /// Gain `j`, or `None` past the table.
    pub fn get(&self, j: usize) -> Option<f64> {
        Some(match self {
            Self::TiltQuad(g) => *[g.k1, g.k2, g.k3, g.k4].get(j)?,
            Self::QuadX(g) => match j {
                0..3 => g.k_pos[j],
                3..6 => g.k_vel[j - 3],
                6 => g.k_rp,
                7 => g.k_y,
                _ => return None,
            },
            Self::QuadPlus(a) => {
                let g = a.get(j / 3)?;
                [g.kp, g.ki, g.kd][j % 3]
            }
        })
    }

    /// The range gain `j` may take: `(lo, hi, lo_open)`, the scenario file's.
    fn range(&self, j: usize) -> (f64, f64, bool) {
        use crate::validate::ranges::{DAMPING, STIFFNESS};
        match self {
            Self::TiltQuad(_) if j.is_multiple_of(2) => (0.0, STIFFNESS, true),
            Self::TiltQuad(_) => (0.0, DAMPING, true),
            Self::QuadX(_) if j < 3 => (0.0, 1e4, true),
            Self::QuadX(_) => (0.0, 1e3, true),
            // A PID's proportional gain is positive, its integral and derivative may be 0.
            Self::QuadPlus(_) => (0.0, 1e4, j.is_multiple_of(3)),
        }
    }

    /// Sets gain `j` to `v` inside the range a scenario file allows; Err says why not.
    pub fn set(&mut self, j: usize, v: f64) -> Result<(), String> {
        let name = self.names().get(j).ok_or(format!("no gain {j}"))?;
        let (lo, hi, open) = self.range(j);
        let inside = v.is_finite() && v <= hi && if open { v > lo } else { v >= lo };
        if !inside {
            let left = if open { '(' } else { '[' };
            return Err(format!("{name} = {v}: not in {left}{lo}, {hi}]"));
        }
        match self {
            Self::TiltQuad(g) => *[&mut g.k1, &mut g.k2, &mut g.k3, &mut g.k4][j] = v,
            Self::QuadX(g) => match j {
                0..3 => g.k_pos[j] = v,
                3..6 => g.k_vel[j - 3] = v,
                6 => g.k_rp = v,
                _ => g.k_y = v,
            },
            Self::QuadPlus(a) => {
                let g = &mut a[j / 3];
                *[&mut g.kp, &mut g.ki, &mut g.kd][j % 3] = v;
                // The anti-windup's tracking time sqrt(T_i T_d), as the design sets it.
                g.kt = (g.ki / g.kd.max(1e-12)).sqrt();
            }
        }
        Ok(())
    }
}

/// Where a parameter lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// The commander's own (its [`PARAMS`] index).
    Commander(usize),
    /// A flight-law gain (its [`LawGains`] index), flown by the controller.
    Law(usize),
}

/// A run's parameters with their values: the commander's, then the flight law's.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// The commander's.
    pub commander: CommanderConfig,
    /// The flight law's.
    pub law: LawGains,
}

impl Params {
    /// The parameters of a scenario, at its values.
    pub fn of(sc: &Scenario) -> Self {
        Self {
            commander: sc.commander.clone(),
            law: LawGains::of(sc),
        }
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        PARAMS.len() + self.law.names().len()
    }

    /// Whether there are none (never: the commander's are always there).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Where parameter `i` lives, or `None` past the table.
    pub fn owner(&self, i: usize) -> Option<Owner> {
        match i.checked_sub(PARAMS.len()) {
            None => Some(Owner::Commander(i)),
            Some(j) if j < self.law.names().len() => Some(Owner::Law(j)),
            Some(_) => None,
        }
    }

    /// Parameter `i`'s name and wire type.
    pub fn def(&self, i: usize) -> Option<(&'static str, ParamType)> {
        match self.owner(i)? {
            Owner::Commander(k) => Some(PARAMS[k]),
            Owner::Law(j) => Some((self.law.names()[j], ParamType::Real32)),
        }
    }

    /// The index of the parameter named `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        (0..self.len()).find(|&i| self.def(i).is_some_and(|d| d.0 == name))
    }

    /// Parameter `i`'s value (an integer's as its number).
    pub fn get(&self, i: usize) -> Option<f64> {
        match self.owner(i)? {
            Owner::Commander(k) => self.commander.param(k),
            Owner::Law(j) => self.law.get(j),
        }
    }

    /// Sets parameter `i` to `v`; where it lives, or why not.
    pub fn set(&mut self, i: usize, v: f64) -> Result<Owner, String> {
        let owner = self.owner(i).ok_or(format!("no parameter {i}"))?;
        match owner {
            Owner::Commander(k) => self.commander.set_param(k, v)?,
            Owner::Law(j) => self.law.set(j, v)?,
        }
        Ok(owner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(name: &str) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenarios")
            .join(name);
        Scenario::load(&path).expect("a shipped scenario")
    }

    /// Each kind lists the commander's parameters then its law's gains, every one reads the
    /// scenario's value and reads back what was set, and out of range is refused unchanged.
    #[test]
    fn every_kind_lists_its_gains_after_the_commander_s_and_sets_them() {
        for (file, gains) in [
            ("paper-a.toml", &TILT_QUAD_GAINS[..]),
            ("quadx-hover.toml", &QUAD_X_GAINS[..]),
            ("quad-plus-hover-calibrated.toml", &QUAD_PLUS_GAINS[..]),
        ] {
            let sc = scenario(file);
            let mut p = Params::of(&sc);
            assert_eq!(p.len(), PARAMS.len() + gains.len(), "{file}");
            for (j, name) in gains.iter().enumerate() {
                let i = PARAMS.len() + j;
                assert_eq!(p.index(name), Some(i), "{file}: {name}");
                assert_eq!(p.owner(i), Some(Owner::Law(j)));
                let was = p.get(i).expect("a value");
                assert!(was.is_finite() && was >= 0.0, "{file}: {name} = {was}");
                assert_eq!(p.set(i, was * 0.5 + 0.25), Ok(Owner::Law(j)));
                assert_eq!(p.get(i), Some(was * 0.5 + 0.25), "{file}: {name}");
                for bad in [f64::NAN, -1.0, 1e9] {
                    assert!(p.set(i, bad).is_err(), "{file}: {name} = {bad}");
                    assert_eq!(p.get(i), Some(was * 0.5 + 0.25));
                }
            }
            assert_eq!(p.index("MIS_TAKEOFF_ALT"), Some(0));
            assert_eq!(p.owner(p.len()), None);
            assert!(p.set(p.len(), 1.0).is_err());
            assert_eq!(p.get(p.len()), None);
        }
    }

    /// The gains land in the law's own fields: the tilt-quad's k3, the quad-X's K_vel z and
    /// k_y, the "+" quad's altitude ki (and with it the anti-windup's kt).
    #[test]
    fn a_gain_set_lands_in_its_law_s_field() {
        let sc = scenario("paper-a.toml");
        let mut g = LawGains::of(&sc);
        g.set(2, 4.0).expect("k3");
        assert!(matches!(g, LawGains::TiltQuad(k) if k.k3 == 4.0 && k.k1 == sc.gains.k1));
        let mut g = LawGains::QuadX(RpgGains::rpg());
        g.set(5, 2.0).expect("k_vel z");
        g.set(7, 3.0).expect("k_y");
        assert!(matches!(g, LawGains::QuadX(k) if k.k_vel == [4.0, 4.0, 2.0] && k.k_y == 3.0));
        let sc = scenario("quad-plus-hover-calibrated.toml");
        let mut g = LawGains::of(&sc);
        g.set(10, 2.0).expect("altitude ki");
        let LawGains::QuadPlus(a) = g else {
            panic!("{g:?}")
        };
        assert_eq!(a[3].ki, 2.0);
        assert!((a[3].kt - (2.0 / a[3].kd).sqrt()).abs() < 1e-12);
        // A "+" quad's integral gain may be 0, its proportional gain not.
        assert!(g.set(1, 0.0).is_ok() && g.set(0, 0.0).is_err());
    }
}
