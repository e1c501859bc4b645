//! Vehicle parameters, defaulting to seed 000 section 4.

use std::f64::consts::FRAC_PI_2;

/// Physical parameters of the thrust-vectoring quadrotor. A scenario's `[vehicle]` table of
/// `kind = "tilt-quad"` is read straight into it: its keys are the fields in kebab-case
/// (`arm-length-m` for `arm_m`), gravity 9.81 m/s^2 when left out, any other key refused.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct VehicleParams {
    /// Total mass m (kg).
    pub mass_kg: f64,
    /// Principal moments of inertia, J_b = diag(..) (kg m^2).
    pub inertia_kgm2: [f64; 3],
    /// Arm length l from the centre of mass to each articulation point R_i (m).
    #[serde(rename = "arm-length-m")]
    pub arm_m: f64,
    /// Thrust coefficient k^f of eq. (1) (N s^2 = kg m).
    pub kf: f64,
    /// Reaction-torque coefficient k^tau of eq. (2) (N m s^2 = kg m^2).
    pub ktau: f64,
    /// Local gravity g (m/s^2).
    #[serde(default = "standard_gravity")]
    pub gravity_mps2: f64,
    /// Spin bounds of eq. (3) (rad/s).
    pub spin_min_radps: f64,
    /// Upper spin bound omega^max of eq. (3) (rad/s).
    pub spin_max_radps: f64,
    /// Tilt bounds epsilon^min, epsilon^max of eq. (12) (rad).
    pub eps_min_rad: f64,
    /// Upper bound epsilon^max of eq. (12) (rad).
    pub eps_max_rad: f64,
    /// Tilt bounds eta^min, eta^max of eq. (13) (rad).
    pub eta_min_rad: f64,
    /// Upper bound eta^max of eq. (13) (rad).
    pub eta_max_rad: f64,
}

impl VehicleParams {
    /// The vehicle of seed 000 section 4. Gravity is not stated there; 9.81 m/s^2 is used.
    pub const fn paper() -> Self {
        Self {
            mass_kg: 2.132,
            inertia_kgm2: [0.043, 0.055, 0.092],
            arm_m: 0.36,
            kf: 2.532e-5,
            ktau: 5.997e-7,
            gravity_mps2: 9.81,
            spin_min_radps: 0.0,
            spin_max_radps: 754.0,
            eps_min_rad: -FRAC_PI_2,
            eps_max_rad: FRAC_PI_2,
            eta_min_rad: -FRAC_PI_2,
            eta_max_rad: FRAC_PI_2,
        }
    }

    /// The weight m g (N).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// Spin rate of each rotor at hover with non-vectored rotors: k^f omega^2 = m g / 4.
    pub fn hover_spin_radps(&self) -> f64 {
        (self.weight_n() / (4.0 * self.kf)).sqrt()
    }

    /// Largest thrust of one rotor, k^f (omega^max)^2 (N).
    pub fn thrust_max_n(&self) -> f64 {
        self.kf * self.spin_max_radps * self.spin_max_radps
    }

    /// Smallest thrust of one rotor, k^f (omega^min)^2 (N).
    pub fn thrust_min_n(&self) -> f64 {
        self.kf * self.spin_min_radps * self.spin_min_radps
    }
}

/// Gains of the PD flight control (29)-(30).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Attitude stiffness k_1 (s^-2).
    pub k1: f64,
    /// Attitude damping k_2 (s^-1).
    pub k2: f64,
    /// Position stiffness k_3 (s^-2).
    pub k3: f64,
    /// Position damping k_4 (s^-1).
    pub k4: f64,
}

impl Gains {
    /// The gains of seed 000 section 4: k1 = k3 = 225 s^-2, k2 = k4 = 30 s^-1.
    pub const fn paper() -> Self {
        Self {
            k1: 225.0,
            k2: 30.0,
            k3: 225.0,
            k4: 30.0,
        }
    }
}

/// Gravity when a scenario does not say (m/s^2).
fn standard_gravity() -> f64 {
    9.81
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed 000 section 4, as printed: m = 2.132 kg, J_b = diag(0.043, 0.055, 0.092), l = 0.36
    /// m, k^f = 2.532e-5, k^tau = 5.997e-7, omega in [0, 754] rad/s, eps and eta in
    /// [-pi/2, pi/2] rad.
    #[test]
    fn paper_parameters_as_printed() {
        let p = VehicleParams::paper();
        assert_eq!(
            (p.mass_kg, p.inertia_kgm2, p.arm_m),
            (2.132, [0.043, 0.055, 0.092], 0.36)
        );
        assert_eq!((p.kf, p.ktau), (2.532e-5, 5.997e-7));
        assert_eq!((p.spin_min_radps, p.spin_max_radps), (0.0, 754.0));
        let half_pi = std::f64::consts::PI / 2.0;
        assert_eq!((p.eps_min_rad, p.eps_max_rad), (-half_pi, half_pi));
        assert_eq!((p.eta_min_rad, p.eta_max_rad), (-half_pi, half_pi));
    }

    #[test]
    fn paper_hover_spin_is_below_the_bound() {
        let p = VehicleParams::paper();
        // Hand-worked: sqrt(2.132 * 9.81 / (4 * 2.532e-5)) = 454.43 rad/s.
        assert!(
            (p.hover_spin_radps() - 454.43).abs() < 0.01,
            "{}",
            p.hover_spin_radps()
        );
        assert!(p.hover_spin_radps() < p.spin_max_radps);
        // k^f (754)^2 = 14.395 N per rotor.
        assert!((p.thrust_max_n() - 14.3947).abs() < 1e-3);
    }
}
