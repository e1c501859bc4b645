//! The continuous algebraic Riccati equation A^T P + P A - P B R^-1 B^T P + Q = 0, for the
//! body-rate LQR of seed 002 eq. (60)-(62): the stabilising solution by the matrix sign
//! function of the Hamiltonian, refined by Newton-Kleinman steps.

use nalgebra::{DMatrix, DVector};

/// Solves the CARE for the stabilising P; `None` when the iteration fails (no stabilising
/// solution: (A, B) not stabilisable or (A, Q) with an unobservable mode on the axis).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let rinv = r.clone().try_inverse()?;
    let g = b * &rinv * b.transpose();
    // H = [A, -G; -Q, -A^T].
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    // Sign iteration with determinant scaling: Z <- (c Z + (c Z)^-1) / 2.
    let mut z = h;
    for _ in 0..100 {
        let zi = z.clone().try_inverse()?;
        let det = z.determinant().abs();
        let c = if det > 0.0 && det.is_finite() {
            det.powf(-1.0 / (2 * n) as f64)
        } else {
            1.0
        };
        let next = (&z * c + zi / c) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if change < 1e-13 {
            break;
        }
    }
    // [W12; W22 + I] P = -[W11 + I; W21].
    let w11 = z.view((0, 0), (n, n)).into_owned();
    let w12 = z.view((0, n), (n, n)).into_owned();
    let w21 = z.view((n, 0), (n, n)).into_owned();
    let w22 = z.view((n, n), (n, n)).into_owned();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(w22 + &eye));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(w11 + &eye)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-w21));
    let lt = lhs.transpose();
    let mut p = (&lt * &lhs).try_inverse()? * lt * rhs;
    p = (&p + p.transpose()) * 0.5;
    // Newton-Kleinman: with K = R^-1 B^T P, solve (A - B K)^T P + P (A - B K) = -(Q + K^T R K).
    for _ in 0..4 {
        let k = &rinv * b.transpose() * &p;
        let acl = a - b * &k;
        let rhs = -(q + k.transpose() * r * &k);
        p = lyapunov(&acl, &rhs)?;
        p = (&p + p.transpose()) * 0.5;
    }
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Solves X^T P + P X = C by its Kronecker form.
fn lyapunov(x: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = x.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    // vec(X^T P) = (I kron X^T) vec P; vec(P X) = (X^T kron I) vec P (column-major vec).
    let m = eye.kronecker(&x.transpose()) + x.transpose().kronecker(&eye);
    let v = DVector::from_column_slice(c.as_slice());
    let sol = m.lu().solve(&v)?;
    Some(DMatrix::from_column_slice(n, n, sol.as_slice()))
}

/// The residual norm of the CARE at P (Frobenius).
pub fn residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let rinv = r
        .clone()
        .try_inverse()
        .unwrap_or_else(|| DMatrix::identity(r.nrows(), r.nrows()));
    (a.transpose() * p + p * a - p * b * rinv * b.transpose() * p + q).norm()
}
