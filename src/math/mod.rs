//! Numeric types used everywhere in sinew: `f64` and nalgebra's dense types, plus a
//! first-order dual number for exact time derivatives.
//!
//! sinew fixes the float type once (`f64`) instead of being generic over it; the only
//! generic code is the kinematics/dynamics kernel, which is written over `Scalar` so that
//! the same routine evaluated on [`Dual`] numbers returns a value *and* its exact time
//! derivative along a given direction (forward-mode automatic differentiation).

pub(crate) mod banded;
mod cubic_spline;
mod dual;
pub mod filter;
mod quintic_spline;
mod rng;

pub(crate) use cubic_spline::CubicSpline;
pub use dual::Dual;
pub(crate) use dual::Scalar;
pub use filter::Lowpass;
pub(crate) use quintic_spline::QuinticFit;
pub use quintic_spline::QuinticSpline;
pub use rng::SplitMix64;

/// Dense column vector of `f64` (joint or muscle space).
pub type DVec = nalgebra::DVector<f64>;
/// Dense matrix of `f64`.
pub type DMat = nalgebra::DMatrix<f64>;
/// 3-vector over any [`Scalar`].
pub(crate) type Vec3<T> = nalgebra::Vector3<T>;
/// 3×3 matrix over any [`Scalar`].
pub(crate) type Mat3<T> = nalgebra::Matrix3<T>;

/// Degrees → radians.
pub fn deg(x_deg: f64) -> f64 {
    x_deg.to_radians()
}

/// The solution `P` of `Aᵀ P + P A = −Q` for the error dynamics of decoupled joints:
/// `A = [[0, I], [−K_p, −K_d]]` and `Q = diag(Q_p, Q_v)` with diagonal `K_p, K_d, Q_p, Q_v`
/// (`kp`, `kd`, `q_p`, `q_v`, one entry per joint, all positive). Exact and O(n): the equation
/// splits into one 2×2 problem per joint `j` (angle `j`, speed `n + j`), whose entries solve
///
/// `−2 k_p p₁₂ = −q_p`, `p₁₁ − k_d p₁₂ − k_p p₂₂ = 0`, `2 p₁₂ − 2 k_d p₂₂ = −q_v`,
///
/// i.e. `p₁₂ = q_p/(2 k_p)`, `p₂₂ = (q_v + 2 p₁₂)/(2 k_d)`, `p₁₁ = k_p p₂₂ + k_d p₁₂`, and every
/// entry coupling two joints is zero. Each block is positive definite (`p₁₁ p₂₂ − p₁₂² > 0`
/// for positive gains), as `P` must be for a stable `A`. No eigen-decomposition is involved,
/// so the repeated defective eigenvalue of `kp = kd²/4` (critical damping, e.g. the default
/// `kp = kd = 4`: `−2` of multiplicity `2n`), which stalls a Schur iteration, is no harder
/// than any other gain. The tests check it against a dense Bartels–Stewart solve
/// (`solve_lyapunov`, test builds only: no gain setting needs the general path).
pub(crate) fn lyapunov_decoupled_joints(kp: &[f64], kd: &[f64], q_p: &[f64], q_v: &[f64]) -> DMat {
    let n = kp.len();
    assert!(kd.len() == n && q_p.len() == n && q_v.len() == n, "lyapunov_decoupled_joints: one entry per joint");
    let mut p = DMat::zeros(2 * n, 2 * n);
    for j in 0..n {
        let p12 = q_p[j] / (2.0 * kp[j]);
        let p22 = (q_v[j] + 2.0 * p12) / (2.0 * kd[j]);
        let p11 = kp[j] * p22 + kd[j] * p12;
        p[(j, j)] = p11;
        p[(j, n + j)] = p12;
        p[(n + j, j)] = p12;
        p[(n + j, n + j)] = p22;
    }
    p
}

#[cfg(test)]
/// Solve the continuous Lyapunov equation `Aᵀ P + P A = −Q` for `P` in O(n³) by the
/// Bartels–Stewart method: the real Schur form `A = U T Uᵀ` (T quasi-upper-triangular with 1×1
/// and 2×2 diagonal blocks) turns the equation into `Tᵀ X + X T = −Uᵀ Q U`, solved block by
/// block by substitution, and `P = U X Uᵀ`. Returns `None` when there is no unique solution
/// (A has eigenvalues with λ_i + λ_j = 0) or the Schur form does not converge.
pub(crate) fn solve_lyapunov(a: &DMat, q: &DMat) -> Option<DMat> {
    let n = a.nrows();
    assert!(a.is_square() && q.shape() == (n, n), "solve_lyapunov: A and Q must be n × n");
    if n == 0 {
        return Some(DMat::zeros(0, 0));
    }
    if !a.iter().chain(q.iter()).all(|x| x.is_finite()) {
        return None;
    }
    let (u, t) = a.clone().try_schur(f64::EPSILON, SCHUR_MAX_ITERATIONS_PER_ROW * n)?.unpack();
    let blocks = schur_blocks(&t)?;
    let c = -(u.transpose() * q * &u);
    let x = solve_quasi_triangular_lyapunov(&t, &blocks, &c)?;
    let p = &u * x * u.transpose();
    if !p.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Symmetrise away round-off.
    Some((&p + p.transpose()) * 0.5)
}

