//! The prediction model of the guidance: the closed loop g^c(x, y_bar) = g(x) + B(x) h(x, y_bar)
//! of seed 000 eq. (19), discretised with a zero-order hold on y_bar over t_s (eq. 22) by RK4
//! substeps, with its exact Jacobians (the derivative of the discrete map itself, propagated
//! through every RK4 stage), and the flight-control law h(x, y_bar) of (29)-(30) with its
//! Jacobians, for the equality (26).
//!
//! Closing (29)-(30) on (16) gives, since (D^{b/g})^T D^{b/g} = I and the gyroscopic terms
//! cancel: r_ddot = k3 (r_bar - r) - k4 v, omega_dot = k1 (alpha_bar - alpha) - k2 omega,
//! alpha_dot = M(alpha) omega. The translation is linear; the attitude is nonlinear through
//! M(alpha) only. (`vehicle::control` tests this identity against (16).)

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use vehicle::rotation::{attitude_matrix, euler_rates_matrix, skew, wrap_angle};
use vehicle::tilt_quad::rotor::{Wrench6, gamma};
use vehicle::tilt_quad::{Gains, VehicleParams};

/// State x of eq. (14).
pub type State = SVector<f64, 12>;
/// Output command y_bar of eq. (18).
pub type Command = SVector<f64, 6>;
/// d x_next / d x.
pub type StateJacobian = SMatrix<f64, 12, 12>;
/// d x_next / d y_bar.
pub type CommandJacobian = SMatrix<f64, 12, 6>;

/// The closed-loop prediction model.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    /// Vehicle parameters.
    pub params: VehicleParams,
    /// PD gains of (29)-(30).
    pub gains: Gains,
    /// Sampling time t_s (s).
    pub ts: f64,
    /// RK4 substeps per sample.
    pub substeps: usize,
    /// Gamma of eq. (10).
    pub gamma: vehicle::tilt_quad::rotor::Gamma,
    /// The translation rows (r, v) of d x_{k+1}/d x_k and d x_{k+1}/d y_bar_k: constant, as
    /// the closed loop's translation is linear.
    translation: (StateJacobian, CommandJacobian),
}

/// The rows of the translation states r, v in x.
const TRANSLATION: [usize; 6] = [0, 1, 2, 6, 7, 8];

/// The attitude part of the closed loop, s = (alpha, omega) driven by alpha_bar:
/// s_dot = (M(alpha) omega, k1 wrap(alpha_bar - alpha) - k2 omega), with its Jacobian in s.
fn attitude_derivative(
    k: &Gains,
    s: &SVector<f64, 6>,
    cmd: &Vector3<f64>,
) -> (SVector<f64, 6>, SMatrix<f64, 6, 6>) {
    let (st, ct) = s[1].sin_cos();
    let (sp, cp) = s[2].sin_cos();
    let w = Vector3::new(s[3], s[4], s[5]);
    let tt = st / ct;
    let m = Matrix3::new(cp / ct, -sp / ct, 0.0, sp, cp, 0.0, -cp * tt, sp * tt, 1.0);
    let rates = m * w;
    let p = cp * w[0] - sp * w[1];
    let q = sp * w[0] + cp * w[1];
    // d(M(alpha) omega)/d alpha, as `d_rates_d_euler`.
    let dm = Matrix3::new(
        0.0,
        p * st / (ct * ct),
        -q / ct,
        0.0,
        0.0,
        p,
        0.0,
        -p / (ct * ct),
        tt * q,
    );
    let mut d = SVector::<f64, 6>::zeros();
    let mut j = SMatrix::<f64, 6, 6>::zeros();
    for a in 0..3 {
        d[a] = rates[a];
        d[3 + a] = k.k1 * wrap_angle(cmd[a] - s[a]) - k.k2 * s[3 + a];
        j[(3 + a, a)] = -k.k1;
        j[(3 + a, 3 + a)] = -k.k2;
    }
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&dm);
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&m);
    (d, j)
}

