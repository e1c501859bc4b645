//! `[load-cell]`: seed 002's load-cell experiments (its section 4 and Figs. 3-6), and seed
//! 003's throttle-to-thrust measurements. One rotor of a quad-x (or a quad-plus) on a
//! six-axis load cell, the body held on the stand, powered by a supply at set voltages (the
//! seed's power supply unit: no sag). After a tare with the motor unpowered, the mixer steps
//! that rotor's input (a quad-plus's: its 0-100 throttle) through `inputs` at each voltage
//! of `supply-v` in turn, `step-s` each; the plant publishes the cell (`plant/load-cell`) at
//! 1 kHz with its noise and bias. `launcher identify` fits the recording.

use crate::ScenarioError;
use crate::check::Checker;
use crate::units::{self, secs};
use serde::Deserialize;

/// `[load-cell]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawLoadCell {
    /// The rotor on the cell, 1 to 4 (seed 002's numbering). Default 1.
    #[serde(default = "one")]
    pub rotor: u32,
    /// The supply's voltages (V), each in turn with the whole sweep. A quad-plus's motor
    /// model has no voltage: one value at most, recorded (default 11.1, its 3S pack's).
    #[serde(default)]
    pub supply_v: Vec<f64>,
    /// The motor inputs of the sweep, in order, inside the vehicle's input range.
    pub inputs: Vec<f64>,
    /// How long each input is held (s).
    #[serde(with = "units::seconds")]
    pub step_s: u64,
    /// The tare at the start, the motor unpowered (s). Default 1.
    #[serde(default = "one_second", with = "units::seconds")]
    pub tare_s: u64,
    /// The cell's force noise, one sigma per axis (N). Default 0.01.
    #[serde(default = "force_noise")]
    pub force_noise_n: f64,
    /// The cell's torque noise, one sigma per axis (N m). Default 2.5e-4.
    #[serde(default = "torque_noise")]
    pub torque_noise_nm: f64,
    /// The cell's force bias (N), which the tare takes off. Default [0.05, -0.03, 0.12].
    #[serde(default = "force_bias")]
    pub force_bias_n: [f64; 3],
    /// The cell's torque bias (N m). Default [1e-3, -5e-4, 2e-3].
    #[serde(default = "torque_bias")]
    pub torque_bias_nm: [f64; 3],
    /// The cell's force range on each axis (N): a reading beyond it reads the range (the
    /// cell saturates). Default 40, an ATI Mini40's.
    #[serde(default = "force_range")]
    pub force_range_n: f64,
    /// The cell's torque range on each axis (N m). Default 2, an ATI Mini40's.
    #[serde(default = "torque_range")]
    pub torque_range_nm: f64,
}

/// A quad-plus's supply when `supply-v` is left out: seed 003's 3S pack, nominal.
const QUAD_PLUS_SUPPLY_V: f64 = 11.1;

fn force_range() -> f64 {
    40.0
}
fn torque_range() -> f64 {
    2.0
}

fn one() -> u32 {
    1
}
fn one_second() -> u64 {
    1_000_000_000
}
fn force_noise() -> f64 {
    0.01
}
fn torque_noise() -> f64 {
    2.5e-4
}
fn force_bias() -> [f64; 3] {
    [0.05, -0.03, 0.12]
}
fn torque_bias() -> [f64; 3] {
    [1e-3, -5e-4, 2e-3]
}

/// The experiment, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadCellConfig {
    /// The rotor on the cell, 0 to 3 (an array index).
    pub rotor: usize,
    /// The supply's voltages (V).
    pub supply_v: Vec<f64>,
    /// The sweep's motor inputs.
    pub inputs: Vec<f64>,
    /// Each input's hold (ns).
    pub step_ns: u64,
    /// The tare (ns).
    pub tare_ns: u64,
    /// Force noise, one sigma (N).
    pub force_noise_n: f64,
    /// Torque noise, one sigma (N m).
    pub torque_noise_nm: f64,
    /// Force bias (N).
    pub force_bias_n: [f64; 3],
    /// Torque bias (N m).
    pub torque_bias_nm: [f64; 3],
    /// Force range, each axis (N).
    pub force_range_n: f64,
    /// Torque range, each axis (N m).
    pub torque_range_nm: f64,
}

/// What the stand does at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandAt {
    /// The motor is powered (false in the tare and after the sweep: no thrust at all).
    pub powered: bool,
    /// The input the mixer sends the rotor on the cell (the range's lowest when unpowered).
    pub input: f64,
    /// The supply's voltage (V).
    pub supply_v: f64,
    /// The step's index (`None` in the tare and after the sweep).
    pub step: Option<usize>,
}

impl LoadCellConfig {
    /// The steps of the sweep, every voltage's.
    pub fn steps(&self) -> usize {
        self.supply_v.len() * self.inputs.len()
    }

    /// The tare and every step (ns).
    pub fn duration_ns(&self) -> u64 {
        self.tare_ns + self.steps() as u64 * self.step_ns
    }

    /// Step `j`'s voltage and input.
    pub fn step(&self, j: usize) -> (f64, f64) {
        let n = self.inputs.len();
        (self.supply_v[j / n], self.inputs[j % n])
    }

    /// Step `j`'s start (ns).
    pub fn step_start_ns(&self, j: usize) -> u64 {
        self.tare_ns + j as u64 * self.step_ns
    }

