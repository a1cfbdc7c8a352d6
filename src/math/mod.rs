//! Numeric types used everywhere in sinew: `f64` and nalgebra's dense types, plus a
//! first-order dual number for exact time derivatives.
//!
//! sinew fixes the float type once (`f64`) instead of being generic over it; the only
//! generic code is the kinematics/dynamics kernel, which is written over [`Scalar`] so that
//! the same routine evaluated on [`Dual`] numbers returns a value *and* its exact time
//! derivative along a given direction (forward-mode automatic differentiation).

mod dual;

pub use dual::{Dual, Scalar};

/// Dense column vector of `f64` (joint or muscle space).
pub type DVec = nalgebra::DVector<f64>;
/// Dense matrix of `f64`.
pub type DMat = nalgebra::DMatrix<f64>;
/// 3-vector over any [`Scalar`].
pub type Vec3<T> = nalgebra::Vector3<T>;
/// 3×3 matrix over any [`Scalar`].
pub type Mat3<T> = nalgebra::Matrix3<T>;

/// Degrees → radians.
pub fn deg(x_deg: f64) -> f64 {
    x_deg.to_radians()
}

/// Solve the continuous Lyapunov equation `Aᵀ P + P A = −Q` for `P` (dense, by the
/// Kronecker form `(I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P) = −vec(Q)`). Returns `None` when the linear
/// system is singular (A has eigenvalues λ_i + λ_j = 0).
pub fn solve_lyapunov(a: &DMat, q: &DMat) -> Option<DMat> {
    let k = a.nrows();
    let at = a.transpose();
    let eye = DMat::identity(k, k);
    let big = eye.kronecker(&at) + at.kronecker(&eye);
    let rhs = -DVec::from_column_slice(q.as_slice());
    let sol = big.lu().solve(&rhs)?;
    let p = DMat::from_column_slice(k, k, sol.as_slice());
    // Symmetrise away round-off.
    Some((&p + p.transpose()) * 0.5)
}

/// `xᵀ A x` without allocating.
pub fn quadratic_form(a: &DMat, x: &DVec) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        let col: f64 = (0..a.nrows()).map(|i| x[i] * a[(i, j)]).sum();
        s += col * x[j];
    }
    s
}

/// Cholesky factor `A = L Lᵀ` of a symmetric positive definite `a` into `l` (lower triangle;
/// no allocation). Returns `false` if `a` is not positive definite.
pub fn cholesky_into(a: &DMat, l: &mut DMat) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let djj = d.sqrt();
        l[(j, j)] = djj;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / djj;
            l[(j, i)] = 0.0;
        }
    }
    true
}

/// Solve `L Lᵀ x = b` in place (`b` becomes `x`) with the factor of [`cholesky_into`].
pub fn cholesky_solve_in_place(l: &DMat, b: &mut DVec) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_matches_nalgebra() {
        let a = DMat::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let mut l = DMat::zeros(3, 3);
        assert!(cholesky_into(&a, &mut l));
        let mut x = DVec::from_vec(vec![1.0, -2.0, 0.5]);
        let expect = a.clone().cholesky().unwrap().solve(&x);
        cholesky_solve_in_place(&l, &mut x);
        assert!((x - expect).amax() < 1e-14);
        let bad = DMat::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(!cholesky_into(&bad, &mut DMat::zeros(2, 2)));
    }

    #[test]
    fn lyapunov_residual_is_small() {
        let a = DMat::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -4.0]);
        let q = DMat::identity(2, 2);
        let p = solve_lyapunov(&a, &q).unwrap();
        let res = a.transpose() * &p + &p * &a + &q;
        assert!(res.norm() < 1e-12, "residual {}", res.norm());
        assert!(p.clone().cholesky().is_some(), "P must be positive definite");
    }
}
