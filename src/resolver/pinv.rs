//! Pseudoinverse resolver (the paper's baseline) and its weighted least-norm variant.
//!
//! With `W = diag(w) > 0`: `u = W^{-1/2} (B_S W^{-1/2})⁺ b`, which for full row rank equals
//! `W⁻¹ B_Sᵀ (B_S W⁻¹ B_Sᵀ)⁻¹ b` (the least-`‖u‖_W` solution), and for `W = I` is `B_S⁺ b`.
//! The pseudoinverse comes from an SVD (one-sided Jacobi); singular values below `rel_cutoff · σ_max` are
//! treated as zero (a slack muscle has `Φ′ = 0`, so its column vanishes and it drops out).
//! When `B_S` loses row rank the result is the least-squares solution and the evaluation is
//! flagged [`ResolveStatus::Saturated`]. With actuators the same weighted least norm is taken
//! over `(u, ḟ)` with `[B_S  D]` and the weights of [`super::ActuatorRates`].

use super::{InnerProblem, Resolution, ResolveStatus, Resolver, ResolverKind};
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Default relative singular-value cut-off: well above round-off (`≈ 1e-16 · cond`) and far
/// below the spread of the shoulder's `B_S` singular values (≈ 1e-3 … 1).
pub const DEFAULT_PINV_REL_CUTOFF: f64 = 1e-9;
/// Relative residual `‖B_S u − b‖/max(‖b‖, 1)` above which an evaluation counts as saturated.
pub const DEFAULT_PINV_RESIDUAL_TOL: f64 = 1e-8;

/// Pseudoinverse settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PinvSettings {
    /// Singular values below `rel_cutoff · σ_max` are zeroed (dimensionless).
    pub rel_cutoff: f64,
    /// Relative residual that flags an evaluation as saturated.
    pub residual_tol: f64,
}

impl PinvSettings {
    /// `rel_cutoff` in `[0, 1)`, `residual_tol ≥ 0` and finite.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(self.rel_cutoff.is_finite() && self.rel_cutoff >= 0.0 && self.rel_cutoff < 1.0) {
            return Err(FieldError::new("rel_cutoff", format!("must be in [0, 1), got {}", self.rel_cutoff)));
        }
        if !(self.residual_tol.is_finite() && self.residual_tol >= 0.0) {
            return Err(FieldError::new("residual_tol", format!("must be finite and ≥ 0, got {}", self.residual_tol)));
        }
        Ok(())
    }
}

impl Default for PinvSettings {
    fn default() -> Self {
        PinvSettings { rel_cutoff: DEFAULT_PINV_REL_CUTOFF, residual_tol: DEFAULT_PINV_RESIDUAL_TOL }
    }
}

/// Relative off-orthogonality at which the one-sided Jacobi sweeps stop (≈ machine ε).
const JACOBI_TOL: f64 = 1e-15;
/// Sweep cap of the one-sided Jacobi SVD (it converges quadratically; n ≤ a few joints).
const JACOBI_MAX_SWEEPS: usize = 40;

/// The (weighted) pseudoinverse resolver. The SVD is a one-sided (Hestenes) Jacobi SVD of
/// `Aᵀ = (B_S W^{-1/2})ᵀ` (m × n) in reused buffers: rotations `V` make the columns of `Aᵀ V`
/// orthogonal, `Aᵀ V = U Σ`, so `A⁺ b = Σ_j x_j (v_jᵀ b)/σ_j²` with `x_j` the rotated columns.
/// Jacobi is accurate to high relative precision in every singular value, allocates nothing
/// once the buffers are sized, and is warm-started from the previous evaluation's `V`.
#[derive(Clone, Debug)]
pub struct Pinv {
    settings: PinvSettings,
    /// Columns of `Aᵀ` (n columns of length m, column-major), rotated in place.
    x: Vec<f64>,
    /// Accumulated rotations `V` (n × n, column-major).
    v: Vec<f64>,
    inv_sqrt_w: Vec<f64>,
    /// The weights `inv_sqrt_w` was computed from.
    weights: Vec<f64>,
    /// `(u, ḟ)` of a problem with actuators.
    uf: Vec<f64>,
}

impl Pinv {
    /// New resolver.
    pub fn new(settings: PinvSettings) -> Self {
        Pinv { settings, x: Vec::new(), v: Vec::new(), inv_sqrt_w: Vec::new(), weights: Vec::new(), uf: Vec::new() }
    }
}

impl Resolver for Pinv {
    fn kind(&self) -> ResolverKind {
        ResolverKind::Pinv
    }

    fn resolve_into(&mut self, p: &InnerProblem, out: &mut Resolution) {
        let n = p.b_s.nrows();
        let (residual, sweeps, status) = match p.actuators {
            None => crate::math::with_dim!(n, d => self.solve_in(d, p.b_s, p.weights, p.b, out.u.as_mut_slice())),
            Some(a) => {
                let mut uf = std::mem::take(&mut self.uf);
                uf.resize(a.b_full.ncols(), 0.0);
                let r = crate::math::with_dim!(n, d => self.solve_in(d, a.b_full, a.weights, p.b, &mut uf));
                out.set_rates(&uf);
                self.uf = uf;
                r
            }
        };
        out.residual = residual;
        out.iterations = sweeps;
        out.status = status;
    }
}