    /// The stand at `t_ns`, with `lowest` the input range's lowest input.
    pub fn at(&self, t_ns: u64, lowest: f64) -> StandAt {
        let off = |v: f64| StandAt {
            powered: false,
            input: lowest,
            supply_v: v,
            step: None,
        };
        if t_ns < self.tare_ns {
            return off(self.supply_v[0]);
        }
        let j = ((t_ns - self.tare_ns) / self.step_ns) as usize;
        if j >= self.steps() {
            return off(*self.supply_v.last().expect("a voltage"));
        }
        let (v, u) = self.step(j);
        StandAt {
            powered: true,
            input: u,
            supply_v: v,
            step: Some(j),
        }
    }
}

/// Checks `[load-cell]` for a vehicle whose inputs span `range`, in a run of at most
/// `time_limit_ns`.
pub(crate) fn validate(
    c: &Checker,
    mut r: RawLoadCell,
    range: [f64; 2],
    voltages: bool,
    time_limit_ns: u64,
) -> Result<LoadCellConfig, ScenarioError> {
    let key = |k: &str| format!("load-cell.{k}");
    c.count(&key("rotor"), r.rotor, 1, 4)?;
    if !voltages {
        if r.supply_v.len() > 1 {
            return Err(c.fail(
                &key("supply-v"),
                format!(
                    "a quad-plus's motor model has no voltage (seed 003's Throttle2AV holds at one): give one value at most, got {}",
                    r.supply_v.len()
                ),
            ));
        }
        if r.supply_v.is_empty() {
            r.supply_v.push(QUAD_PLUS_SUPPLY_V);
        }
    }
    if r.supply_v.is_empty() {
        return Err(c.fail(&key("supply-v"), "needs at least one voltage"));
    }
    c.within(&key("supply-v"), &r.supply_v, 1.0, 60.0)?;
    if r.inputs.len() < 3 {
        return Err(c.fail(
            &key("inputs"),
            format!(
                "needs at least 3 inputs (a map of three coefficients), got {}",
                r.inputs.len()
            ),
        ));
    }
    c.within(&key("inputs"), &r.inputs, range[0], range[1])?;
    if !(50_000_000..=60_000_000_000).contains(&r.step_s) {
        return Err(c.fail(
            &key("step-s"),
            format!("must lie in [0.05, 60] s, got {}", secs(r.step_s)),
        ));
    }
    if !(100_000_000..=60_000_000_000).contains(&r.tare_s) {
        return Err(c.fail(
            &key("tare-s"),
            format!("must lie in [0.1, 60] s, got {}", secs(r.tare_s)),
        ));
    }
    c.non_negative(&key("force-noise-n"), r.force_noise_n, 10.0)?;
    c.non_negative(&key("torque-noise-nm"), r.torque_noise_nm, 1.0)?;
    c.within(&key("force-bias-n"), &r.force_bias_n, -100.0, 100.0)?;
    c.within(&key("torque-bias-nm"), &r.torque_bias_nm, -10.0, 10.0)?;
    c.positive(&key("force-range-n"), &[r.force_range_n], 1e4)?;
    c.positive(&key("torque-range-nm"), &[r.torque_range_nm], 1e3)?;
    let cfg = LoadCellConfig {
        rotor: r.rotor as usize - 1,
        supply_v: r.supply_v,
        inputs: r.inputs,
        step_ns: r.step_s,
        tare_ns: r.tare_s,
        force_noise_n: r.force_noise_n,
        torque_noise_nm: r.torque_noise_nm,
        force_bias_n: r.force_bias_n,
        torque_bias_nm: r.torque_bias_nm,
        force_range_n: r.force_range_n,
        torque_range_nm: r.torque_range_nm,
    };
    if time_limit_ns < cfg.duration_ns() {
        return Err(c.fail(
            "end.time-limit-s",
            format!(
                "the load-cell experiment takes {} s (the tare and {} steps of {} s): the run must last as long",
                secs(cfg.duration_ns()),
                cfg.steps(),
                secs(cfg.step_ns)
            ),
        ));
    }
    Ok(cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schedule by hand: a 1 s tare, two voltages of three inputs, 0.5 s each.
    #[test]
    fn the_stand_steps_through_every_input_at_every_voltage() {
        let cfg = LoadCellConfig {
            rotor: 0,
            supply_v: vec![11.0, 12.0],
            inputs: vec![-0.5, 0.0, 0.5],
            step_ns: 500_000_000,
            tare_ns: 1_000_000_000,
            force_noise_n: 0.0,
            torque_noise_nm: 0.0,
            force_bias_n: [0.0; 3],
            torque_bias_nm: [0.0; 3],
            force_range_n: 40.0,
            torque_range_nm: 2.0,
        };
        assert_eq!(cfg.duration_ns(), 4_000_000_000);
        let at = |ms: u64| cfg.at(ms * 1_000_000, -1.0);
        assert!(!at(999).powered && at(999).input == -1.0 && at(999).supply_v == 11.0);
        assert_eq!((at(1000).step, at(1000).input), (Some(0), -0.5));
        assert_eq!((at(1499).step, at(1500).step), (Some(0), Some(1)));
        assert_eq!((at(2500).input, at(2500).supply_v), (-0.5, 12.0));
        assert_eq!((at(3999).step, at(3999).input), (Some(5), 0.5));
        assert!(!at(4000).powered && at(4000).step.is_none() && at(4000).supply_v == 12.0);
    }
}
