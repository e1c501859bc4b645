//! Control allocation: the rotor thrusts z with Gamma z = u (seed 000 eq. 8) nearest to
//! z_ref (hover, non-vectored) inside each rotor's admissible set, and where u cannot be
//! achieved, the achievable wrench nearest to it by priorities.
//!
//! 1. Closed form, while no limit is active: the minimum-norm correction
//!    z = z_ref + Gamma^+ (u - Gamma z_ref), Gamma^+ = Gamma^T (Gamma Gamma^T)^-1, is the
//!    minimiser of |z - z_ref|^2 subject to Gamma z = u; when it lies inside every rotor's
//!    set it is the answer.
//! 2. Otherwise one second-order cone program (Clarabel): min |z - z_ref|^2 subject to
//!    Gamma z = u and z_i in C (the convex set of [`vehicle::tilt_quad::rotor::RotorSet`]: a norm
//!    cone for omega^max and half-spaces for the tilts).
//! 3. When that is infeasible, the priorities of seed 002 section 4.2.4 carried over to this
//!    vehicle, as a lexicographic cascade of SOCPs. Seed 002 keeps roll and pitch torque
//!    first (they steer the thrust), the collective thrust second and yaw last. Here the
//!    thrust is a 3-vector: its body-z part is what holds the vehicle up, so it takes the
//!    collective thrust's place; the horizontal force the tilting rotors add comes next,
//!    before yaw, which moves nothing. Stage k minimises the residual of group k,
//!    |S_k (Gamma z - u)|, keeping each earlier group within its optimum (plus 1e-5
//!    relative) by a norm cone; a last stage picks, among those, z nearest to z_ref:
//!    (tau_x, tau_y) > f_z > (f_x, f_y) > tau_z.
//!
//! The thrusts are then turned into (omega_i, eps_i, eta_i) by the inverse of eq. (7), and
//! clamped to the bounds (a no-op up to the solver's tolerance).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use ipc_types::{alloc_method, saturation};
use nalgebra::{SMatrix, Vector3};
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::{
    Gamma, RotorSet, RotorState, Thrusts12, Wrench6, gamma, hover_thrusts, rotor_of,
    rotor_state_from_thrust, thrust_vector, within_bounds,
};

/// Relative slack by which a lower-priority stage may give up a higher group's optimum:
/// small against any wrench that matters, large enough to leave the interior-point solver
/// a feasible set with an interior.
const CASCADE_SLACK: f64 = 1e-5;

/// Rows of u in priority order, highest first.
pub const PRIORITY_GROUPS: [&[usize]; 4] = [&[3, 4], &[2], &[0, 1], &[5]];

/// The result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// The commanded actuator state, inside the bounds when limits are on.
    pub rotors: [RotorState; 4],
    /// The actuator state of the unconstrained allocation (the demand).
    pub demand: [RotorState; 4],
    /// The wrench the command achieves, Gamma z(rotors).
    pub achieved: Wrench6,
    /// Flags of [`ipc_types::saturation`].
    pub saturation: u32,
    /// One of [`ipc_types::alloc_method`].
    pub method: u32,
    /// Cone programs solved (`quad-x`: iterations of the kappa fixed point).
    pub qp_solves: u32,
    /// `quad-x`: motor inputs (zero for a tilt-quad).
    pub motor_input: [f64; 4],
    /// `quad-x`: rotor thrusts commanded, after saturation (N).
    pub thrust_n: [f64; 4],
    /// `quad-x`: rotor thrusts of the unsaturated mixing (N).
    pub demand_thrust_n: [f64; 4],
}

impl Default for Allocation {
    /// Every rotor stopped and untilted, nothing achieved.
    fn default() -> Self {
        let off = RotorState {
            spin_radps: 0.0,
            eps_rad: 0.0,
            eta_rad: 0.0,
        };
        Self {
            rotors: [off; 4],
            demand: [off; 4],
            achieved: Wrench6::zeros(),
            saturation: 0,
            method: 0,
            qp_solves: 0,
            motor_input: [0.0; 4],
            thrust_n: [0.0; 4],
            demand_thrust_n: [0.0; 4],
        }
    }
}

/// The allocator of one vehicle.
pub struct Allocator {
    params: VehicleParams,
    /// The allocation's mapping: Gamma, with the failed rotor's columns zeroed.
    gamma: Gamma,
    /// Gamma of every rotor, for the wrench a command achieves.
    gamma_full: Gamma,
    /// A failed rotor (0-based) and its measured state: its thrust is counted, not allocated.
    failed: Option<(usize, RotorState)>,
    gamma_pinv: SMatrix<f64, 12, 6>,
    z_ref: Thrusts12,
    set: RotorSet,
    limits: bool,
    previous: [RotorState; 4],
    /// The SOCPs, built once with a fixed sparsity pattern and updated in place (`None` when
    /// limits are off or Clarabel refused the setup).
    exact: Option<Socp>,
    cascade: Option<Socp>,
}