#[cfg(test)]
/// Iteration budget of the Schur decomposition, per row of A.
const SCHUR_MAX_ITERATIONS_PER_ROW: usize = 100;

#[cfg(test)]
/// The diagonal blocks `(start, size)` of a real Schur form `t` (size 1, or 2 for a pair of
/// complex eigenvalues); `None` if `t` is not quasi-triangular.
fn schur_blocks(t: &DMat) -> Option<Vec<(usize, usize)>> {
    let n = t.nrows();
    let mut blocks = Vec::with_capacity(n);
    let mut k = 0;
    while k < n {
        let size = if k + 1 < n && t[(k + 1, k)] != 0.0 { 2 } else { 1 };
        // Below a 2×2 block the next sub-diagonal entry must be zero.
        if size == 2 && k + 2 < n && t[(k + 2, k + 1)] != 0.0 {
            return None;
        }
        blocks.push((k, size));
        k += size;
    }
    Some(blocks)
}

#[cfg(test)]
/// Solve `Tᵀ X + X T = C` for quasi-upper-triangular `T` with diagonal blocks `blocks`.
///
/// For blocks `i, j`: `T_iiᵀ X_ij + X_ij T_jj = C_ij − Σ_{k<i} T_kiᵀ X_kj − Σ_{l<j} X_il T_lj`,
/// so the blocks are found in order of increasing `i` and `j`, each from a Sylvester equation of
/// size at most 2×2 (a 4×4 linear system).
fn solve_quasi_triangular_lyapunov(t: &DMat, blocks: &[(usize, usize)], c: &DMat) -> Option<DMat> {
    let n = t.nrows();
    let mut x = DMat::zeros(n, n);
    for &(i0, p) in blocks {
        for &(j0, r) in blocks {
            // Right-hand side of block (i, j).
            let mut rhs = [[0.0; 2]; 2];
            for a in 0..p {
                for b in 0..r {
                    let (ia, jb) = (i0 + a, j0 + b);
                    let mut v = c[(ia, jb)];
                    for k in 0..i0 {
                        v -= t[(k, ia)] * x[(k, jb)];
                    }
                    for l in 0..j0 {
                        v -= x[(ia, l)] * t[(l, jb)];
                    }
                    rhs[a][b] = v;
                }
            }
            // (I_r ⊗ T_iiᵀ + T_jjᵀ ⊗ I_p) vec(Y) = vec(rhs), vec column-major: Y[a, b] ↦ a + p b.
            let dim = p * r;
            let mut m = DMat::zeros(dim, dim);
            let mut v = DVec::zeros(dim);
            for a in 0..p {
                for b in 0..r {
                    let row = a + p * b;
                    v[row] = rhs[a][b];
                    // (T_iiᵀ Y)[a, b] = Σ_a' T[i0 + a', i0 + a] Y[a', b]
                    for a2 in 0..p {
                        m[(row, a2 + p * b)] += t[(i0 + a2, i0 + a)];
                    }
                    // (Y T_jj)[a, b] = Σ_b' Y[a, b'] T[j0 + b', j0 + b]
                    for b2 in 0..r {
                        m[(row, a + p * b2)] += t[(j0 + b2, j0 + b)];
                    }
                }
            }
            let y = m.lu().solve(&v)?;
            if !y.iter().all(|e| e.is_finite()) {
                return None;
            }
            for a in 0..p {
                for b in 0..r {
                    x[(i0 + a, j0 + b)] = y[a + p * b];
                }
            }
        }
    }
    Some(x)
}

/// The smallest positive setting (a gain, weight, stiffness, length or mass) accepted from a
/// file: its reciprocal and square stay finite and non-zero (`1e-150² = 1e-300`), so no
/// `1/x` or `x²` of the computations overflows or vanishes (a subnormal gain such as 5e-324
/// has an infinite reciprocal).
pub const MIN_POSITIVE_SETTING: f64 = 1e-150;
/// The largest setting accepted from a file (`1e150² = 1e300` is still finite).
pub const MAX_SETTING: f64 = 1e150;

/// Whether `x` is a usable positive setting: finite and in
/// `[MIN_POSITIVE_SETTING, MAX_SETTING]`.
pub(crate) fn usable_positive(x: f64) -> bool {
    (MIN_POSITIVE_SETTING..=MAX_SETTING).contains(&x)
}

