//! The plant of a `quad-plus` (seed 003): the rigid body with linear friction and four
//! motors whose speed follows the throttle's Throttle2AV map with a first-order lag
//! ([`vehicle::quad_plus::model`]), the sensors, the rotor faults and the perturbations.

use crate::sensors::Sensors;
use crate::world::{Ground, PlantFaults, Stand, TickOutputs};
use ipc_types::{Actuators, Esc, LoadCell, TICK_NS, Truth, saturation};
use scenario::Scenario;
use scenario::quad_plus::PlantModel;
use scenario::quad_plus::QuadPlusConfig;
use vehicle::Vector3;
use vehicle::dynamics::RigidBody;
use vehicle::quad_plus::QuadPlusParams;
use vehicle::quad_plus::lagrange::LagrangeState;
use vehicle::quad_plus::model::{QuadPlusState, YAW_SIGN, wrench_of_speeds};
use vehicle::rotation::{euler_from_quat, quat_to_array};

/// The plant's state for a `quad-plus`.
pub struct QuadPlusPlant {
    params: QuadPlusParams,
    state: QuadPlusState,
    /// Throttles in force (0-100).
    throttle: [f64; 4],
    external_b: Vector3<f64>,
    clamp_count: u64,
    late: u64,
    mask: u32,
    sensors: Sensors,
    faults: PlantFaults,
    stuck: [Option<f64>; 4],
    ground: Ground,
    /// `[vehicle] model = "euler-lagrange"`: the state in those coordinates, which `state`
    /// mirrors after each step.
    lagrange: Option<LagrangeState>,
    /// The load-cell experiment (seed 003's throttle-to-thrust measurements): the stand.
    stand: Option<Stand>,
}

