//! The plant of a `quad-x` (seed 002): the rigid body with rotor drag and four first-order
//! rotors ([`vehicle::quad_x::dynamics`]), driven by the motor inputs of `mixer/actuators`
//! through the thrust map (3) at the battery's voltage (section 4.4), the battery drained by
//! the rotors' power, the sensors, the rotor faults and the perturbations.

use crate::sensors::Sensors;
use crate::world::{Ground, PlantFaults, Stand, TickOutputs};
use ipc_types::{Actuators, Battery as BatteryMsg, Esc, LoadCell, TICK_NS, Truth, saturation};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use scenario::Scenario;
use scenario::quad_x::QuadXConfig;
use vehicle::Vector3;
use vehicle::dynamics::RigidBody;
use vehicle::quad_x::QuadXParams;
use vehicle::quad_x::dynamics::{Battery, External, QuadXState};
use vehicle::rotation::{euler_from_quat, quat_to_array};

/// The battery sensor's period (100 Hz).
const BATTERY_PERIOD_NS: u64 = 10_000_000;

/// The plant's state for a `quad-x`.
pub struct QuadXPlant {
    params: QuadXParams,
    state: QuadXState,
    battery: Option<Battery>,
    battery_rng: Xoshiro256PlusPlus,
    /// The voltage sensor's noise (V, one sigma: `[sensors.battery] noise-v`).
    battery_noise_v: f64,
    /// Motor inputs in force.
    input: [f64; 4],
    /// The external force over the step that ended at the current tick, body frame.
    external_b: Vector3<f64>,
    clamp_count: u64,
    late: u64,
    mask: u32,
    sensors: Sensors,
    faults: PlantFaults,
    stuck: [Option<f64>; 4],
    ground: Ground,
    /// The load-cell experiment: the stand, the cell's noise and the held body.
    stand: Option<Stand>,
}

impl QuadXPlant {
    /// At the scenario's initial position, level, at rest, the rotors at hover thrust and
    /// the motor inputs that hold it (stopped, on a ground start).
    pub fn new(sc: &Scenario, q: &QuadXConfig) -> Self {
        let p = q.params;
        let body = RigidBody::from_x(&sc.initial);
        let battery = p.battery.map(Battery::new);
        // On a ground start, the motors stopped: the lowest input, no thrust.
        let hover = if sc.on_ground {
            0.0
        } else {
            p.weight_n() / 4.0
        };
        let ratio = battery.map_or(1.0, |b| b.params.thrust_ratio(b.voltage_v));
        let u = if sc.on_ground {
            p.input_range[0]
        } else {
            p.input_of_thrust(hover * ratio)
        };
        Self {
            params: p,
            state: QuadXState {
                body,
                thrust_n: [hover; 4],
            },
            battery,
            battery_rng: Xoshiro256PlusPlus::seed_from_u64(sc.seed ^ 0xba77_e12e),
            battery_noise_v: sc.sensors.battery.noise_v,
            input: [u; 4],
            external_b: Vector3::zeros(),
            clamp_count: 0,
            late: 0,
            mask: 0,
            sensors: Sensors::new(sc.sensors, sc.sensor_faults(), sc.seed, p.mass_kg),
            faults: PlantFaults::of(sc),
            stuck: [None; 4],
            ground: Ground::at_start(sc),
            stand: Stand::of(sc, body),
        }
        .on_stand()
    }

    /// On the stand: every rotor stopped at the start, the supply's voltage on the pack.
    fn on_stand(mut self) -> Self {
        if let Some(s) = &self.stand {
            let lowest = self.params.input_range[0];
            self.state.thrust_n = [0.0; 4];
            self.input = [lowest; 4];
            if let Some(b) = &mut self.battery {
                b.voltage_v = s.cfg.at(0, lowest).supply_v;
            }
        }
        self
    }

    /// The cell's sample of tick `t_ns`: the rotor's thrust and drag torque.
    fn load_cell(&mut self, t_ns: u64) -> Option<LoadCell> {
        let s = self.stand.as_mut()?;
        let k = s.cfg.rotor;
        let f = self.state.thrust_n[k];
        // Rotors 1 and 3 turn so that their drag torque on the body is +z (rotor.rs).
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let tau = sign * self.params.rotor_torque(f);
        Some(s.sample(t_ns, f, tau, self.params.input_range[0]))
    }