/// d(M(alpha) omega) / d alpha.
fn d_rates_d_euler(e: &Vector3<f64>, w: &Vector3<f64>) -> Matrix3<f64> {
    let (st, ct) = e[1].sin_cos();
    let (sp, cp) = e[2].sin_cos();
    let p = cp * w[0] - sp * w[1];
    let q = sp * w[0] + cp * w[1];
    Matrix3::new(
        0.0,
        p * st / (ct * ct),
        -q / ct,
        0.0,
        0.0,
        p,
        0.0,
        -p / (ct * ct),
        st / ct * q,
    )
}

/// The elementary rotations of D^{b/g} = R3(psi) R2(theta) R1(phi), R1(phi), R2(theta),
/// R3(psi), with their first and second derivatives by their own angle.
fn elementary_rotations(e: &Vector3<f64>) -> [[Matrix3<f64>; 3]; 3] {
    let (sf, cf) = e[0].sin_cos();
    let (st, ct) = e[1].sin_cos();
    let (sp, cp) = e[2].sin_cos();
    [
        [
            Matrix3::new(1.0, 0.0, 0.0, 0.0, cf, sf, 0.0, -sf, cf),
            Matrix3::new(ct, 0.0, -st, 0.0, 1.0, 0.0, st, 0.0, ct),
            Matrix3::new(cp, sp, 0.0, -sp, cp, 0.0, 0.0, 0.0, 1.0),
        ],
        [
            Matrix3::new(0.0, 0.0, 0.0, 0.0, -sf, cf, 0.0, -cf, -sf),
            Matrix3::new(-st, 0.0, -ct, 0.0, 0.0, 0.0, ct, 0.0, -st),
            Matrix3::new(-sp, cp, 0.0, -cp, -sp, 0.0, 0.0, 0.0, 0.0),
        ],
        [
            Matrix3::new(0.0, 0.0, 0.0, 0.0, -cf, -sf, 0.0, sf, -cf),
            Matrix3::new(-ct, 0.0, st, 0.0, 0.0, 0.0, -st, 0.0, -ct),
            Matrix3::new(-cp, -sp, 0.0, sp, -cp, 0.0, 0.0, 0.0, 0.0),
        ],
    ]
}

/// The partial derivatives of D^{b/g} = R3(psi) R2(theta) R1(phi) by phi, theta, psi.
fn d_attitude_matrix(e: &Vector3<f64>) -> [Matrix3<f64>; 3] {
    let [[r1, r2, r3], [d1, d2, d3], _] = elementary_rotations(e);
    [r3 * r2 * d1, r3 * d2 * r1, d3 * r2 * r1]
}

/// The second partial derivatives of D^{b/g} = R3(psi) R2(theta) R1(phi): [a][b] is
/// d^2 D / d alpha_a d alpha_b.
fn d2_attitude_matrix(e: &Vector3<f64>) -> [[Matrix3<f64>; 3]; 3] {
    let [[r1, r2, r3], [d1, d2, d3], [dd1, dd2, dd3]] = elementary_rotations(e);
    let (m12, m13, m23) = (r3 * d2 * d1, d3 * r2 * d1, d3 * d2 * r1);
    [
        [r3 * r2 * dd1, m12, m13],
        [m12, r3 * dd2 * r1, m23],
        [m13, m23, dd3 * r2 * r1],
    ]
}

impl ClosedLoop {
    /// The curvature of mu . r_bar, the position command (26) gives for body force `b` at
    /// attitude alpha (r_bar = r + (D(alpha)^T b / m - g e3 + k4 v) / k3): its second
    /// derivatives by alpha twice, and by alpha and b. The translation of the closed loop is
    /// linear in r_bar, so these are the whole curvature of the translation rows of (25)
    /// weighted by their multipliers (mu = Psi^T lambda).
    pub fn position_command_curvature(
        &self,
        alpha: &Vector3<f64>,
        b: &Vector3<f64>,
        mu: &Vector3<f64>,
    ) -> (Matrix3<f64>, Matrix3<f64>) {
        let scale = 1.0 / (self.params.mass_kg * self.gains.k3);
        let d = d_attitude_matrix(alpha);
        let dd = d2_attitude_matrix(alpha);
        let mut aa = Matrix3::zeros();
        let mut ab = Matrix3::zeros();
        for a in 0..3 {
            for c in 0..3 {
                aa[(a, c)] = scale * mu.dot(&(dd[a][c].transpose() * b));
            }
            // d/d b of mu . dD/d alpha_a^T b = dD/d alpha_a mu.
            let row = (d[a] * mu) * scale;
            for c in 0..3 {
                ab[(a, c)] = row[c];
            }
        }
        (aa, ab)
    }