/// One Clarabel problem whose structure (P pattern, A, cones) never changes: each solve
/// updates P's values, q and b in place, so the KKT pattern and its symbolic factorisation
/// are reused.
struct Socp {
    solver: DefaultSolver<f64>,
    b: Vec<f64>,
}

impl Allocator {
    /// An allocator; `limits` false applies the unconstrained solution as it is.
    pub fn new(params: VehicleParams, limits: bool) -> Self {
        Self::build(params, limits, None)
    }

    /// An allocator for the vehicle with rotor `k` (0-based) failed, now in `state`: the
    /// other three rotors make u minus what rotor `k` makes. With tilting rotors, three
    /// still span the six wrench directions (9 thrust components, Gamma restricted to them
    /// keeps rank 6), so the closed form and the cone programs work unchanged.
    pub fn with_failed_rotor(
        params: VehicleParams,
        limits: bool,
        k: usize,
        state: RotorState,
    ) -> Self {
        Self::build(params, limits, Some((k, state)))
    }

    /// Updates the failed rotor's measured state.
    pub fn set_failed_state(&mut self, state: RotorState) {
        if let Some((_, s)) = &mut self.failed {
            *s = state;
        }
    }

    /// The failed rotor (0-based), if any.
    pub fn failed_rotor(&self) -> Option<usize> {
        self.failed.map(|(k, _)| k)
    }

    fn build(params: VehicleParams, limits: bool, failed: Option<(usize, RotorState)>) -> Self {
        let full = gamma(&params);
        let mut g = full;
        if let Some((k, _)) = failed {
            g.fixed_columns_mut::<3>(3 * k).fill(0.0);
        }
        let ggt = g * g.transpose();
        // Gamma has full row rank for the x-shaped vehicle (tested in `vehicle::tilt_quad::rotor`).
        let inv = ggt.try_inverse().unwrap_or_else(SMatrix::zeros);
        let hover = RotorState {
            spin_radps: params.hover_spin_radps(),
            eps_rad: 0.0,
            eta_rad: 0.0,
        };
        let mut a = Self {
            params,
            gamma: g,
            gamma_full: full,
            failed,
            gamma_pinv: g.transpose() * inv,
            z_ref: hover_thrusts(&params),
            set: RotorSet::new(&params),
            limits,
            previous: [hover; 4],
            exact: None,
            cascade: None,
        };
        if limits {
            let z_ref = a.z_ref;
            let mut exact = a.admissible_constraints();
            exact.push_zero(&a.gamma, &Wrench6::zeros());
            a.exact = Socp::new(&identity_objective(), &(-2.0 * z_ref), exact);
            let mut cascade = a.admissible_constraints();
            for group in PRIORITY_GROUPS {
                cascade.push_residual_cone(&a.gamma, &Wrench6::zeros(), group, 1.0);
            }
            a.cascade = Socp::new(&identity_objective(), &(-2.0 * z_ref), cascade);
        }
        a
    }

    /// Rows of A before the residual cones of the cascade.
    fn admissible_rows(&self) -> usize {
        4 * (self.set.half_spaces.len() + 4)
    }

    /// A bound on |S_G (Gamma z - u)| over the whole admissible set: the residual cone of a
    /// group not yet optimised gets it, so it never binds (and b stays well scaled).
    fn inactive_bound(&self, u: &Wrench6, group: &[usize]) -> f64 {
        let ug: f64 = group.iter().map(|&i| u[i] * u[i]).sum::<f64>().sqrt();
        let gamma_g: f64 = group
            .iter()
            .map(|&i| self.gamma.row(i).norm_squared())
            .sum::<f64>()
            .sqrt();
        2.0 * (ug + gamma_g * 2.0 * self.set.thrust_max_n) + 1.0
    }

    /// The rotor states of the last command.
    pub fn previous(&self) -> &[RotorState; 4] {
        &self.previous
    }

    fn states_of(&self, z: &Thrusts12) -> [RotorState; 4] {
        std::array::from_fn(|k| {
            rotor_state_from_thrust(&self.params, &rotor_of(z, k), &self.previous[k])
        })
    }

    fn wrench_of(&self, rotors: &[RotorState; 4]) -> Wrench6 {
        let z = vehicle::tilt_quad::rotor::stack(&std::array::from_fn(|k| {
            thrust_vector(&self.params, &rotors[k])
        }));
        self.gamma_full * z
    }