    /// The truth, the rotor telemetry, the sensors and the battery of tick `t_ns`.
    pub fn outputs(&mut self, t_ns: u64) -> TickOutputs {
        let loads = self.state.loads(&self.params);
        let b = &self.state.body;
        let felt = self.ground.felt(
            b,
            loads.force_b + self.external_b,
            self.params.mass_kg,
            self.params.gravity_mps2,
        );
        let readings = self.sensors.tick(t_ns, b, &felt);
        let truth = Truth {
            pos_g_m: b.pos_g.into(),
            euler_rad: euler_from_quat(&b.quat_gb).into(),
            vel_g_mps: b.vel_g.into(),
            omega_b_radps: b.omega_b.into(),
            quat_gb: quat_to_array(&b.quat_gb),
            force_b_n: loads.force_b.into(),
            torque_b_nm: (loads.rotor_torque_b + loads.aero_torque_b).into(),
            clamp_count: self.clamp_count,
            late_commands: self.late,
            clamped_mask: self.mask,
            ground_contact: self.ground.flag(),
            rotor_thrust_n: self.state.thrust_n,
            ..Truth::default()
        };
        let esc = Esc {
            thrust_n: self.state.thrust_n,
            ..Esc::default()
        };
        let battery = match &self.battery {
            Some(bat) if t_ns.is_multiple_of(BATTERY_PERIOD_NS) => {
                let noise = Normal::new(0.0, self.battery_noise_v)
                    .map_or(0.0, |n| n.sample(&mut self.battery_rng));
                Some(BatteryMsg {
                    voltage_v: bat.voltage_v + noise,
                    current_a: bat.current_a,
                    used_ah: bat.used_ah,
                    open_circuit_v: bat.open_circuit_v(),
                    ..BatteryMsg::default()
                })
            }
            _ => None,
        };
        TickOutputs {
            truth,
            esc,
            readings,
            battery,
            load_cell: self.load_cell(t_ns),
        }
    }

    /// The tick's command; false when it is refused (not finite: the previous one is held).
    /// Inputs outside the range are clamped to it, counted.
    pub fn command(&mut self, a: &Actuators) -> bool {
        if !a.motor_input.iter().all(|u| u.is_finite()) {
            return false;
        }
        let [lo, hi] = self.params.input_range;
        self.mask = 0;
        for k in 0..4 {
            let u = a.motor_input[k];
            if !(lo..=hi).contains(&u) {
                self.mask |= saturation::rotor_bit(k + 1, 0);
            }
            self.input[k] = u.clamp(lo, hi);
        }
        true
    }

    /// Realtime: the tick's command was late (the previous one is held).
    pub fn late(&mut self) {
        self.late += 1;
    }

    /// Advances from tick `t_ns` to the next; returns the mask of clamped inputs.
    pub fn advance(&mut self, t_ns: u64) -> u32 {
        let dt = TICK_NS as f64 * 1e-9;
        if self.mask != 0 {
            self.clamp_count += u64::from(self.mask.count_ones());
        }
        let mut target: [f64; 4] = std::array::from_fn(|k| {
            let f = self.params.thrust_of_input(self.input[k]);
            self.battery.as_ref().map_or(f, |b| b.produced(f))
        });
        for (k, lost) in self.faults.rotors_at(t_ns) {
            if lost {
                target[k] = 0.0;
                self.state.thrust_n[k] = 0.0;
            } else {
                target[k] = *self.stuck[k].get_or_insert(self.state.thrust_n[k]);
            }
        }
        if let Some(s) = &self.stand {
            // The supply: the voltage the schedule sets, no sag. The rotor on the cell
            // makes thrust only while powered (nothing in the tare); the others stay off.
            let at = s.cfg.at(t_ns, self.params.input_range[0]);
            let produced = |f: f64, b: &Option<Battery>| match b {
                Some(b) => f / b.params.thrust_ratio(at.supply_v),
                None => f,
            };
            target = [0.0; 4];
            if at.powered {
                target[s.cfg.rotor] = produced(
                    self.params.thrust_of_input(self.input[s.cfg.rotor]),
                    &self.battery,
                );
            }
            if let Some(b) = &mut self.battery {
                b.voltage_v = at.supply_v;
            }
            self.state = self
                .state
                .rk4_step(&self.params, &target, &External::default(), dt);
            // Held: the rotors' thrust evolves (6), the body does not move.
            self.state.body = s.held;
            let mask = self.mask;
            self.mask = 0;
            return mask;
        }
        let (force_g, torque_b) = self.faults.external_at(t_ns);
        let ext = External { force_g, torque_b };
        self.external_b = self.state.body.quat_gb.inverse() * ext.force_g;
        if let Some(b) = &mut self.battery {
            b.step(b.power_w(&self.state.thrust_n), dt);
        }
        self.state = self.state.rk4_step(&self.params, &target, &ext, dt);
        self.ground.after_step(&mut self.state.body);
        let mask = self.mask;
        self.mask = 0;
        mask
    }
}
