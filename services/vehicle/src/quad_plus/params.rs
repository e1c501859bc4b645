//! Parameters of the "+" quadcopter of seed 003. The paper gives the airframe (four arms at
//! right angles, Roxxy 2827-34 motors with 12x4.5 propellers, Modelcraft SP-BLC-22T ESCs, an
//! STM32F3 Discovery board at 100 Hz) but no mass, inertia or coefficient; the values here
//! are a plausible set for that class, each with where it comes from.

/// Physical parameters of the "+" quadcopter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadPlusParams {
    /// Total mass m (kg).
    pub mass_kg: f64,
    /// diag(I) of (12) (kg m^2), I_xx = I_yy.
    pub inertia_kgm2: [f64; 3],
    /// Arm length L, centre of mass to each motor axis (m).
    pub arm_m: f64,
    /// Thrust constant k of (2) (N s^2).
    pub k: f64,
    /// Yaw-torque constant b of (5) (N m s^2).
    pub b: f64,
    /// Linear friction k_d of (4) (N s/m).
    pub k_d: f64,
    /// Local gravity g (m/s^2).
    pub gravity_mps2: f64,
    /// The paper's Throttle2AV block: motor speed omega(u) = c2 u^2 + c1 u + c0 (rad/s) for
    /// the 0-100 throttle u, [c2, c1, c0].
    pub throttle_map: [f64; 3],
    /// First-order motor lag (s).
    pub motor_time_constant_s: f64,
}

impl QuadPlusParams {
    /// A quadcopter of the paper's class:
    /// - m = 1.4 kg: a 550 mm "+" frame with four 2827-34 motors (4 x 65 g), four 30 A ESCs
    ///   (4 x 25 g), a 3S 3000 mAh pack (250 g), board, radio and wiring;
    /// - L = 0.275 m: half of the 550 mm motor-to-motor span the 12-inch propellers need;
    /// - I_xx = I_yy = 2 m_m L^2 + I_body = 2 (0.09) 0.275^2 + 0.0065 = 0.0201 kg m^2 (motor
    ///   and ESC as point masses on the arms, the central body a 0.2 m, 0.9 kg plate),
    ///   I_zz = 4 m_m L^2 + 2 (0.0065) = 0.0402;
    /// - k = 1.9e-5 N s^2: 12 N of static thrust (what a 12x4.5 propeller makes on a 760 kV
    ///   motor at 11.1 V; the paper's "almost 70 N" is not possible for that motor and
    ///   propeller) at 795 rad/s, the loaded speed at full throttle;
    /// - b = 3.0e-7 N m s^2: a drag torque of 1.6 % of the thrust times 1 m, the ratio of
    ///   such propellers on a load cell (k b / k = 0.016 m);
    /// - k_d = 0.25 N s/m: the linear friction of (4) for a frontal area of about 0.05 m^2;
    /// - omega(u) = -0.03 u^2 + 10.95 u + 0 rad/s: a Throttle2AV fit concave like an ESC's
    ///   (795 rad/s at u = 100);
    /// - a motor lag of 0.05 s, a typical 12-inch propeller's spin-up constant.
    pub const fn seed003() -> Self {
        Self {
            mass_kg: 1.4,
            inertia_kgm2: [0.0201, 0.0201, 0.0402],
            arm_m: 0.275,
            k: 1.9e-5,
            b: 3.0e-7,
            k_d: 0.25,
            gravity_mps2: 9.81,
            throttle_map: [-0.03, 10.95, 0.0],
            motor_time_constant_s: 0.05,
        }
    }

    /// The weight m g (N).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// The motor speed of throttle `u` (rad/s), the throttle clamped to [0, 100].
    pub fn speed_of_throttle(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 100.0);
        let [c2, c1, c0] = self.throttle_map;
        ((c2 * u + c1) * u + c0).max(0.0)
    }

    /// The throttle that gives motor speed `w` (the map's inverse on [0, 100]).
    pub fn throttle_of_speed(&self, w: f64) -> f64 {
        let [c2, c1, c0] = self.throttle_map;
        let u = if c2.abs() < 1e-12 {
            (w - c0) / c1
        } else {
            let disc = c1 * c1 - 4.0 * c2 * (c0 - w);
            if disc <= 0.0 {
                100.0
            } else {
                (-c1 + disc.sqrt()) / (2.0 * c2)
            }
        };
        u.clamp(0.0, 100.0)
    }

    /// The largest motor speed (rad/s), at full throttle.
    pub fn speed_max_radps(&self) -> f64 {
        self.speed_of_throttle(100.0)
    }

    /// The motor speed of a level hover (rad/s): 4 k omega^2 = m g.
    pub fn hover_speed_radps(&self) -> f64 {
        (self.weight_n() / (4.0 * self.k)).sqrt()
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