    /// The model of a vehicle, gains, sampling time and substep count.
    pub fn new(params: VehicleParams, gains: Gains, ts: f64, substeps: usize) -> Self {
        let mut model = Self {
            params,
            gains,
            ts,
            substeps: substeps.max(1),
            gamma: gamma(&params),
            translation: (StateJacobian::zeros(), CommandJacobian::zeros()),
        };
        let (_, a, b) = model.step_with_jacobians_full(&State::zeros(), &Command::zeros());
        model.translation = (a, b);
        model
    }

    /// g^c(x, y_bar) of eq. (19) and, when asked, its Jacobians.
    fn derivative(&self, x: &State, y: &Command) -> State {
        let k = &self.gains;
        let e = Vector3::new(x[3], x[4], x[5]);
        let w = Vector3::new(x[9], x[10], x[11]);
        let rates = euler_rates_matrix(&e) * w;
        let mut d = State::zeros();
        for a in 0..3 {
            d[a] = x[6 + a];
            d[3 + a] = rates[a];
            d[6 + a] = k.k3 * (y[a] - x[a]) - k.k4 * x[6 + a];
            d[9 + a] = k.k1 * wrap_angle(y[3 + a] - x[3 + a]) - k.k2 * x[9 + a];
        }
        d
    }

    fn derivative_jacobian(&self, x: &State) -> StateJacobian {
        let k = &self.gains;
        let e = Vector3::new(x[3], x[4], x[5]);
        let w = Vector3::new(x[9], x[10], x[11]);
        let mut j = StateJacobian::zeros();
        j.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&d_rates_d_euler(&e, &w));
        j.fixed_view_mut::<3, 3>(3, 9)
            .copy_from(&euler_rates_matrix(&e));
        j.fixed_view_mut::<3, 3>(6, 0)
            .copy_from(&(Matrix3::identity() * -k.k3));
        j.fixed_view_mut::<3, 3>(6, 6)
            .copy_from(&(Matrix3::identity() * -k.k4));
        j.fixed_view_mut::<3, 3>(9, 3)
            .copy_from(&(Matrix3::identity() * -k.k1));
        j.fixed_view_mut::<3, 3>(9, 9)
            .copy_from(&(Matrix3::identity() * -k.k2));
        j
    }

    fn command_jacobian(&self) -> CommandJacobian {
        let mut j = CommandJacobian::zeros();
        j.fixed_view_mut::<3, 3>(6, 0)
            .copy_from(&(Matrix3::identity() * self.gains.k3));
        j.fixed_view_mut::<3, 3>(9, 3)
            .copy_from(&(Matrix3::identity() * self.gains.k1));
        j
    }

    /// x_{k+1} = g^d(x_k, y_bar_k) of eq. (22).
    pub fn step(&self, x: &State, y: &Command) -> State {
        let h = self.ts / self.substeps as f64;
        let mut s = *x;
        for _ in 0..self.substeps {
            let k1 = self.derivative(&s, y);
            let k2 = self.derivative(&(s + k1 * (h / 2.0)), y);
            let k3 = self.derivative(&(s + k2 * (h / 2.0)), y);
            let k4 = self.derivative(&(s + k3 * h), y);
            s += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        }
        s
    }

    /// g^d with its exact Jacobians d x_{k+1}/d x_k and d x_{k+1}/d y_bar_k.
    ///
    /// The translation rows are constant (precomputed); the attitude's sensitivities are
    /// propagated through every RK4 stage of its own 6-state system, an eighth of the work
    /// of the full 12-state propagation ([`Self::step_with_jacobians_full`], which the tests
    /// hold this to).
    pub fn step_with_jacobians(
        &self,
        x: &State,
        y: &Command,
    ) -> (State, StateJacobian, CommandJacobian) {
        let h = self.ts / self.substeps as f64;
        let k = &self.gains;
        let cmd = Vector3::new(y[3], y[4], y[5]);
        let mut fy = SMatrix::<f64, 6, 3>::zeros();
        for a in 0..3 {
            fy[(3 + a, a)] = k.k1;
        }
        let id = SMatrix::<f64, 6, 6>::identity();
        let mut s = SVector::<f64, 6>::from_column_slice(&[x[3], x[4], x[5], x[9], x[10], x[11]]);
        let mut sa = id;
        let mut sb = SMatrix::<f64, 6, 3>::zeros();
        for _ in 0..self.substeps {
            let (k1, j1) = attitude_derivative(k, &s, &cmd);
            let (k1s, k1y) = (j1, fy);
            let (k2, j2) = attitude_derivative(k, &(s + k1 * (h / 2.0)), &cmd);
            let k2s = j2 * (id + k1s * (h / 2.0));
            let k2y = j2 * (k1y * (h / 2.0)) + fy;
            let (k3, j3) = attitude_derivative(k, &(s + k2 * (h / 2.0)), &cmd);
            let k3s = j3 * (id + k2s * (h / 2.0));
            let k3y = j3 * (k2y * (h / 2.0)) + fy;
            let (k4, j4) = attitude_derivative(k, &(s + k3 * h), &cmd);
            let k4s = j4 * (id + k3s * h);
            let k4y = j4 * (k3y * h) + fy;
            s += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            let step_s = id + (k1s + (k2s + k3s) * 2.0 + k4s) * (h / 6.0);
            let step_y = (k1y + (k2y + k3y) * 2.0 + k4y) * (h / 6.0);
            sa = step_s * sa;
            sb = step_s * sb + step_y;
        }
        let (mut a, mut b) = self.translation;
        let mut xn = State::zeros();
        for &i in &TRANSLATION {
            xn[i] = (a.row(i) * x)[0] + (b.row(i) * y)[0];
        }
        const ATT: [usize; 6] = [3, 4, 5, 9, 10, 11];
        for (r, &i) in ATT.iter().enumerate() {
            xn[i] = s[r];
            for (c, &ic) in ATT.iter().enumerate() {
                a[(i, ic)] = sa[(r, c)];
            }
            for c in 0..3 {
                b[(i, 3 + c)] = sb[(r, c)];
            }
        }
        (xn, a, b)
    }

    /// g^d with its exact Jacobians, propagated through every RK4 stage of the full 12-state
    /// closed loop: the reference for [`Self::step_with_jacobians`].
    pub fn step_with_jacobians_full(
        &self,
        x: &State,
        y: &Command,
    ) -> (State, StateJacobian, CommandJacobian) {
        let h = self.ts / self.substeps as f64;
        let fy = self.command_jacobian();
        let id = StateJacobian::identity();
        let mut s = *x;
        let mut a = id;
        let mut b = CommandJacobian::zeros();
        for _ in 0..self.substeps {
            // Stage k_i = f(s_i); its sensitivities to the substep's start state and to y.
            let k1 = self.derivative(&s, y);
            let j1 = self.derivative_jacobian(&s);
            let (k1s, k1y) = (j1, fy);
            let s2 = s + k1 * (h / 2.0);
            let j2 = self.derivative_jacobian(&s2);
            let k2 = self.derivative(&s2, y);
            let k2s = j2 * (id + k1s * (h / 2.0));
            let k2y = j2 * (k1y * (h / 2.0)) + fy;
            let s3 = s + k2 * (h / 2.0);
            let j3 = self.derivative_jacobian(&s3);
            let k3 = self.derivative(&s3, y);
            let k3s = j3 * (id + k2s * (h / 2.0));
            let k3y = j3 * (k2y * (h / 2.0)) + fy;
            let s4 = s + k3 * h;
            let j4 = self.derivative_jacobian(&s4);
            let k4 = self.derivative(&s4, y);
            let k4s = j4 * (id + k3s * h);
            let k4y = j4 * (k3y * h) + fy;
            s += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
            let step_s = id + (k1s + (k2s + k3s) * 2.0 + k4s) * (h / 6.0);
            let step_y = (k1y + (k2y + k3y) * 2.0 + k4y) * (h / 6.0);
            a = step_s * a;
            b = step_s * b + step_y;
        }
        (s, a, b)
    }

    /// u = h(x, y_bar) of (29)-(30), as `vehicle::tilt_quad::control::pd_control` computes it.
    pub fn control(&self, x: &State, y: &Command) -> Wrench6 {
        let xa: [f64; 12] = std::array::from_fn(|i| x[i]);
        let cmd = vehicle::OutputCommand {
            pos_g: Vector3::new(y[0], y[1], y[2]),
            euler: Vector3::new(y[3], y[4], y[5]),
        };
        let (f, t) = vehicle::tilt_quad::control::pd_control(&self.params, &self.gains, &xa, &cmd);
        Wrench6::from_column_slice(&[f[0], f[1], f[2], t[0], t[1], t[2]])
    }

    /// The command y_bar that makes h(x, y_bar) = u: (29)-(30) solved for y_bar, which they
    /// give explicitly (f_g = D^T f_b, m k3 and J k1 invertible). The attitude command is
    /// taken within pi of alpha, where `wrap_angle` in (29) is the identity.
    pub fn command_for(&self, x: &State, u: &Wrench6) -> Command {
        let p = &self.params;
        let k = &self.gains;
        let e = Vector3::new(x[3], x[4], x[5]);
        let w = Vector3::new(x[9], x[10], x[11]);
        let j = Vector3::from(p.inertia_kgm2);
        let f_g = attitude_matrix(&e).transpose() * Vector3::new(u[0], u[1], u[2]);
        let tau = Vector3::new(u[3], u[4], u[5]);
        let mut y = Command::zeros();
        for a in 0..3 {
            let acc = f_g[a] / p.mass_kg - if a == 2 { p.gravity_mps2 } else { 0.0 };
            y[a] = x[a] + (acc + k.k4 * x[6 + a]) / k.k3;
        }
        let gyro = w.cross(&j.component_mul(&w));
        for a in 0..3 {
            let dw = (tau[a] - gyro[a]) / j[a];
            y[3 + a] = x[3 + a] + (dw + k.k2 * w[a]) / k.k1;
        }
        y
    }

    /// [`Self::command_for`] with its Jacobians d y_bar / d x (6x12) and d y_bar / d u (6x6).
    pub fn command_for_with_jacobians(
        &self,
        x: &State,
        u: &Wrench6,
    ) -> (Command, SMatrix<f64, 6, 12>, SMatrix<f64, 6, 6>) {
        let p = &self.params;
        let k = &self.gains;
        let e = Vector3::new(x[3], x[4], x[5]);
        let w = Vector3::new(x[9], x[10], x[11]);
        let j = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2));
        let j_inv = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2).map(|v| 1.0 / v));
        let f_b = Vector3::new(u[0], u[1], u[2]);
        let dt = attitude_matrix(&e).transpose();
        let dd = d_attitude_matrix(&e);
        let mut yx = SMatrix::<f64, 6, 12>::zeros();
        let mut yu = SMatrix::<f64, 6, 6>::zeros();
        // r_bar = r + (D^T f_b / m - g e3 + k4 v) / k3
        let c = 1.0 / (p.mass_kg * k.k3);
        for a in 0..3 {
            yx[(a, a)] = 1.0;
            yx[(a, 6 + a)] = k.k4 / k.k3;
        }
        for (col, dm) in dd.iter().enumerate() {
            yx.fixed_view_mut::<3, 1>(0, 3 + col)
                .copy_from(&(dm.transpose() * f_b * c));
        }
        yu.fixed_view_mut::<3, 3>(0, 0).copy_from(&(dt * c));
        // alpha_bar = alpha + (J^-1 (tau - omega x J omega) + k2 omega) / k1
        let gyro = skew(&w) * j - skew(&(j * w));
        for a in 0..3 {
            yx[(3 + a, 3 + a)] = 1.0;
        }
        yx.fixed_view_mut::<3, 3>(3, 9)
            .copy_from(&((Matrix3::identity() * k.k2 - j_inv * gyro) / k.k1));
        yu.fixed_view_mut::<3, 3>(3, 3).copy_from(&(j_inv / k.k1));
        (self.command_for(x, u), yx, yu)
    }

    /// The prediction map of the guidance with the commands eliminated:
    /// x_{k+1} = g^d(x_k, y_bar(x_k, Gamma z_k)), y_bar the command that (26) assigns to the
    /// thrusts z_k at x_k ([`Self::command_for`]).
    pub fn thrust_step(&self, x: &State, z: &vehicle::tilt_quad::rotor::Thrusts12) -> State {
        let y = self.command_for(x, &(self.gamma * z));
        self.step(x, &y)
    }

    /// [`Self::thrust_step`] with its Jacobians d x_{k+1} / d x_k and d x_{k+1} / d z_k, by
    /// the chain rule through the exact Jacobians of g^d and of `command_for`.
    pub fn thrust_step_with_jacobians(
        &self,
        x: &State,
        z: &vehicle::tilt_quad::rotor::Thrusts12,
    ) -> (State, StateJacobian, SMatrix<f64, 12, 12>) {
        let (y, yx, yu) = self.command_for_with_jacobians(x, &(self.gamma * z));
        let (xn, a, b) = self.step_with_jacobians(x, &y);
        (xn, a + b * yx, b * yu * self.gamma)
    }

    /// h(x, y_bar) with its Jacobians dh/dx (6x12) and dh/dy_bar (6x6).
    pub fn control_with_jacobians(
        &self,
        x: &State,
        y: &Command,
    ) -> (Wrench6, SMatrix<f64, 6, 12>, SMatrix<f64, 6, 6>) {
        let p = &self.params;
        let k = &self.gains;
        let e = Vector3::new(x[3], x[4], x[5]);
        let w = Vector3::new(x[9], x[10], x[11]);
        let j = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2));
        let d = attitude_matrix(&e);
        let dd = d_attitude_matrix(&e);
        // f_b = m D(alpha) (k3 (r_bar - r) - k4 v + g e3)
        let err = Vector3::new(
            k.k3 * (y[0] - x[0]) - k.k4 * x[6],
            k.k3 * (y[1] - x[1]) - k.k4 * x[7],
            k.k3 * (y[2] - x[2]) - k.k4 * x[8] + p.gravity_mps2,
        );
        let mut hx = SMatrix::<f64, 6, 12>::zeros();
        let mut hy = SMatrix::<f64, 6, 6>::zeros();
        hx.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(d * (-p.mass_kg * k.k3)));
        for (c, dm) in dd.iter().enumerate() {
            hx.fixed_view_mut::<3, 1>(0, 3 + c)
                .copy_from(&(dm * err * p.mass_kg));
        }
        hx.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&(d * (-p.mass_kg * k.k4)));
        hy.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(d * (p.mass_kg * k.k3)));
        // tau = J (k1 (alpha_bar - alpha) - k2 omega) + omega x (J omega)
        hx.fixed_view_mut::<3, 3>(3, 3).copy_from(&(j * -k.k1));
        let gyro = skew(&w) * j - skew(&(j * w));
        hx.fixed_view_mut::<3, 3>(3, 9)
            .copy_from(&(j * -k.k2 + gyro));
        hy.fixed_view_mut::<3, 3>(3, 3).copy_from(&(j * k.k1));
        (self.control(x, y), hx, hy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn model() -> ClosedLoop {
        ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10)
    }

    /// The curvature of mu . r_bar against central differences of `command_for`.
    #[test]
    fn position_command_curvature_matches_finite_differences() {
        let m = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
        let mu = Vector3::new(0.7, -1.3, 0.4);
        let x0 = State::from_column_slice(&[
            0.1, -0.2, 1.0, 0.3, -0.2, 0.8, 0.2, 0.1, -0.1, 0.1, 0.2, -0.3,
        ]);
        let b0 = Vector3::new(1.5, -2.0, 21.0);
        let f = |x: &State, b: &Vector3<f64>| {
            let mut u = Wrench6::zeros();
            u.fixed_rows_mut::<3>(0).copy_from(b);
            let y = m.command_for(x, &u);
            mu.dot(&Vector3::new(y[0], y[1], y[2]))
        };
        let (aa, ab) = m.position_command_curvature(&Vector3::new(x0[3], x0[4], x0[5]), &b0, &mu);
        let h = 1e-4;
        for a in 0..3 {
            for c in 0..3 {
                let mut xs = [x0; 4];
                xs[0][3 + a] += h;
                xs[0][3 + c] += h;
                xs[1][3 + a] += h;
                xs[1][3 + c] -= h;
                xs[2][3 + a] -= h;
                xs[2][3 + c] += h;
                xs[3][3 + a] -= h;
                xs[3][3 + c] -= h;
                let fd = (f(&xs[0], &b0) - f(&xs[1], &b0) - f(&xs[2], &b0) + f(&xs[3], &b0))
                    / (4.0 * h * h);
                assert!(
                    (fd - aa[(a, c)]).abs() < 1e-5,
                    "aa[{a},{c}] {fd} vs {}",
                    aa[(a, c)]
                );
                let (mut xp, mut xm) = (x0, x0);
                xp[3 + a] += h;
                xm[3 + a] -= h;
                let mut db = Vector3::zeros();
                db[c] = h;
                let fd = (f(&xp, &(b0 + db)) - f(&xp, &(b0 - db)) - f(&xm, &(b0 + db))
                    + f(&xm, &(b0 - db)))
                    / (4.0 * h * h);
                assert!(
                    (fd - ab[(a, c)]).abs() < 1e-6,
                    "ab[{a},{c}] {fd} vs {}",
                    ab[(a, c)]
                );
            }
        }
    }

    fn state() -> impl Strategy<Value = State> {
        prop::array::uniform12(-0.6f64..0.6).prop_map(|a| State::from_column_slice(&a))
    }

    fn command() -> impl Strategy<Value = Command> {
        prop::array::uniform6(-0.5f64..0.5).prop_map(|a| Command::from_column_slice(&a))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The Jacobians of g^d against central finite differences of `step`.
        #[test]
        fn discrete_jacobians_match_finite_differences(x in state(), y in command()) {
            let m = model();
            let (x1, a, b) = m.step_with_jacobians(&x, &y);
            prop_assert!((x1 - m.step(&x, &y)).norm() < 1e-12);
            let h = 1e-6;
            for c in 0..12 {
                let mut dx = State::zeros();
                dx[c] = h;
                let fd = (m.step(&(x + dx), &y) - m.step(&(x - dx), &y)) / (2.0 * h);
                prop_assert!((fd - a.column(c)).norm() < 1e-6 * (1.0 + fd.norm()), "A col {c}: {fd} vs {}", a.column(c));
            }
            for c in 0..6 {
                let mut dy = Command::zeros();
                dy[c] = h;
                let fd = (m.step(&x, &(y + dy)) - m.step(&x, &(y - dy))) / (2.0 * h);
                prop_assert!((fd - b.column(c)).norm() < 1e-6 * (1.0 + fd.norm()), "B col {c}");
            }
        }

        /// The Jacobians of h of (29)-(30) against central finite differences.
        #[test]
        fn control_jacobians_match_finite_differences(x in state(), y in command()) {
            let m = model();
            let (u, hx, hy) = m.control_with_jacobians(&x, &y);
            prop_assert!((u - m.control(&x, &y)).norm() < 1e-12);
            let h = 1e-6;
            for c in 0..12 {
                let mut dx = State::zeros();
                dx[c] = h;
                let fd = (m.control(&(x + dx), &y) - m.control(&(x - dx), &y)) / (2.0 * h);
                prop_assert!((fd - hx.column(c)).norm() < 1e-6 * (1.0 + fd.norm()), "Hx col {c}: {fd} vs {}", hx.column(c));
            }
            for c in 0..6 {
                let mut dy = Command::zeros();
                dy[c] = h;
                let fd = (m.control(&x, &(y + dy)) - m.control(&x, &(y - dy))) / (2.0 * h);
                prop_assert!((fd - hy.column(c)).norm() < 1e-6 * (1.0 + fd.norm()), "Hy col {c}");
            }
        }
    }

    proptest! {
        /// `command_for` inverts h: h(x, command_for(x, u)) = u.
        #[test]
        fn command_for_inverts_the_control_law(x in state(), u in proptest::collection::vec(-20.0f64..20.0, 6)) {
            let m = model();
            let u = Wrench6::from_column_slice(&u);
            let y = m.command_for(&x, &u);
            let back = m.control(&x, &y);
            prop_assert!((back - u).norm() < 1e-9 * (1.0 + u.norm()), "{back} vs {u}");
        }
    }

    proptest! {
        /// The structured propagation equals the full 12-state one, value and Jacobians.
        #[test]
        fn structured_jacobians_equal_the_full_propagation(x in state(), y in command()) {
            let m = model();
            let (x1, a1, b1) = m.step_with_jacobians(&x, &y);
            let (x2, a2, b2) = m.step_with_jacobians_full(&x, &y);
            prop_assert!((x1 - x2).amax() < 1e-12, "{x1} vs {x2}");
            prop_assert!((x1 - m.step(&x, &y)).amax() < 1e-12);
            prop_assert!((a1 - a2).amax() < 1e-10, "{a1} vs {a2}");
            prop_assert!((b1 - b2).amax() < 1e-10, "{b1} vs {b2}");
        }

        /// Jacobians of the thrust-driven map against central differences.
        #[test]
        fn thrust_step_jacobians_match_finite_differences(x in state(), dz in proptest::collection::vec(-3.0f64..3.0, 12)) {
            let m = model();
            let z = vehicle::tilt_quad::rotor::hover_thrusts(&m.params) + vehicle::tilt_quad::rotor::Thrusts12::from_column_slice(&dz);
            let (xn, a, b) = m.thrust_step_with_jacobians(&x, &z);
            prop_assert!((xn - m.thrust_step(&x, &z)).norm() < 1e-12);
            let h = 1e-6;
            for c in 0..12 {
                let mut d = State::zeros();
                d[c] = h;
                let fd = (m.thrust_step(&(x + d), &z) - m.thrust_step(&(x - d), &z)) / (2.0 * h);
                prop_assert!((fd - a.column(c)).norm() < 1e-5 * (1.0 + fd.norm()), "A col {c}: {fd} vs {}", a.column(c));
                let mut dz = vehicle::tilt_quad::rotor::Thrusts12::zeros();
                dz[c] = h;
                let fd = (m.thrust_step(&x, &(z + dz)) - m.thrust_step(&x, &(z - dz))) / (2.0 * h);
                prop_assert!((fd - b.column(c)).norm() < 1e-5 * (1.0 + fd.norm()), "B col {c}");
            }
        }

        /// Jacobians of `command_for` against central differences.
        #[test]
        fn command_for_jacobians_match_finite_differences(x in state(), u in proptest::collection::vec(-20.0f64..20.0, 6)) {
            let m = model();
            let u = Wrench6::from_column_slice(&u);
            let (_, yx, yu) = m.command_for_with_jacobians(&x, &u);
            let h = 1e-6;
            for c in 0..12 {
                let mut d = State::zeros();
                d[c] = h;
                let fd = (m.command_for(&(x + d), &u) - m.command_for(&(x - d), &u)) / (2.0 * h);
                prop_assert!((fd - yx.column(c)).norm() < 1e-6 * (1.0 + fd.norm()), "Yx col {c}");
            }
            for c in 0..6 {
                let mut d = Wrench6::zeros();
                d[c] = h;
                let fd = (m.command_for(&x, &(u + d)) - m.command_for(&x, &(u - d))) / (2.0 * h);
                prop_assert!((fd - yu.column(c)).norm() < 1e-6 * (1.0 + fd.norm()), "Yu col {c}");
            }
        }
    }

    /// The discrete model against the plant's own integrator: the rigid body of
    /// `vehicle::dynamics` under (29)-(30) recomputed every 1 ms, over one sample.
    #[test]
    fn model_matches_the_plant_over_one_sample() {
        let m = model();
        let x0 = State::from_column_slice(&[
            0.0, 0.0, 1.0, 0.05, -0.03, 0.1, 0.2, 0.0, -0.1, 0.1, 0.0, -0.2,
        ]);
        let y = Command::from_column_slice(&[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let mut body = vehicle::dynamics::RigidBody::from_x(&std::array::from_fn(|i| x0[i]));
        for _ in 0..100 {
            let xs = State::from_column_slice(&body.to_x());
            let u = m.control(&xs, &y);
            body = body.rk4_step(
                &m.params.inertial(),
                &Vector3::new(u[0], u[1], u[2]),
                &Vector3::new(u[3], u[4], u[5]),
                1e-3,
            );
        }
        let plant = State::from_column_slice(&body.to_x());
        let pred = m.step(&x0, &y);
        // The plant holds u for 1 ms (zero-order hold at 1 kHz); the model is continuous.
        assert!(
            (plant - pred).norm() < 2e-2,
            "plant {plant} vs model {pred}"
        );
    }
}