/// Whether `x` is a usable gain or weight: finite and at least [`MIN_POSITIVE_SETTING`] (its
/// reciprocal stays finite; a huge gain is allowed, and a run it makes overflow stops with an
/// error naming the quantity).
pub(crate) fn usable_gain(x: f64) -> bool {
    x.is_finite() && x >= MIN_POSITIVE_SETTING
}

/// Whether every value of `xs` is finite: `0·x` is `±0` for a finite `x` and NaN for an
/// infinite or NaN one, so the sum is zero exactly when all are finite (four lanes, which
/// the compiler keeps in one vector register).
pub(crate) fn all_finite(xs: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = xs.chunks_exact(4);
    let mut rest = 0.0;
    for x in chunks.remainder() {
        rest += x * 0.0;
    }
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x * 0.0;
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + rest == 0.0
}

/// `xᵀ A x` without allocating.
pub(crate) fn quadratic_form(a: &DMat, x: &DVec) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        let col: f64 = (0..a.nrows()).map(|i| x[i] * a[(i, j)]).sum();
        s += col * x[j];
    }
    s
}

/// Binds `$d` to the dimension `$n` as a [`nalgebra::Dim`] and evaluates `$body`:
/// `Const::<N>` for `1 ≤ N ≤ 6` (the joint counts of the models sinew is run on), `Dyn(n)`
/// otherwise. A small dense kernel written over `D: Dim` then has its loops unrolled and
/// its bounds checks removed for the common sizes, while the same code serves any size.
macro_rules! with_dim {
    ($n:expr, $d:ident => $body:expr) => {
        $crate::math::with_dim!(@sizes $n, $d, $body, 1 2 3 4 5 6)
    };
    (@sizes $n:expr, $d:ident, $body:expr, $($k:literal)+) => {
        match $n {
            $($k => {
                let $d = nalgebra::Const::<$k>;
                $body
            })+
            n => {
                let $d = nalgebra::Dyn(n);
                $body
            }
        }
    };
}
pub(crate) use with_dim;

/// Cholesky factor `A = L Lᵀ` of a symmetric positive definite `a` into `l` (lower triangle;
/// no allocation). Returns `false` if `a` is not positive definite.
pub(crate) fn cholesky_into(a: &DMat, l: &mut DMat) -> bool {
    with_dim!(a.nrows(), d => cholesky_in(d, a.as_slice(), l.as_mut_slice()))
}

/// [`cholesky_into`] on column-major slices of an `nd × nd` matrix.
#[inline(always)]
fn cholesky_in<D: nalgebra::Dim>(nd: D, a: &[f64], l: &mut [f64]) -> bool {
    let n = nd.value();
    let (a, l) = (&a[..n * n], &mut l[..n * n]);
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[k * n + j] * l[k * n + j];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let djj = d.sqrt();
        l[j * n + j] = djj;
        for i in j + 1..n {
            let mut s = a[j * n + i];
            for k in 0..j {
                s -= l[k * n + i] * l[k * n + j];
            }
            l[j * n + i] = s / djj;
            l[i * n + j] = 0.0;
        }
    }
    true
}

/// Solve `L Lᵀ x = b` in place (`b` becomes `x`) with the factor of [`cholesky_into`].
pub(crate) fn cholesky_solve_in_place(l: &DMat, b: &mut DVec) {
    with_dim!(l.nrows(), d => cholesky_solve_in(d, l.as_slice(), b.as_mut_slice()))
}

