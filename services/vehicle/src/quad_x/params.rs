//! Parameters of the conventional X quadrotor of seed 002, defaulting to the reference vehicle
//! of `scenarios/common/quad-x.toml` (the size seed 002's authors fly in simulation; the
//! thrust and torque maps, motor constant and drag coefficients identified for the flights of
//! the paper seed 002 cites).

/// Rotor drag and aerodynamic terms of seed 002 eq. (8), (10), (13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drag {
    /// Rotor-drag coefficients D = diag(d_x, d_y, d_z) of eq. (8) (1/s).
    pub d: [f64; 3],
    /// Thrust-model coefficient k_h of eq. (13) (1/m): c = c_cmd + k_h v_h^2.
    pub k_h: f64,
    /// The off-diagonal entries (A_12, A_21) of A in eq. (10), (12) (N s): the torque
    /// -A R^T v of the rotor drag.
    pub a_xy: [f64; 2],
    /// The diagonal of B in eq. (10), (12) (N m s): the torque -B omega.
    pub b: [f64; 3],
    /// The propellers' gyroscopic torque tau_g of (10): each rotor's moment of inertia about
    /// its axis (kg m^2), 0 for none.
    pub rotor_inertia_kgm2: f64,
    /// ... and its speed at the largest thrust (rad/s); the speed at thrust f is this times
    /// sqrt(f / f_max) (thrust quadratic in speed).
    pub rotor_speed_max_radps: f64,
}

impl Drag {
    /// No aerodynamic terms at all.
    pub const NONE: Self = Self {
        d: [0.0; 3],
        k_h: 0.0,
        a_xy: [0.0; 2],
        b: [0.0; 3],
        rotor_inertia_kgm2: 0.0,
        rotor_speed_max_radps: 0.0,
    };

    /// The matrix D.
    pub fn d_matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(self.d))
    }
}

/// The battery: a stated model of the pack (open-circuit voltage linear in the charge used,
/// an internal resistance, the current drawn by the rotors' power) and the thrust's
/// dependence on its voltage found in seed 002 section 4.4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryParams {
    /// Open-circuit voltage of the full pack (V): 3S, 4.2 V a cell.
    pub full_v: f64,
    /// Open-circuit voltage of the empty pack (V): 3S, 3.6 V a cell.
    pub empty_v: f64,
    /// Charge from full to empty (A h).
    pub capacity_ah: f64,
    /// Charge used at the start of the run (A h).
    pub used_ah: f64,
    /// Internal resistance (ohm).
    pub resistance_ohm: f64,
    /// Disk area of one rotor (m^2), for its induced power by momentum theory.
    pub rotor_area_m2: f64,
    /// Air density (kg/m^3).
    pub air_density_kgpm3: f64,
    /// Figure of merit times motor and ESC efficiency: the electric power is the ideal
    /// induced power f^1.5 / sqrt(2 rho A) divided by it.
    pub efficiency: f64,
    /// The ratio of commanded to produced thrust, k1v v + k0v (seed 002 eq. 65, Fig. 7):
    /// k1v (1/V).
    pub k1v: f64,
    /// k0v (1).
    pub k0v: f64,
}

impl BatteryParams {
    /// A 3S pack, 12.6 V full and 10.8 V empty, of 1.3 A h (a common 3S 1300 mAh racing
    /// pack), 30 mOhm; a 6-inch rotor (seed 002's Fig. 3 propellers) at sea level with an
    /// overall efficiency of 0.5; the thrust ratio (k1v = -0.1704 1/V,
    /// k0v = 3.105, seed 002 Fig. 7).
    pub const fn default_3s() -> Self {
        Self {
            full_v: 12.6,
            empty_v: 10.8,
            capacity_ah: 1.3,
            used_ah: 0.0,
            resistance_ohm: 0.03,
            rotor_area_m2: std::f64::consts::PI * 0.0762 * 0.0762,
            air_density_kgpm3: 1.225,
            efficiency: 0.5,
            k1v: -0.1704,
            k0v: 3.105,
        }
    }

    /// The ratio of commanded to produced thrust at voltage `v` (eq. 65's factor).
    pub fn thrust_ratio(&self, v: f64) -> f64 {
        self.k1v * v + self.k0v
    }
}

/// Physical parameters of the X quadrotor of seed 002.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadXParams {
    /// Total mass m (kg).
    pub mass_kg: f64,
    /// Principal moments of inertia, J = diag(..) (kg m^2).
    pub inertia_kgm2: [f64; 3],
    /// Arm length l (m), centre of mass to each rotor axis.
    pub arm_m: f64,
    /// Local gravity g (m/s^2).
    pub gravity_mps2: f64,
    /// Thrust map f(u) = k2 u^2 + k1 u + k0 of eq. (3): [k2, k1, k0] (N).
    pub thrust_map: [f64; 3],
    /// Drag-torque map tau(u) of eq. (4): [k2, k1, k0] (N m).
    pub torque_map: [f64; 3],
    /// Motor input range [u_min, u_max].
    pub input_range: [f64; 2],
    /// Motor time constant alpha_mot of eq. (6) (s).
    pub motor_time_constant_s: f64,
    /// Aerodynamics.
    pub drag: Drag,
    /// The battery, or none (the thrust then does not depend on a voltage).
    pub battery: Option<BatteryParams>,
}

impl QuadXParams {
    /// The reference vehicle (`scenarios/common/quad-x.toml`): m = 0.73 kg, J = diag(0.007, 0.007, 0.012) kg m^2,
    /// l = 0.17 m; on the ESC command u in [-1, 1] (seed 002's range; u = -1 stops the
    /// motor), f(u) = 1.375 u^2 + 3.6 u + 2.225 N (0 to 7.2 N) and tau(u) = 0.0239 u^2 +
    /// 0.06085 u + 0.03695 N m, so that kappa of (5) rises by 10 % over the range (0.01536 m
    /// at f -> 0, 0.01690 m at full thrust; Fig. 4's "about 10 %");
    /// alpha_mot = 0.02 s; D = diag(0.544, 0.386, 0) 1/s, k_h = 0.009 (the coefficients
    /// identified for the circle flights of Faessler et al., RA-L 2018); A = B = 0; the
    /// default 3S battery.
    pub const fn reference() -> Self {
        Self {
            mass_kg: 0.73,
            inertia_kgm2: [0.007, 0.007, 0.012],
            arm_m: 0.17,
            gravity_mps2: 9.81,
            thrust_map: [1.375, 3.6, 2.225],
            torque_map: [0.0239, 0.06085, 0.03695],
            input_range: [-1.0, 1.0],
            motor_time_constant_s: 0.02,
            drag: Drag {
                d: [0.544, 0.386, 0.0],
                k_h: 0.009,
                a_xy: [0.0; 2],
                b: [0.0; 3],
                rotor_inertia_kgm2: 0.0,
                rotor_speed_max_radps: 0.0,
            },
            battery: Some(BatteryParams::default_3s()),
        }
    }

    /// The weight m g (N).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// What the rigid-body dynamics need of the vehicle.
    pub const fn inertial(&self) -> crate::dynamics::Inertial {
        crate::dynamics::Inertial {
            mass_kg: self.mass_kg,
            inertia_kgm2: self.inertia_kgm2,
            gravity_mps2: self.gravity_mps2,
        }
    }
}