    /// Allocates the wrench `u`, which must be finite.
    pub fn allocate(&mut self, u_cmd: &Wrench6) -> Allocation {
        // A failed rotor makes what it makes: the others make the rest.
        let u = &match self.failed {
            Some((k, s)) => {
                u_cmd - self.gamma_full.fixed_columns::<3>(3 * k) * thrust_vector(&self.params, &s)
            }
            None => *u_cmd,
        };
        let z_unc = self.z_ref + self.gamma_pinv * (u - self.gamma * self.z_ref);
        let demand = self.states_of(&z_unc);
        let mut flags = 0;
        for (k, r) in demand.iter().enumerate() {
            let p = &self.params;
            if r.spin_radps > p.spin_max_radps || r.spin_radps < p.spin_min_radps {
                flags |= saturation::rotor_bit(k + 1, 0);
            }
            if r.eps_rad > p.eps_max_rad || r.eps_rad < p.eps_min_rad {
                flags |= saturation::rotor_bit(k + 1, 1);
            }
            if r.eta_rad > p.eta_max_rad || r.eta_rad < p.eta_min_rad {
                flags |= saturation::rotor_bit(k + 1, 2);
            }
        }
        let (z, method, solves) = if !self.limits {
            flags |= saturation::LIMITS_OFF;
            (Some(z_unc), alloc_method::UNCONSTRAINED, 0)
        } else if (0..4).all(|k| self.set.violation(&rotor_of(&z_unc, k)) <= 0.0) {
            (Some(z_unc), alloc_method::CLOSED_FORM, 0)
        } else {
            match self.solve_exact(u) {
                (Some(z), _) => (Some(z), alloc_method::QP, 1),
                (None, tried) => {
                    flags |= saturation::WRENCH_NOT_ACHIEVED;
                    let (z, n) = self.solve_prioritised(u);
                    (z, alloc_method::PRIORITISED, tried + n)
                }
            }
        };
        let (rotors, method) = match z {
            Some(z) => {
                let mut r = self.states_of(&z);
                if self.limits {
                    let p = self.params;
                    for s in &mut r {
                        s.spin_radps = s.spin_radps.clamp(p.spin_min_radps, p.spin_max_radps);
                        s.eps_rad = s.eps_rad.clamp(p.eps_min_rad, p.eps_max_rad);
                        s.eta_rad = s.eta_rad.clamp(p.eta_min_rad, p.eta_max_rad);
                    }
                }
                (r, method)
            }
            None => {
                flags |= saturation::SOLVER_FAILED;
                (self.previous, alloc_method::HELD)
            }
        };
        let (mut rotors, mut demand) = (rotors, demand);
        if let Some((k, s)) = self.failed {
            rotors[k] = s;
            demand[k] = s;
            flags |= saturation::rotor_failed(k + 1);
        }
        self.previous = rotors;
        Allocation {
            rotors,
            demand,
            achieved: self.wrench_of(&rotors),
            saturation: flags,
            method,
            qp_solves: solves,
            ..Allocation::default()
        }
    }

    /// min |z - z_ref|^2 s.t. Gamma z = u, z_i in C. `None` when infeasible or unsolved;
    /// with the number of cone programs solved (0 when a cheap certificate settles it).
    fn solve_exact(&mut self, u: &Wrench6) -> (Option<Thrusts12>, u32) {
        // A cheap certificate of infeasibility: the rotors cannot make more than 4 f_max.
        let f = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        if f > 4.0 * self.set.thrust_max_n {
            return (None, 0);
        }
        let rows = self.admissible_rows();
        let Some(socp) = self.exact.as_mut() else {
            return (None, 0);
        };
        socp.b[rows..rows + 6].copy_from_slice(u.as_slice());
        let z = socp.solve(None).filter(|z| {
            let residual = (self.gamma * z - u).norm();
            residual <= 1e-6 * (1.0 + u.norm())
        });
        (z, 1)
    }

    /// The lexicographic cascade of [`PRIORITY_GROUPS`], then nearest z_ref. Each stage's
    /// solution is feasible for every later stage's constraints up to the slack, so when a
    /// later stage fails numerically (its feasible set can be very thin) the last solution
    /// found is kept: it still honours every priority solved so far.
    fn solve_prioritised(&mut self, u: &Wrench6) -> (Option<Thrusts12>, u32) {
        let mut offsets = [0usize; 4];
        let mut row = self.admissible_rows();
        let bounds: [f64; 4] = std::array::from_fn(|k| self.inactive_bound(u, PRIORITY_GROUPS[k]));
        let (gamma, z_ref) = (self.gamma, self.z_ref);
        let Some(socp) = self.cascade.as_mut() else {
            return (None, 0);
        };
        for (k, group) in PRIORITY_GROUPS.iter().enumerate() {
            offsets[k] = row;
            socp.b[row] = bounds[k];
            for (j, &i) in group.iter().enumerate() {
                socp.b[row + 1 + j] = -u[i];
            }
            row += 1 + group.len();
        }
        let mut best: Option<Thrusts12> = None;
        let mut solves = 0;
        for (k, group) in PRIORITY_GROUPS.iter().enumerate() {
            let (p, q) = residual_objective(&gamma, u, group);
            solves += 1;
            let Some(z) = socp.solve(Some((&p, &q))) else {
                return (best, solves);
            };
            let res = group_residual(&gamma, u, group, &z);
            let ug: f64 = group.iter().map(|&i| u[i] * u[i]).sum::<f64>().sqrt();
            socp.b[offsets[k]] = res + CASCADE_SLACK * (1.0 + ug);
            best = Some(z);
        }
        solves += 1;
        let last = socp.solve(Some((&identity_objective(), &(-2.0 * z_ref))));
        (last.or(best), solves)
    }