/// [`cholesky_solve_in_place`] on slices (`l` column-major, `nd × nd`).
#[inline(always)]
fn cholesky_solve_in<D: nalgebra::Dim>(nd: D, l: &[f64], b: &mut [f64]) {
    let n = nd.value();
    let (l, b) = (&l[..n * n], &mut b[..n]);
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The factor and solve at every size from 1 to 9 (compile-time kernels for n ≤ 6, the
    /// run-time one above: `with_dim`) against nalgebra's, and an indefinite matrix refused.
    #[test]
    fn cholesky_matches_nalgebra_at_every_size() {
        let mut rng = SplitMix64::new(7);
        let mut random = |k: usize| -> Vec<f64> { (0..k).map(|_| 2.0 * rng.uniform() - 1.0).collect() };
        for n in 1..=9 {
            for _ in 0..20 {
                let a = DMat::from_vec(n, n, random(n * n));
                let a = &a * a.transpose() + DMat::identity(n, n) * n as f64;
                let mut l = DMat::from_element(n, n, f64::NAN);
                assert!(cholesky_into(&a, &mut l), "n = {n}: SPD matrix refused");
                let expect = a.clone().cholesky().expect("SPD").l();
                assert!((&l - &expect).amax() <= 1e-13 * expect.amax(), "n = {n}: factor {l} against {expect}");
                let b = DVec::from_vec(random(n));
                let mut x = b.clone();
                cholesky_solve_in_place(&l, &mut x);
                assert!((&a * &x - &b).amax() <= 1e-12, "n = {n}: residual of the solve");
            }
            let mut bad = DMat::identity(n, n);
            bad[(n - 1, n - 1)] = -1.0;
            assert!(!cholesky_into(&bad, &mut DMat::zeros(n, n)), "n = {n}: indefinite matrix accepted");
        }
    }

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

    fn residual(a: &DMat, p: &DMat, q: &DMat) -> f64 {
        (a.transpose() * p + p * a + q).norm() / q.norm().max(1.0)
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

    /// A random stable matrix: a random matrix shifted left of its spectral abscissa bound,
    /// so that its eigenvalues include complex pairs (2×2 Schur blocks) and real ones.
    fn random_stable(rng: &mut SplitMix64, n: usize) -> DMat {
        let mut a = DMat::from_fn(n, n, |_, _| 2.0 * rng.uniform() - 1.0);
        // Gershgorin: every eigenvalue has real part ≤ max_i (a_ii + Σ_{j≠i} |a_ij|).
        let bound = (0..n)
            .map(|i| a[(i, i)] + (0..n).filter(|&j| j != i).map(|j| a[(i, j)].abs()).sum::<f64>())
            .fold(f64::MIN, f64::max);
        let shift = bound + 0.1 + rng.uniform();
        for i in 0..n {
            a[(i, i)] -= shift;
        }
        a
    }

    #[test]
    fn lyapunov_residual_is_small_for_random_stable_matrices() {
        let mut rng = SplitMix64::new(7);
        let mut saw_complex_pair = false;
        for n in (2..=80).step_by(3).chain([80]) {
            let a = random_stable(&mut rng, n);
            let b = DMat::from_fn(n, n, |_, _| 2.0 * rng.uniform() - 1.0);
            let q = &b * b.transpose() + DMat::identity(n, n);
            let p = solve_lyapunov(&a, &q).unwrap_or_else(|| panic!("n = {n}: no solution"));
            let r = residual(&a, &p, &q);
            assert!(r < 1e-10, "n = {n}: relative residual {r:e}");
            assert!((&p - p.transpose()).amax() < 1e-9 * p.amax());
            assert!(p.clone().cholesky().is_some(), "n = {n}: P must be positive definite for stable A");
            let t = a.clone().schur().unpack().1;
            saw_complex_pair |= (0..n - 1).any(|k| t[(k + 1, k)] != 0.0);
        }
        assert!(saw_complex_pair, "the test must exercise 2×2 Schur blocks");
    }

    #[test]
    fn lyapunov_matches_the_per_joint_closed_form_for_diagonal_gains() {
        // A = [[0, I], [−Kp, −Kd]], Q = diag(q_p, q_v): the equation splits per joint into
        // 2×2 problems with p12 = q_p/(2 kp), p22 = (q_v + 2 p12)/(2 kd), p11 = kp p22 + kd p12.
        for n in [1, 3, 10, 40] {
            let kp: Vec<f64> = (0..n).map(|j| 20.0 + 7.0 * j as f64).collect();
            let kd: Vec<f64> = (0..n).map(|j| 5.0 + 0.5 * j as f64).collect();
            let qp: Vec<f64> = (0..n).map(|j| 1.0 + j as f64).collect();
            let qv: Vec<f64> = (0..n).map(|j| 0.5 + 0.1 * j as f64).collect();
            let mut a = DMat::zeros(2 * n, 2 * n);
            let mut q = DMat::zeros(2 * n, 2 * n);
            for j in 0..n {
                a[(j, n + j)] = 1.0;
                a[(n + j, j)] = -kp[j];
                a[(n + j, n + j)] = -kd[j];
                q[(j, j)] = qp[j];
                q[(n + j, n + j)] = qv[j];
            }
            let p = solve_lyapunov(&a, &q).unwrap();
            let expect = lyapunov_decoupled_joints(&kp, &kd, &qp, &qv);
            assert!((a.transpose() * &expect + &expect * &a + &q).amax() < 1e-12 * expect.amax());
            let err = (&p - &expect).amax() / expect.amax();
            assert!(err < 1e-10, "n = {n}: relative error {err:e}");
        }
    }

    #[test]
    fn lyapunov_without_a_unique_solution_is_none() {
        // Eigenvalues ±1: λ_1 + λ_2 = 0.
        let a = DMat::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        assert!(solve_lyapunov(&a, &DMat::identity(2, 2)).is_none());
        assert!(solve_lyapunov(&DMat::zeros(0, 0), &DMat::zeros(0, 0)).is_some());
    }
}