impl QuadPlusPlant {
    /// At the scenario's initial state, the motors at hover speed (stopped on a ground
    /// start, or on the stand).
    pub fn new(sc: &Scenario, q: &QuadPlusConfig) -> Self {
        let p = q.params;
        let w = if sc.on_ground || sc.load_cell.is_some() {
            0.0
        } else {
            p.hover_speed_radps()
        };
        let body = RigidBody::from_x(&sc.initial);
        Self {
            lagrange: (q.model == PlantModel::EulerLagrange)
                .then(|| LagrangeState::of(&body, [w; 4])),
            params: p,
            state: QuadPlusState {
                body: RigidBody::from_x(&sc.initial),
                speed_radps: [w; 4],
            },
            throttle: [p.throttle_of_speed(w); 4],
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
    }

    /// The cell's sample of tick `t_ns`: the rotor's thrust k w^2 of (2) and drag torque
    /// b w^2 of (5), with the sign (6) gives it on the body.
    fn load_cell(&mut self, t_ns: u64) -> Option<LoadCell> {
        let s = self.stand.as_mut()?;
        let k = s.cfg.rotor;
        let w = self.state.speed_radps[k];
        let (f, tau) = (self.params.k * w * w, YAW_SIGN[k] * self.params.b * w * w);
        Some(s.sample(t_ns, f, tau, 0.0))
    }

    /// The truth, the telemetry and the sensors of tick `t_ns`.
    pub fn outputs(&mut self, t_ns: u64) -> TickOutputs {
        let p = &self.params;
        let b = &self.state.body;
        let specific = self.state.specific_force_b(p) * p.mass_kg;
        let felt = self
            .ground
            .felt(b, specific + self.external_b, p.mass_kg, p.gravity_mps2);
        let readings = self.sensors.tick(t_ns, b, &felt);
        let (_, tau) = wrench_of_speeds(p, &self.state.speed_radps);
        let w = self.state.speed_radps;
        let thrust = w.map(|x| p.k * x * x);
        let truth = Truth {
            pos_g_m: b.pos_g.into(),
            euler_rad: euler_from_quat(&b.quat_gb).into(),
            vel_g_mps: b.vel_g.into(),
            omega_b_radps: b.omega_b.into(),
            quat_gb: quat_to_array(&b.quat_gb),
            spin_radps: w,
            force_b_n: specific.into(),
            torque_b_nm: tau.into(),
            clamp_count: self.clamp_count,
            late_commands: self.late,
            clamped_mask: self.mask,
            ground_contact: self.ground.flag(),
            rotor_thrust_n: thrust,
            ..Truth::default()
        };
        let esc = Esc {
            spin_radps: w,
            thrust_n: thrust,
            ..Esc::default()
        };
        TickOutputs {
            truth,
            esc,
            readings,
            battery: None,
            load_cell: self.load_cell(t_ns),
        }
    }

    /// The tick's command (throttles in `motor_input`); false when it is not finite.
    /// Throttles outside 0-100 are clamped, counted.
    pub fn command(&mut self, a: &Actuators) -> bool {
        if !a.motor_input.iter().all(|u| u.is_finite()) {
            return false;
        }
        self.mask = 0;
        for k in 0..4 {
            let u = a.motor_input[k];
            if !(0.0..=100.0).contains(&u) {
                self.mask |= saturation::rotor_bit(k + 1, 0);
            }
            self.throttle[k] = u.clamp(0.0, 100.0);
        }
        true
    }

    /// Realtime: the tick's command was late.
    pub fn late(&mut self) {
        self.late += 1;
    }

    /// Advances from tick `t_ns` to the next; the mask of clamped throttles.
    pub fn advance(&mut self, t_ns: u64) -> u32 {
        let dt = TICK_NS as f64 * 1e-9;
        if self.mask != 0 {
            self.clamp_count += u64::from(self.mask.count_ones());
        }
        let mut cmd = self.throttle.map(|u| self.params.speed_of_throttle(u));
        for (k, lost) in self.faults.rotors_at(t_ns) {
            if lost {
                cmd[k] = 0.0;
                self.state.speed_radps[k] = 0.0;
            } else {
                cmd[k] = *self.stuck[k].get_or_insert(self.state.speed_radps[k]);
            }
        }
        if let Some(s) = &self.stand {
            // The rotor on the cell turns while powered (nothing in the tare); the others
            // stay off. The body is held: the motors' lag (the speed's first order) runs.
            let at = s.cfg.at(t_ns, 0.0);
            let mut on = [0.0; 4];
            if at.powered {
                on[s.cfg.rotor] = cmd[s.cfg.rotor];
            }
            let held = s.held;
            self.state =
                self.state
                    .rk4_step(&self.params, &on, &Vector3::zeros(), &Vector3::zeros(), dt);
            self.state.body = held;
            let mask = self.mask;
            self.mask = 0;
            return mask;
        }
        let (f_g, tau_b) = self.faults.external_at(t_ns);
        self.external_b = self.state.body.quat_gb.inverse() * f_g;
        match self.lagrange {
            None => self.state = self.state.rk4_step(&self.params, &cmd, &f_g, &tau_b, dt),
            Some(mut el) => {
                // A lost rotor's speed was zeroed on `state` above.
                el.speed_radps = self.state.speed_radps;
                let Some(next) = el.rk4_step(&self.params, &cmd, &f_g, &tau_b, dt) else {
                    // The Z-Y-X angles' gimbal lock: M = W^T I W cannot be inverted.
                    eprintln!(
                        "plant: the euler-lagrange model reached theta = {:.4} rad at t = {:.3} s, within {} of cos theta = 0, where its mass matrix W^T I W is singular; fly [vehicle] model = \"newton-euler\" through such attitudes",
                        el.eta[1],
                        t_ns as f64 * 1e-9,
                        vehicle::quad_plus::lagrange::SINGULAR_COS
                    );
                    std::process::exit(3);
                };
                self.lagrange = Some(next);
                self.state = QuadPlusState {
                    body: next.body(),
                    speed_radps: next.speed_radps,
                };
            }
        }
        self.ground.after_step(&mut self.state.body);
        if self.ground.flag() != 0
            && let Some(el) = &mut self.lagrange
        {
            // The ground moved the body: the angles' state follows it.
            *el = LagrangeState::of(&self.state.body, self.state.speed_radps);
        }
        let mask = self.mask;
        self.mask = 0;
        mask
    }
}
