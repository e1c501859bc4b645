//! The plant of seed 000's thrust-vectoring quadrotor (`tilt-quad`): the rigid body, the
//! rotors' spins and tilts through the actuator model, the sensors, the rotor faults.

use crate::actuator::Actuators as ActuatorModel;
use crate::sensors::Sensors;
use crate::world::{Ground, PlantFaults, TickOutputs};
use ipc_types::{Actuators, Esc, TICK_NS, Truth};
use scenario::Scenario;
use vehicle::Vector3;
use vehicle::dynamics::RigidBody;
use vehicle::rotation::{euler_from_quat, quat_to_array};
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::{RotorState, wrench_direct};

/// Whether a command can be applied: finite, spins not negative and below 1e5 rad/s.
pub fn command_of(a: &Actuators) -> Option<[RotorState; 4]> {
    let all = a
        .spin_radps
        .iter()
        .chain(a.tilt_eps_rad.iter())
        .chain(a.tilt_eta_rad.iter());
    if !all.clone().all(|v| v.is_finite()) || a.spin_radps.iter().any(|w| *w < 0.0 || *w > 1e5) {
        return None;
    }
    Some(std::array::from_fn(|k| RotorState {
        spin_radps: a.spin_radps[k],
        eps_rad: a.tilt_eps_rad[k],
        eta_rad: a.tilt_eta_rad[k],
    }))
}

/// The plant's state for a `tilt-quad`.
pub struct TiltQuadPlant {
    params: VehicleParams,
    body: RigidBody,
    model: ActuatorModel,
    command: [RotorState; 4],
    force: Vector3<f64>,
    torque: Vector3<f64>,
    /// The external force over the step that ended at the current tick (body frame): the
    /// accelerometer feels it like the rotors' force.
    external_b: Vector3<f64>,
    clamp_count: u64,
    late: u64,
    mask: u32,
    sensors: Sensors,
    faults: PlantFaults,
    stuck: [Option<RotorState>; 4],
    ground: Ground,
    integrator: scenario::Integrator,
}

impl TiltQuadPlant {
    /// The plant of a scenario at t = 0.
    pub fn new(sc: &Scenario, params: VehicleParams) -> Self {
        let mut model = ActuatorModel::new(params, sc.plant, sc.vehicle.actuator_limits());
        if sc.on_ground {
            // Motors stopped, the rotors upright.
            for r in &mut model.state {
                r.spin_radps = 0.0;
            }
        }
        let (force, torque) = wrench_direct(&params, &model.state);
        Self {
            params,
            body: RigidBody::from_x(&sc.initial),
            command: model.state,
            model,
            force,
            torque,
            external_b: Vector3::zeros(),
            clamp_count: 0,
            late: 0,
            mask: 0,
            sensors: Sensors::new(
                sc.sensors,
                sc.sensor_faults(),
                sc.seed,
                sc.vehicle.mass_kg(),
            ),
            faults: PlantFaults::of(sc),
            stuck: [None; 4],
            integrator: sc.plant.integrator,
            ground: Ground::at_start(sc),
        }
    }

    /// The truth, the rotor telemetry and the sensor samples of tick `t_ns` (the state the
    /// last [`PlantCore::advance`] reached).
    pub fn outputs(&mut self, t_ns: u64) -> TickOutputs {
        let felt = self.ground.felt(
            &self.body,
            self.force + self.external_b,
            self.params.mass_kg,
            self.params.gravity_mps2,
        );
        let readings = self.sensors.tick(t_ns, &self.body, &felt);
        let b = &self.body;
        let mut truth = Truth {
            pos_g_m: b.pos_g.into(),
            euler_rad: euler_from_quat(&b.quat_gb).into(),
            vel_g_mps: b.vel_g.into(),
            omega_b_radps: b.omega_b.into(),
            quat_gb: quat_to_array(&b.quat_gb),
            force_b_n: self.force.into(),
            torque_b_nm: self.torque.into(),
            clamp_count: self.clamp_count,
            late_commands: self.late,
            clamped_mask: self.mask,
            ground_contact: self.ground.flag(),
            ..Truth::default()
        };
        let mut esc = Esc::default();
        for k in 0..4 {
            let r = self.model.state[k];
            truth.rotor_thrust_n[k] = self.params.kf * r.spin_radps * r.spin_radps;
            esc.thrust_n[k] = truth.rotor_thrust_n[k];
            truth.spin_radps[k] = r.spin_radps;
            truth.tilt_eps_rad[k] = r.eps_rad;
            truth.tilt_eta_rad[k] = r.eta_rad;
            esc.spin_radps[k] = r.spin_radps;
            esc.tilt_eps_rad[k] = r.eps_rad;
            esc.tilt_eta_rad[k] = r.eta_rad;
        }
        TickOutputs {
            truth,
            esc,
            readings,
            battery: None,
            load_cell: None,
        }
    }

    /// The tick's command; false when it is refused (the previous one is held).
    pub fn command(&mut self, a: &Actuators) -> bool {
        match command_of(a) {
            Some(c) => {
                self.command = c;
                true
            }
            None => false,
        }
    }

    /// Realtime: the tick's command was late (the previous one is held).
    pub fn late(&mut self) {
        self.late += 1;
    }

