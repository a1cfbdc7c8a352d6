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

#[cfg(test)]
mod tests {
    use super::*;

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