    fn admissible_constraints(&self) -> Constraints {
        let mut c = Constraints::default();
        for k in 0..4 {
            for h in &self.set.half_spaces {
                let mut row = [0.0; 12];
                row[3 * k..3 * k + 3].copy_from_slice(h.a.as_slice());
                c.rows.push((row, h.b));
            }
            c.cones
                .push(SupportedConeT::NonnegativeConeT(self.set.half_spaces.len()));
            // (|z_k| <= f_max) as s = (f_max, z_k) in the second-order cone.
            c.rows.push(([0.0; 12], self.set.thrust_max_n));
            for d in 0..3 {
                let mut row = [0.0; 12];
                row[3 * k + d] = -1.0;
                c.rows.push((row, 0.0));
            }
            c.cones.push(SupportedConeT::SecondOrderConeT(4));
        }
        c
    }
}

/// |S_G (Gamma z - u)|.
pub fn group_residual(g: &Gamma, u: &Wrench6, group: &[usize], z: &Thrusts12) -> f64 {
    let r = g * z - u;
    group.iter().map(|&i| r[i] * r[i]).sum::<f64>().sqrt()
}

/// Rows `A x + s = b` of Clarabel, with their cones in order.
#[derive(Default)]
struct Constraints {
    rows: Vec<([f64; 12], f64)>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Constraints {
    /// Gamma z = u.
    fn push_zero(&mut self, g: &Gamma, u: &Wrench6) {
        for i in 0..6 {
            let row: [f64; 12] = std::array::from_fn(|j| g[(i, j)]);
            self.rows.push((row, u[i]));
        }
        self.cones.push(SupportedConeT::ZeroConeT(6));
    }

    /// |S_G (Gamma z - u)| <= r, as s = (r, S_G Gamma z - S_G u) in the second-order cone.
    fn push_residual_cone(&mut self, g: &Gamma, u: &Wrench6, group: &[usize], r: f64) {
        self.rows.push(([0.0; 12], r));
        for &i in group {
            let row: [f64; 12] = std::array::from_fn(|j| -g[(i, j)]);
            self.rows.push((row, -u[i]));
        }
        self.cones
            .push(SupportedConeT::SecondOrderConeT(1 + group.len()));
    }
}

/// P = 2 I (upper triangle), for |z - z_ref|^2 = z^T z - 2 z_ref^T z + const.
fn identity_objective() -> SMatrix<f64, 12, 12> {
    SMatrix::<f64, 12, 12>::identity() * 2.0
}

/// P = 2 G^T G, q = -2 G^T u_G for |S_G (Gamma z - u)|^2.
fn residual_objective(
    g: &Gamma,
    u: &Wrench6,
    group: &[usize],
) -> (SMatrix<f64, 12, 12>, Thrusts12) {
    let mut p = SMatrix::<f64, 12, 12>::zeros();
    let mut q = Thrusts12::zeros();
    for &i in group {
        let row = g.row(i).transpose();
        p += row * row.transpose() * 2.0;
        q -= row * (2.0 * u[i]);
    }
    (p, q)
}

/// The upper triangle of P with every entry kept (explicit zeros too): the pattern is then
/// the same for every objective, so P can be updated in place.
fn dense_upper(p: &SMatrix<f64, 12, 12>) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    for j in 0..12 {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(p[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(12, 12, colptr, rowval, nzval)
}

impl Socp {
    fn new(p: &SMatrix<f64, 12, 12>, q: &Thrusts12, c: Constraints) -> Option<Self> {
        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::with_capacity(c.rows.len());
        for (r, (row, rhs)) in c.rows.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if *v != 0.0 {
                    ai.push(r);
                    aj.push(j);
                    av.push(*v);
                }
            }
            b.push(*rhs);
        }
        let am = CscMatrix::new_from_triplets(c.rows.len(), 12, ai, aj, av);
        let settings = DefaultSettings::<f64> {
            verbose: false,
            max_iter: 100,
            // In-place data updates need the structure as given.
            presolve_enable: false,
            input_sparse_dropzeros: false,
            iterative_refinement_max_iter: 3,
            ..DefaultSettings::default()
        };
        let solver =
            DefaultSolver::new(&dense_upper(p), q.as_slice(), &am, &b, &c.cones, settings).ok()?;
        Some(Self { solver, b })
    }

    /// Solves with the current `b` and, when given, a new objective.
    fn solve(
        &mut self,
        objective: Option<(&SMatrix<f64, 12, 12>, &Thrusts12)>,
    ) -> Option<Thrusts12> {
        if let Some((p, q)) = objective {
            let pv = dense_upper(p).nzval;
            self.solver.update_P(&pv).ok()?;
            self.solver.update_q(&q.as_slice().to_vec()).ok()?;
        }
        self.solver.update_b(&self.b).ok()?;
        self.solver.solve();
        match self.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let x = &self.solver.solution.x;
                x.iter()
                    .all(|v| v.is_finite())
                    .then(|| Thrusts12::from_column_slice(x))
            }
            _ => None,
        }
    }
}