    /// Advances from tick `t_ns` to the next: the actuators follow the command (clamped to
    /// their bounds when enforced), the rotor faults act, the perturbations push, RK4 (or
    /// `[plant] integrator = "euler"`) moves the body. Returns the mask of clamped actuator values.
    pub fn advance(&mut self, t_ns: u64) -> u32 {
        let dt = TICK_NS as f64 * 1e-9;
        self.mask = self.model.apply(&self.command, dt);
        for (k, lost) in self.faults.rotors_at(t_ns) {
            if lost {
                self.model.state[k].spin_radps = 0.0;
            } else {
                self.model.state[k] = *self.stuck[k].get_or_insert(self.model.state[k]);
            }
        }
        if self.mask != 0 {
            self.clamp_count += u64::from(self.mask.count_ones());
        }
        (self.force, self.torque) = wrench_direct(&self.params, &self.model.state);
        let (f_ext_g, tau_ext_b) = self.faults.external_at(t_ns);
        // The ground-frame force in body axes, at the attitude of the step's start (the
        // wrench is held over the step like the rotors').
        self.external_b = self.body.quat_gb.inverse() * f_ext_g;
        let (force, torque) = (self.force + self.external_b, self.torque + tau_ext_b);
        self.body = match self.integrator {
            scenario::Integrator::Rk4 => {
                self.body
                    .rk4_step(&self.params.inertial(), &force, &torque, dt)
            }
            scenario::Integrator::Euler => {
                self.body
                    .euler_step(&self.params.inertial(), &force, &torque, dt)
            }
        };
        self.ground.after_step(&mut self.body);
        self.mask
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::VehicleConfig;

    fn scenario(file: &str, extra: &str) -> Scenario {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).expect("a shipped scenario");
        Scenario::parse(&path, &format!("{text}\n{extra}")).expect("valid")
    }

    fn hover(core: &TiltQuadPlant) -> Actuators {
        let p = &core.params;
        Actuators {
            spin_radps: [p.hover_spin_radps(); 4],
            ..Actuators::default()
        }
    }

    fn tilt(sc: &Scenario) -> TiltQuadPlant {
        let VehicleConfig::TiltQuad(t) = sc.vehicle else {
            panic!("a tilt-quad scenario")
        };
        TiltQuadPlant::new(sc, t.params)
    }

    /// Flies `ticks` on the hover command; the truth of the last tick.
    fn fly(core: &mut TiltQuadPlant, ticks: u64) -> Truth {
        let mut last = Truth::default();
        for k in 0..ticks {
            let t = k * TICK_NS;
            last = core.outputs(t).truth;
            assert!(core.command(&hover(core)));
            core.advance(t);
        }
        last
    }

    /// The hover command holds the vehicle (the weight balanced, to the integrator's
    /// precision); a refused command leaves the previous one in force.
    #[test]
    fn hover_holds_and_a_bad_command_is_refused() {
        let sc = scenario("paper-b.toml", "");
        let mut c = tilt(&sc);
        let t = fly(&mut c, 500);
        assert!((t.pos_g_m[2] - 1.0).abs() < 1e-9, "{:?}", t.pos_g_m);
        let mut bad = hover(&c);
        bad.spin_radps[0] = f64::NAN;
        assert!(!c.command(&bad));
        bad.spin_radps[0] = -1.0;
        assert!(!c.command(&bad));
    }

    /// A 1 - cos gust of 10 N along y over 1 s from t = 0.1 s: the momentum it gives is its
    /// impulse, 5 N s (the mean of the profile is half the peak), so the velocity along y
    /// after it is 5 / m, with the hover thrust balancing the weight meanwhile.
    #[test]
    fn a_gust_gives_its_impulse() {
        let gust = "[[faults]]\nkind = \"wind-gust\"\nat-s = 0.1\nduration-s = 1.0\nforce-n = [0.0, 10.0, 0.0]\n";
        let sc = scenario("paper-b.toml", gust);
        let mut c = tilt(&sc);
        let t = fly(&mut c, 1200);
        let m = c.params.mass_kg;
        assert!(
            (t.vel_g_mps[1] - 5.0 / m).abs() < 1e-3 * 5.0 / m,
            "{:?}",
            t.vel_g_mps
        );
        assert!(t.vel_g_mps[0].abs() < 1e-9 && t.vel_g_mps[2].abs() < 1e-6);
    }

    /// A lost rotor stops from its fault on, whatever it is commanded; a stuck one keeps
    /// the state of the fault's first step (the step from its start tick), whatever it is
    /// commanded after.
    #[test]
    fn rotor_faults_override_the_command() {
        let faults = "[[faults]]\nkind = \"rotor-lost\"\nrotor = 2\nat-s = 0.01\n\
                      [[faults]]\nkind = \"rotor-stuck\"\nrotor = 3\nat-s = 0.01\n";
        let sc = scenario("paper-b.toml", faults);
        let mut c = tilt(&sc);
        fly(&mut c, 10);
        let mut cmd = hover(&c);
        cmd.spin_radps = [500.0; 4];
        c.command(&cmd);
        c.advance(10 * TICK_NS);
        cmd.spin_radps = [600.0; 4];
        for k in 11..20 {
            c.command(&cmd);
            c.advance(k * TICK_NS);
        }
        let t = c.outputs(20 * TICK_NS).truth;
        assert_eq!(t.spin_radps[1], 0.0);
        assert_eq!(t.spin_radps[2], 500.0);
        assert_eq!((t.spin_radps[0], t.spin_radps[3]), (600.0, 600.0));
    }
}
