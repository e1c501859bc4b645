//! What the plant's actuators do with a command: the bounds (when enforced), optional
//! first-order spin dynamics, optional tilt-rate limit.

use scenario::PlantConfig;
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::RotorState;

/// The actuator state of the four rotors and how it follows commands.
#[derive(Debug, Clone)]
pub struct Actuators {
    params: VehicleParams,
    config: PlantConfig,
    limits: bool,
    /// The applied state.
    pub state: [RotorState; 4],
}

/// Tolerance under which a value outside its bound is numerical noise, not a clamp.
const CLAMP_TOL: f64 = 1e-9;

impl Actuators {
    /// Starts at hover with non-vectored rotors.
    pub fn new(params: VehicleParams, config: PlantConfig, limits: bool) -> Self {
        let hover = RotorState {
            spin_radps: params.hover_spin_radps(),
            eps_rad: 0.0,
            eta_rad: 0.0,
        };
        Self {
            params,
            config,
            limits,
            state: [hover; 4],
        }
    }

    /// Moves the applied state toward `cmd` over one step of `dt` seconds. Returns the clamp
    /// mask (bit 3 (i-1) + k as in `ipc_types::Truth::clamped_mask`).
    pub fn apply(&mut self, cmd: &[RotorState; 4], dt: f64) -> u32 {
        let p = &self.params;
        let mut mask = 0;
        for (k, (s, c)) in self.state.iter_mut().zip(cmd.iter()).enumerate() {
            let mut target = *c;
            if self.limits {
                let bounds = [
                    (p.spin_min_radps, p.spin_max_radps),
                    (p.eps_min_rad, p.eps_max_rad),
                    (p.eta_min_rad, p.eta_max_rad),
                ];
                let values = [
                    &mut target.spin_radps,
                    &mut target.eps_rad,
                    &mut target.eta_rad,
                ];
                for (j, (v, (lo, hi))) in values.into_iter().zip(bounds).enumerate() {
                    if *v > hi + CLAMP_TOL || *v < lo - CLAMP_TOL {
                        mask |= 1 << (3 * k + j);
                    }
                    *v = v.clamp(lo, hi);
                }
            }
            s.spin_radps = match self.config.spin_time_constant_s {
                // Exact discretisation of omega_dot = (omega_cmd - omega) / T over dt.
                Some(t) => {
                    s.spin_radps + (1.0 - (-dt / t).exp()) * (target.spin_radps - s.spin_radps)
                }
                None => target.spin_radps,
            };
            match self.config.tilt_rate_max_radps {
                Some(rate) => {
                    let step = rate * dt;
                    s.eps_rad += (target.eps_rad - s.eps_rad).clamp(-step, step);
                    s.eta_rad += (target.eta_rad - s.eta_rad).clamp(-step, step);
                }
                None => {
                    s.eps_rad = target.eps_rad;
                    s.eta_rad = target.eta_rad;
                }
            }
        }
        mask
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(w: f64, e: f64) -> [RotorState; 4] {
        [RotorState {
            spin_radps: w,
            eps_rad: e,
            eta_rad: 0.0,
        }; 4]
    }

    #[test]
    fn limits_clamp_and_report() {
        let p = VehicleParams::paper();
        let cfg = PlantConfig {
            spin_time_constant_s: None,
            tilt_rate_max_radps: None,
            deadline_spin_us: 0,
            ..PlantConfig::default()
        };
        let mut a = Actuators::new(p, cfg, true);
        let mask = a.apply(&cmd(900.0, 0.1), 1e-3);
        assert_eq!(a.state[0].spin_radps, 754.0);
        assert_eq!(mask, 0b001_001_001_001);
        let mut off = Actuators::new(p, cfg, false);
        assert_eq!(off.apply(&cmd(900.0, 2.0), 1e-3), 0);
        assert_eq!(off.state[2].spin_radps, 900.0);
    }

    #[test]
    fn spin_dynamics_are_first_order_and_tilt_rate_is_limited() {
        let p = VehicleParams::paper();
        let cfg = PlantConfig {
            spin_time_constant_s: Some(0.02),
            tilt_rate_max_radps: Some(2.0),
            deadline_spin_us: 0,
            ..PlantConfig::default()
        };
        let mut a = Actuators::new(p, cfg, true);
        let w0 = a.state[0].spin_radps;
        // After one time constant, 1 - 1/e of the step is done.
        for _ in 0..20 {
            a.apply(&cmd(600.0, 1.0), 1e-3);
        }
        let done = (a.state[0].spin_radps - w0) / (600.0 - w0);
        assert!((done - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{done}");
        assert!(
            (a.state[0].eps_rad - 0.04).abs() < 1e-12,
            "{}",
            a.state[0].eps_rad
        );
    }
}
