//! What every vehicle's plant shares, whatever the airframe: the ground plane, the plant's
//! own faults (rotors stuck or lost) and the external perturbations, and what a tick gives.

use crate::sensors::Readings;
use ipc_types::{Esc, LoadCell, Truth};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use scenario::Scenario;
use scenario::faults::{Fault, FaultKind};
use scenario::load_cell::LoadCellConfig;
use vehicle::Vector3;
use vehicle::dynamics::RigidBody;

/// The ground plane z = 0 under a plant's body, whatever the airframe
/// ([`RigidBody::ground_contact`]): whether the body lies on it, and what its accelerometer
/// feels then.
#[derive(Debug, Clone, Copy, Default)]
pub struct Ground {
    on: bool,
}

impl Ground {
    /// The ground at the start: the body lies on it from t = 0 on a ground start.
    pub fn at_start(sc: &Scenario) -> Self {
        Self { on: sc.on_ground }
    }

    /// After a step: puts a body that went below the plane back on it, held.
    pub fn after_step(&mut self, body: &mut RigidBody) {
        self.on = body.ground_contact().is_some();
    }

    /// The force (body frame, N) the accelerometer feels: `force_b` in the air; on the
    /// ground the reaction balances everything, so m g, up.
    pub fn felt(
        &self,
        body: &RigidBody,
        force_b: Vector3<f64>,
        mass_kg: f64,
        g: f64,
    ) -> Vector3<f64> {
        if self.on {
            mass_kg * body.specific_force_at_rest_b(g)
        } else {
            force_b
        }
    }

    /// [`Truth::ground_contact`].
    pub fn flag(&self) -> u32 {
        u32::from(self.on)
    }
}

/// The plant's own faults and the external perturbations of a scenario, whatever the
/// airframe: the rotor faults (each rotor's state is the airframe's to hold) and the sum of
/// the perturbations' pushes.
pub struct PlantFaults {
    perturbations: Vec<Fault>,
    rotors: Vec<(usize, bool, Fault)>,
}

impl PlantFaults {
    /// The faults of a scenario that act in the plant.
    pub fn of(sc: &Scenario) -> Self {
        Self {
            perturbations: sc
                .faults
                .iter()
                .filter(|f| matches!(f.kind, FaultKind::Perturbation { .. }))
                .cloned()
                .collect(),
            rotors: sc
                .faults
                .iter()
                .filter_map(|f| match f.kind {
                    FaultKind::Rotor { rotor, lost } => Some((rotor - 1, lost, f.clone())),
                    _ => None,
                })
                .collect(),
        }
    }

    /// The rotor faults active at `t_ns`, in file order: (rotor index, lost; else stuck).
    pub fn rotors_at(&self, t_ns: u64) -> impl Iterator<Item = (usize, bool)> + '_ {
        self.rotors
            .iter()
            .filter(move |(_, _, f)| f.active(t_ns))
            .map(|(k, lost, _)| (*k, *lost))
    }

    /// The perturbations' force (ground frame, N) and torque (body frame, N m) at `t_ns`.
    pub fn external_at(&self, t_ns: u64) -> (Vector3<f64>, Vector3<f64>) {
        let (mut f_g, mut tau_b) = (Vector3::zeros(), Vector3::zeros());
        for f in &self.perturbations {
            if let Some((fg, tb)) = f.perturbation_at(t_ns) {
                f_g += Vector3::from(fg);
                tau_b += Vector3::from(tb);
            }
        }
        (f_g, tau_b)
    }
}

/// What the plant publishes for one tick.
#[derive(Debug, Clone)]
pub struct TickOutputs {
    /// `plant/truth`.
    pub truth: Truth,
    /// `plant/esc`.
    pub esc: Esc,
    /// The sensors' samples of the tick.
    pub readings: Readings,
    /// `plant/battery`, on its period, for a vehicle with a battery.
    pub battery: Option<ipc_types::Battery>,
    /// `plant/load-cell`, every tick of a load-cell experiment.
    pub load_cell: Option<ipc_types::LoadCell>,
}

/// The test stand of a `[load-cell]` experiment: the body held where it starts, one rotor
/// on the cell, the supply at the schedule's voltage.
pub struct Stand {
    /// The experiment.
    pub cfg: LoadCellConfig,
    /// The body, held.
    pub held: RigidBody,
    rng: Xoshiro256PlusPlus,
}

impl Stand {
    /// The stand of the scenario's `[load-cell]`, the body held at `body`; none without one.
    pub fn of(sc: &Scenario, body: RigidBody) -> Option<Self> {
        sc.load_cell.clone().map(|cfg| Self {
            cfg,
            held: body,
            rng: Xoshiro256PlusPlus::seed_from_u64(sc.seed ^ 0x10ad_ce11),
        })
    }

    /// The cell's sample of tick `t_ns` for the rotor's thrust `f` (N, along the cell's z)
    /// and drag torque `tau` (N m, about it): its noise and bias on each axis, read at most
    /// its range, and the supply's voltage (`lowest`: the vehicle's lowest input).
    pub fn sample(&mut self, t_ns: u64, f: f64, tau: f64, lowest: f64) -> LoadCell {
        let rng = &mut self.rng;
        let mut noise = |sigma: f64| Normal::new(0.0, sigma).map_or(0.0, |n| n.sample(rng));
        let c = &self.cfg;
        let (fb, tb) = (c.force_bias_n, c.torque_bias_nm);
        let (fs, ts) = (c.force_noise_n, c.torque_noise_nm);
        let force_n = [fb[0] + noise(fs), fb[1] + noise(fs), f + fb[2] + noise(fs)];
        let torque_nm = [
            tb[0] + noise(ts),
            tb[1] + noise(ts),
            tau + tb[2] + noise(ts),
        ];
        let (fr, tr) = (c.force_range_n, c.torque_range_nm);
        LoadCell {
            force_n: force_n.map(|v| v.clamp(-fr, fr)),
            torque_nm: torque_nm.map(|v| v.clamp(-tr, tr)),
            supply_v: c.at(t_ns, lowest).supply_v,
            rotor: c.rotor as u32 + 1,
            ..LoadCell::default()
        }
    }
}