/// Whether every rotor state of an allocation is within the vehicle's bounds, up to `tol`.
pub fn allocation_within_bounds(p: &VehicleParams, a: &Allocation, tol: f64) -> bool {
    a.rotors.iter().all(|r| within_bounds(p, r, tol))
}

/// The body force and torque of a wrench vector.
pub fn split(u: &Wrench6) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(u[0], u[1], u[2]),
        Vector3::new(u[3], u[4], u[5]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use vehicle::tilt_quad::rotor::stack;

    fn params() -> VehicleParams {
        VehicleParams::paper()
    }

    fn admissible_rotor() -> impl Strategy<Value = RotorState> {
        (0.0f64..754.0, -1.5f64..1.5, -1.5f64..1.5).prop_map(|(w, e, n)| RotorState {
            spin_radps: w,
            eps_rad: e,
            eta_rad: n,
        })
    }

    fn wrench_of_rotors(p: &VehicleParams, rs: &[RotorState; 4]) -> (Wrench6, Thrusts12) {
        let z = stack(&std::array::from_fn(|k| thrust_vector(p, &rs[k])));
        (gamma(p) * z, z)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// An achievable wrench is met exactly, inside the bounds, and no farther from z_ref
        /// than the thrusts that produced it (which are feasible for the same program).
        #[test]
        fn achievable_wrench_is_met_inside_the_bounds(rs in prop::array::uniform4(admissible_rotor())) {
            let p = params();
            let (u, z_gen) = wrench_of_rotors(&p, &rs);
            let mut a = Allocator::new(p, true);
            let out = a.allocate(&u);
            prop_assert!(allocation_within_bounds(&p, &out, 1e-9), "{out:?}");
            prop_assert!((out.achieved - u).norm() <= 1e-5 * (1.0 + u.norm()), "achieved {} vs {}", out.achieved, u);
            prop_assert_eq!(out.saturation & saturation::WRENCH_NOT_ACHIEVED, 0);
            let z_out = stack(&std::array::from_fn(|k| thrust_vector(&p, &out.rotors[k])));
            let z_ref = hover_thrusts(&p);
            prop_assert!((z_out - z_ref).norm() <= (z_gen - z_ref).norm() + 1e-5, "not optimal");
        }

        /// Any wrench, however large: the command never leaves the bounds, and where the roll
        /// and pitch torques alone are achievable with the rest, they come first.
        #[test]
        fn any_wrench_stays_inside_the_bounds(u in prop::array::uniform6(-300.0f64..300.0)) {
            let p = params();
            let u = Wrench6::from_column_slice(&u);
            let mut a = Allocator::new(p, true);
            let out = a.allocate(&u);
            prop_assert!(allocation_within_bounds(&p, &out, 1e-9), "{out:?}");
            prop_assert!(out.method != alloc_method::HELD, "solver failed for {u}");
            for k in 0..4 {
                let z = thrust_vector(&p, &out.rotors[k]);
                prop_assert!(RotorSet::new(&p).violation(&z) < 1e-6);
            }
        }
    }

    /// The closed form is the minimum-norm solution: its deviation from z_ref lies in the
    /// row space of Gamma (the KKT condition of min |z - z_ref|^2 s.t. Gamma z = u).
    /// With rotor 1 lost (no thrust), hover and a moderate manoeuvre wrench are still met
    /// exactly by the three tilting rotors left, inside their bounds: the achieved wrench,
    /// computed with every rotor's Gamma (rotor 1 contributing nothing), equals u. A rotor
    /// stuck at a spin is counted: its thrust is part of what is achieved.
    #[test]
    fn three_rotors_carry_the_wrench_of_a_failed_one() {
        let p = params();
        let off = RotorState {
            spin_radps: 0.0,
            eps_rad: 0.0,
            eta_rad: 0.0,
        };
        let stuck = RotorState {
            spin_radps: 500.0,
            eps_rad: 0.1,
            eta_rad: 0.0,
        };
        for (failed, state) in [(0, off), (2, stuck)] {
            let mut a = Allocator::with_failed_rotor(p, true, failed, state);
            for u in [
                Wrench6::from_column_slice(&[0.0, 0.0, p.weight_n(), 0.0, 0.0, 0.0]),
                Wrench6::from_column_slice(&[2.0, -1.0, 1.1 * p.weight_n(), 0.3, -0.2, 0.1]),
            ] {
                let out = a.allocate(&u);
                assert!(allocation_within_bounds(&p, &out, 1e-9), "{out:?}");
                assert_eq!(out.rotors[failed], state);
                let (achieved, _) = wrench_of_rotors(&p, &out.rotors);
                assert!(
                    (achieved - u).norm() < 1e-6 * (1.0 + u.norm()),
                    "{achieved} vs {u}"
                );
                assert!((out.achieved - achieved).norm() < 1e-9);
                assert_ne!(out.saturation & saturation::rotor_failed(failed + 1), 0);
            }
        }
    }

    #[test]
    fn closed_form_is_minimum_norm() {
        let p = params();
        let mut a = Allocator::new(p, true);
        let u = Wrench6::from_column_slice(&[0.5, -0.3, 22.0, 0.1, -0.05, 0.02]);
        let out = a.allocate(&u);
        assert_eq!(out.method, alloc_method::CLOSED_FORM);
        let z = stack(&std::array::from_fn(|k| thrust_vector(&p, &out.rotors[k])));
        let d = z - hover_thrusts(&p);
        let g = gamma(&p);
        // Project d onto the row space of Gamma and check nothing is left.
        let proj = g.transpose() * (g * g.transpose()).try_inverse().expect("full rank") * g * d;
        assert!((proj - d).norm() < 1e-9, "{}", (proj - d).norm());
        assert!((out.achieved - u).norm() < 1e-9);
    }

    /// The paper's step: the demand far exceeds omega_max. With limits off it is applied;
    /// with limits on the roll and pitch torques are still met and f_z is served before f_x.
    #[test]
    fn scenario_b_step_saturates_with_priorities() {
        let p = params();
        // u of (29)-(30) at t = 0 of scenario B: f = m [225 * 1, 0, g], no torque.
        let u = Wrench6::from_column_slice(&[2.132 * 225.0, 0.0, p.weight_n(), 0.0, 0.0, 0.0]);
        let mut off = Allocator::new(p, false);
        let o = off.allocate(&u);
        assert!(o.rotors.iter().any(|r| r.spin_radps > 754.0));
        assert!((o.achieved - u).norm() < 1e-9);
        assert_ne!(o.saturation & saturation::LIMITS_OFF, 0);
        assert_eq!((o.method, o.qp_solves), (alloc_method::UNCONSTRAINED, 0));
        let mut on = Allocator::new(p, true);
        let a = on.allocate(&u);
        assert_eq!(a.method, alloc_method::PRIORITISED);
        // |f| > 4 f_max refuses the exact program without solving it: the four stages of
        // the cascade and its last one are the cone programs solved.
        assert_eq!(a.qp_solves, 5);
        assert_eq!(a.saturation & saturation::LIMITS_OFF, 0);
        assert!(a.saturation & saturation::WRENCH_NOT_ACHIEVED != 0);
        assert!(allocation_within_bounds(&p, &a, 1e-9));
        assert!(
            a.achieved[3].abs() < 1e-5 && a.achieved[4].abs() < 1e-5,
            "{}",
            a.achieved
        );
        // Within what the cascade may give up of a higher group's optimum (zero here).
        assert!(
            (a.achieved[2] - p.weight_n()).abs() <= CASCADE_SLACK * (1.0 + p.weight_n()) + 1e-6,
            "vertical force kept: {}",
            a.achieved
        );
        // The horizontal force is the largest the rest allows. By hand: with f_z = m g shared
        // by the rotors, rotor i can add at most sqrt(f_max^2 - f_zi^2) along x, and by the
        // concavity of that root the sum is largest when every rotor carries m g / 4; the
        // symmetric tilt toward +x makes no roll or pitch torque (the arm torques and the
        // alternating drag torques cancel), so the bound is reached.
        let f_max = p.kf * 754.0 * 754.0;
        let fx_max = 4.0 * (f_max * f_max - (p.weight_n() / 4.0).powi(2)).sqrt();
        // Up to what the last stage may give up of this group's optimum.
        assert!(
            (a.achieved[0] - fx_max).abs() <= CASCADE_SLACK * (1.0 + u[0]) + 1e-4,
            "horizontal force {} as large as the rest allows: {fx_max}",
            a.achieved[0]
        );
        assert!(a.achieved[1].abs() < 1e-4, "{}", a.achieved);
    }

    /// Roll and pitch torque come before the vertical force: asked for more lift than the
    /// rotors make together with a roll torque, the torque is met exactly and the lift is
    /// the most that still allows it. A feasible point by hand bounds that most from below:
    /// rotors 1 and 2 (y > 0) at f_max, rotors 3 and 4 lowered by d with
    /// 2 d l / sqrt(2) = tau_x.
    #[test]
    fn roll_and_pitch_torque_come_before_the_lift() {
        let p = params();
        let f_max = p.thrust_max_n();
        let tau_x = 0.5;
        let u = Wrench6::from_column_slice(&[0.0, 0.0, 5.0 * f_max, tau_x, 0.0, 0.0]);
        let a = Allocator::new(p, true).allocate(&u);
        assert_eq!(a.method, alloc_method::PRIORITISED);
        assert!(allocation_within_bounds(&p, &a, 1e-9));
        assert!(
            (a.achieved[3] - tau_x).abs() <= CASCADE_SLACK * (1.0 + tau_x) + 1e-7,
            "{}",
            a.achieved
        );
        assert!(a.achieved[4].abs() < 1e-5, "{}", a.achieved);
        let d = tau_x * std::f64::consts::SQRT_2 / (2.0 * p.arm_m);
        let lift_by_hand = 4.0 * f_max - 2.0 * d;
        assert!(
            a.achieved[2] >= lift_by_hand - 1e-4 && a.achieved[2] < 4.0 * f_max,
            "lift {} vs {lift_by_hand}",
            a.achieved[2]
        );
    }

    /// The horizontal force comes before yaw: asked for the largest horizontal force the
    /// lift allows (every rotor at f_max, tilted the same way: that point is unique, and it
    /// makes no yaw torque) and a yaw torque the rotors could make on their own (tilted
    /// tangentially: 4 l sqrt(f_max^2 - (m g / 4)^2), far above 5 N m), the force is served
    /// and the yaw given up.
    #[test]
    fn horizontal_force_comes_before_yaw() {
        let p = params();
        let f_max = p.thrust_max_n();
        let f_h = (f_max * f_max - (p.weight_n() / 4.0).powi(2)).sqrt();
        assert!(4.0 * p.arm_m * f_h > 10.0);
        let u = Wrench6::from_column_slice(&[4.0 * f_h, 0.0, p.weight_n(), 0.0, 0.0, 5.0]);
        let a = Allocator::new(p, true).allocate(&u);
        assert_eq!(a.method, alloc_method::PRIORITISED);
        // The force's optimum is a single point (every rotor on its cone): the interior
        // point method reaches it to a few mN, and yaw gets only what that leaves.
        assert!((a.achieved[0] - 4.0 * f_h).abs() < 5e-3, "{}", a.achieved);
        assert!(
            (a.achieved[2] - p.weight_n()).abs() < 1e-3,
            "{}",
            a.achieved
        );
        assert!(a.achieved[5].abs() < 0.5, "yaw given up: {}", a.achieved);
    }

    /// The flags name the bound each rotor's demand leaves, and nothing else.
    #[test]
    fn saturation_flags_name_the_bounds_left() {
        let mut p = params();
        (p.eps_min_rad, p.eps_max_rad, p.eta_min_rad, p.eta_max_rad) = (-0.3, 0.3, -0.3, 0.3);
        let mut a = Allocator::new(p, true);
        // Hover: nothing saturates, the closed form answers.
        let hover = Wrench6::from_column_slice(&[0.0, 0.0, p.weight_n(), 0.0, 0.0, 0.0]);
        let h = a.allocate(&hover);
        assert_eq!((h.saturation, h.method), (0, alloc_method::CLOSED_FORM));
        // Twice the rotors' lift: every spin above omega_max, no tilt.
        let lift = Wrench6::from_column_slice(&[0.0, 0.0, 8.0 * p.thrust_max_n(), 0.0, 0.0, 0.0]);
        let l = a.allocate(&lift);
        let spins: u32 = (1..=4).map(|k| saturation::rotor_bit(k, 0)).sum();
        assert_eq!(l.saturation & !saturation::WRENCH_NOT_ACHIEVED, spins);
        assert!(
            l.rotors.iter().all(|r| (r.spin_radps - 754.0).abs() < 0.05),
            "{l:?}"
        );
        // A sideways force beyond the tilt bounds, inside the spin bound: the demand of every
        // rotor tilts both ways by ~0.4 rad (y_b is at 45 deg to each arm).
        // (The cone program's own count, 1, is the proptest's achievable wrenches'.)
        let side =
            Wrench6::from_column_slice(&[0.0, 0.6 * p.weight_n(), p.weight_n(), 0.0, 0.0, 0.0]);
        let s = a.allocate(&side);
        let tilts: u32 = (1..=4)
            .map(|k| saturation::rotor_bit(k, 1) | saturation::rotor_bit(k, 2))
            .sum();
        assert_eq!(
            s.saturation & !saturation::WRENCH_NOT_ACHIEVED,
            tilts,
            "{s:?}"
        );
        assert!(allocation_within_bounds(&p, &s, 1e-9), "{s:?}");
    }

    /// A demand exactly on a bound is inside it: the bounds are closed. The bounds are set to
    /// the extremes of one demand over the rotors (the demand does not depend on them), so
    /// each bound has a rotor on it.
    #[test]
    fn a_demand_on_the_bound_is_not_saturated() {
        let mut p = params();
        let u = Wrench6::from_column_slice(&[0.0, 0.6 * p.weight_n(), p.weight_n(), 0.1, 0.0, 0.0]);
        let d = Allocator::new(p, true).allocate(&u).demand;
        let lo = |f: fn(&RotorState) -> f64| d.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = |f: fn(&RotorState) -> f64| d.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        (p.spin_min_radps, p.spin_max_radps) = (lo(|r| r.spin_radps), hi(|r| r.spin_radps));
        (p.eps_min_rad, p.eps_max_rad) = (lo(|r| r.eps_rad), hi(|r| r.eps_rad));
        (p.eta_min_rad, p.eta_max_rad) = (lo(|r| r.eta_rad), hi(|r| r.eta_rad));
        assert!(p.spin_min_radps < p.spin_max_radps && p.eps_min_rad < 0.0 && p.eta_max_rad > 0.0);
        let a = Allocator::new(p, true).allocate(&u);
        assert_eq!(a.demand, d);
        assert_eq!(a.saturation & !saturation::WRENCH_NOT_ACHIEVED, 0, "{a:?}");
        // Just past them, each is flagged.
        p.spin_max_radps -= 1e-9;
        p.eps_min_rad += 1e-12;
        let b = Allocator::new(p, true).allocate(&u);
        let spin_hi = d
            .iter()
            .position(|r| r.spin_radps == hi(|r| r.spin_radps))
            .expect("a rotor");
        let eps_lo = d
            .iter()
            .position(|r| r.eps_rad == lo(|r| r.eps_rad))
            .expect("a rotor");
        assert_ne!(
            b.saturation & saturation::rotor_bit(spin_hi + 1, 0),
            0,
            "{b:?}"
        );
        assert_ne!(
            b.saturation & saturation::rotor_bit(eps_lo + 1, 1),
            0,
            "{b:?}"
        );
    }

    /// A force above what the four rotors make together, 4 f_max, whatever its direction, is
    /// settled without the exact program (the cascade's five are the programs solved); one
    /// within it is tried exactly first (and fails here on a yaw torque beyond reach).
    #[test]
    fn the_infeasibility_certificate_covers_every_direction() {
        let p = params();
        let f = p.thrust_max_n();
        for (dir, solves) in [
            ([4.5, 0.0, 0.0], 5),
            ([0.0, 4.5, 0.0], 5),
            ([0.0, 0.0, 4.5], 5),
            ([2.7, 2.7, 2.7], 5),
            ([-2.7, -2.7, 2.7], 5),
            ([0.0, 0.0, 3.9], 6),
        ] {
            // With a yaw torque no rotor set makes, so that the exact program is infeasible.
            let u =
                Wrench6::from_column_slice(&[f * dir[0], f * dir[1], f * dir[2], 0.0, 0.0, 50.0]);
            let a = Allocator::new(p, true).allocate(&u);
            assert_eq!(a.method, alloc_method::PRIORITISED, "{dir:?}");
            assert_eq!(a.qp_solves, solves, "{dir:?}");
        }
    }

    /// When no program can be solved (a wrench that is not a number), the previous command
    /// is held and the failure flagged.
    #[test]
    fn a_solver_failure_holds_the_previous_command() {
        let p = params();
        let mut a = Allocator::new(p, true);
        let u = Wrench6::from_column_slice(&[0.5, -0.3, 22.0, 0.1, -0.05, 0.02]);
        let before = a.allocate(&u);
        for bad in [f64::NAN, f64::INFINITY] {
            let w = Wrench6::from_column_slice(&[bad, 0.0, 22.0, 0.0, 0.0, 0.0]);
            let held = a.allocate(&w);
            assert_eq!(held.method, alloc_method::HELD, "{bad}");
            assert_ne!(held.saturation & saturation::SOLVER_FAILED, 0, "{held:?}");
            assert_eq!(held.rotors, before.rotors);
        }
    }
}