impl Pinv {
    /// The weighted least-norm solution of `B u = b` (`B` n × m, weights `w`) into `u`, with
    /// the number of coordinates `n = nd.value()` as a [`nalgebra::Dim`] (known at compile
    /// time for the common sizes): its residual `‖B u − b‖₂`, the Jacobi sweeps and the
    /// outcome (`u = 0` when it is not finite).
    #[inline(always)]
    fn solve_in<D: nalgebra::Dim>(
        &mut self,
        nd: D,
        b_mat: &crate::math::DMat,
        weights: &crate::math::DVec,
        rhs: &crate::math::DVec,
        u: &mut [f64],
    ) -> (f64, usize, ResolveStatus) {
        let (n, m) = (nd.value(), b_mat.ncols());
        // Warm start: B_S changes little between evaluations, so the previous rotations V
        // nearly diagonalise the new AᵀA; start from X = Aᵀ V_prev (V stays orthogonal).
        let warm = self.v.len() == n * n && self.x.len() == n * m;
        self.x.resize(n * m, 0.0);
        if self.weights.as_slice() != weights.as_slice() {
            self.weights.clear();
            self.weights.extend_from_slice(weights.as_slice());
            self.inv_sqrt_w.clear();
            self.inv_sqrt_w.extend(weights.iter().map(|w| 1.0 / w.sqrt()));
        }
        if !warm {
            self.v.clear();
            self.v.extend((0..n * n).map(|k| if k % (n + 1) == 0 { 1.0 } else { 0.0 }));
        }
        // B_S is n × m column-major: its column k is bs[k n .. (k + 1) n].
        let bs = b_mat.as_slice();
        for (j, xj) in self.x.chunks_exact_mut(m).enumerate() {
            let vj = &self.v[j * n..(j + 1) * n];
            for (k, (xjk, bk)) in xj.iter_mut().zip(bs.chunks_exact(n)).enumerate() {
                let mut acc = 0.0;
                for (b, v) in bk.iter().zip(vj) {
                    acc += b * v;
                }
                *xjk = acc * self.inv_sqrt_w[k];
            }
        }
        let (x, v) = (&mut self.x, &mut self.v);
        let mut sweeps = 0;
        loop {
            let mut off: f64 = 0.0;
            for a in 0..n {
                for b in a + 1..n {
                    // Columns a < b of X and of V, as disjoint slices.
                    let (x_lo, x_hi) = x.split_at_mut(b * m);
                    let (xa_col, xb_col) = (&mut x_lo[a * m..(a + 1) * m], &mut x_hi[..m]);
                    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                    for (&xa, &xb) in xa_col.iter().zip(xb_col.iter()) {
                        alpha += xa * xa;
                        beta += xb * xb;
                        gamma += xa * xb;
                    }
                    if gamma == 0.0 || alpha == 0.0 || beta == 0.0 {
                        continue;
                    }
                    let rel = gamma.abs() / (alpha * beta).sqrt();
                    off = off.max(rel);
                    if rel <= JACOBI_TOL {
                        continue;
                    }
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = c * t;
                    for (pa, pb) in xa_col.iter_mut().zip(xb_col.iter_mut()) {
                        let (xa, xb) = (*pa, *pb);
                        *pa = c * xa - s * xb;
                        *pb = s * xa + c * xb;
                    }
                    let (v_lo, v_hi) = v.split_at_mut(b * n);
                    for (pa, pb) in v_lo[a * n..(a + 1) * n].iter_mut().zip(v_hi[..n].iter_mut()) {
                        let (va, vb) = (*pa, *pb);
                        *pa = c * va - s * vb;
                        *pb = s * va + c * vb;
                    }
                }
            }
            sweeps += 1;
            // Convergence is quadratic: a sweep that started at `off` leaves ≈ off², so a
            // sweep starting below √tol ends at the tolerance.
            if off <= JACOBI_TOL.sqrt() || sweeps >= JACOBI_MAX_SWEEPS {
                break;
            }
        }
        // σ_j = ‖x_j‖; y = Σ_j x_j (v_jᵀ b)/σ_j² over σ_j > cut-off.
        let sigma2 = |xj: &[f64]| -> f64 { xj.iter().map(|x| x * x).sum() };
        let mut smax: f64 = 0.0;
        for xj in x.chunks_exact(m) {
            smax = smax.max(sigma2(xj).sqrt());
        }
        let cut = self.settings.rel_cutoff * smax;
        u.fill(0.0);
        let b = rhs.as_slice();
        for (xj, vj) in x.chunks_exact(m).zip(v.chunks_exact(n)) {
            let s2 = sigma2(xj);
            if s2.sqrt() <= cut || s2 == 0.0 {
                continue;
            }
            let vb: f64 = vj.iter().zip(b).map(|(v, b)| v * b).sum();
            let f = vb / s2;
            for (uk, xk) in u.iter_mut().zip(xj) {
                *uk += xk * f;
            }
        }
        let mut res2 = 0.0;
        for (uk, w) in u.iter_mut().zip(&self.inv_sqrt_w) {
            *uk *= w;
        }
        for i in 0..n {
            let mut r = -b[i];
            for (bk, uk) in bs.chunks_exact(n).zip(u.iter()) {
                r += bk[i] * uk;
            }
            res2 += r * r;
        }
        let residual = res2.sqrt();
        let status = if !u.iter().all(|x| x.is_finite()) {
            u.fill(0.0);
            ResolveStatus::Failed("non-finite pseudoinverse solution; u = 0".into())
        } else if smax > 0.0 && residual <= self.settings.residual_tol * rhs.norm().max(1.0) {
            ResolveStatus::Solved
        } else {
            ResolveStatus::Saturated
        };
        (residual, sweeps, status)
    }
}
