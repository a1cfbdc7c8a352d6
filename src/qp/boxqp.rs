//! Problem definition, settings, results and the back-end trait shared by all
//! solvers of the *box- and equality-constrained diagonal QP*
//!
//! ```text
//!   minimise    ½ uᵀ W u − cᵀ u            W = diag(w), w_i > 0
//!   subject to  B u = b                    B ∈ ℝ^{n×m}
//!               lo ≤ u ≤ hi                (entries may be ±∞, lo_i = hi_i allowed)
//! ```
//!
//! # Semantics (identical for every back end)
//!
//! 1. If the feasible set `{u : B u = b, lo ≤ u ≤ hi}` is non-empty the exact
//!    minimiser is returned with [`QpStatus::Solved`].
//! 2. Otherwise the minimiser of the *elastic* problem
//!
//!    ```text
//!      minimise ½ uᵀ W u − cᵀ u + ½ ρ ‖B u − b‖²   subject to lo ≤ u ≤ hi
//!    ```
//!
//!    is returned with [`QpStatus::Saturated`]; `residual = ‖B u − b‖₂`.
//!    ρ is [`QpSettings::penalty`] or, by default,
//!    `ρ = 1e6 · maxᵢ wᵢ / max(‖B‖_F², 1e-12)` (see [`QpSettings::penalty_for`]).
//! 3. Numerical failures are reported as [`QpStatus::Failed`], never as a panic.
//!
//! **Feasibility tolerance.** A point is *equality feasible* when
//! `‖B u − b‖₂ ≤ τ` with `τ = feas_tol · max(1, ‖b‖₂)`
//! ([`QpSettings::feas_threshold`]). A back end reports `Solved` only for a
//! box-feasible `u` within that threshold; when no such point is found the
//! problem is treated as infeasible (case 2).

#![allow(clippy::needless_range_loop)] // dense index-based linear algebra

use crate::error::FieldError;
use crate::math::all_finite;
use nalgebra::{DMatrix, DVector};

/// The problem data (borrowed).
///
/// `minimise ½ uᵀ diag(w) u − cᵀ u  s.t.  b_mat · u = b,  lo ≤ u ≤ hi`.
///
/// Dimensions: `w, c, lo, hi ∈ ℝ^m`, `b_mat ∈ ℝ^{n×m}`, `b ∈ ℝ^n`.
/// Bounds may be `-∞` / `+∞`; `lo_i == hi_i` fixes a variable.
#[derive(Clone, Copy, Debug)]
pub struct BoxEqQp<'a> {
    /// Diagonal of the Hessian `W`, every entry finite and `> 0`.
    pub w: &'a [f64],
    /// Linear term `c` (the objective contains `−cᵀu`).
    pub c: &'a [f64],
    /// Equality matrix `B` (n×m, dense, may be rank deficient, may have zero columns).
    pub b_mat: &'a DMatrix<f64>,
    /// Equality right-hand side `b ∈ ℝ^n`.
    pub b: &'a [f64],
    /// Lower bounds (may be `-∞`).
    pub lo: &'a [f64],
    /// Upper bounds (may be `+∞`).
    pub hi: &'a [f64],
}

impl BoxEqQp<'_> {
    /// Number of variables `m`.
    pub fn m(&self) -> usize {
        self.w.len()
    }

    /// Number of equality constraints `n`.
    pub fn n(&self) -> usize {
        self.b.len()
    }

    /// Checks dimensions, finiteness, `w > 0` and `lo ≤ hi`
    /// (`lo_i < +∞`, `hi_i > −∞`). Returns a human readable reason on failure.
    pub fn validate(&self) -> Result<(), String> {
        let m = self.m();
        let n = self.n();
        if self.c.len() != m || self.lo.len() != m || self.hi.len() != m {
            return Err(format!(
                "dimension mismatch: w has {m} entries, c {}, lo {}, hi {}",
                self.c.len(),
                self.lo.len(),
                self.hi.len()
            ));
        }
        if self.b_mat.nrows() != n || self.b_mat.ncols() != m {
            return Err(format!(
                "dimension mismatch: B is {}x{}, expected {n}x{m}",
                self.b_mat.nrows(),
                self.b_mat.ncols()
            ));
        }
        if !(all_finite(self.w) && self.w.iter().fold(f64::INFINITY, |a, &x| a.min(x)) > 0.0) {
            return Err("w must be finite and strictly positive".into());
        }
        if !(all_finite(self.c) && all_finite(self.b)) {
            return Err("c and b must be finite".into());
        }
        if !all_finite(self.b_mat.as_slice()) {
            return Err("B must be finite".into());
        }
        for i in 0..m {
            let (l, h) = (self.lo[i], self.hi[i]);
            if l.is_nan() || h.is_nan() || l > h || l == f64::INFINITY || h == f64::NEG_INFINITY {
                return Err(format!("empty or invalid bounds for variable {i}: [{l}, {h}]"));
            }
        }
        Ok(())
    }

    /// Objective `½ uᵀ W u − cᵀ u` (without any elastic penalty).
    pub fn objective(&self, u: &[f64]) -> f64 {
        u.iter().zip(self.w).zip(self.c).map(|((&ui, &wi), &ci)| 0.5 * wi * ui * ui - ci * ui).sum()
    }

    /// Equality residual `‖B u − b‖₂`.
    pub fn residual(&self, u: &[f64]) -> f64 {
        let n = self.n();
        let mut s = 0.0;
        for r in 0..n {
            let mut v = -self.b[r];
            for (i, ui) in u.iter().enumerate() {
                v += self.b_mat[(r, i)] * ui;
            }
            s += v * v;
        }
        s.sqrt()
    }

    /// Elastic objective `½ uᵀ W u − cᵀ u + ½ ρ ‖B u − b‖²`.
    pub fn elastic_objective(&self, u: &[f64], rho: f64) -> f64 {
        let r = self.residual(u);
        self.objective(u) + 0.5 * rho * r * r
    }
}

/// Outcome classification of a solve.
#[derive(Clone, Debug, PartialEq)]
pub enum QpStatus {
    /// The feasible set is non-empty and `u` is its minimiser (within tolerances).
    Solved,
    /// The equalities cannot be met within the bounds; `u` minimises the
    /// elastic problem `½uᵀWu − cᵀu + ½ρ‖Bu − b‖²` over the box.
    Saturated,
    /// Numerical failure or invalid input; see the back end for what `u` holds.
    Failed {
        /// Human readable cause (e.g. `"cycling"`).
        reason: String,
    },
}

/// Result of a solve.
#[derive(Clone, Debug)]
pub struct QpSolution {
    /// The (approximate) minimiser, always of length `m`.
    pub u: DVector<f64>,
    /// Classification, see [`QpStatus`].
    pub status: QpStatus,
    /// `‖B u − b‖₂` at the returned `u`.
    pub residual: f64,
    /// `½ uᵀ W u − cᵀ u` at the returned `u` (the elastic penalty is *not* included).
    pub objective: f64,
    /// Back-end specific iteration count (active-set iterations, or interior
    /// point iterations summed over the hard and elastic solves).
    pub iterations: usize,
}

impl QpSolution {
    /// A `Failed` solution holding `u` (residual/objective evaluated if dims allow).
    pub fn failed(p: &BoxEqQp, u: DVector<f64>, reason: impl Into<String>, iterations: usize) -> Self {
        let ok = u.len() == p.m() && p.b_mat.ncols() == p.m() && p.b_mat.nrows() == p.n();
        let (residual, objective) = if ok && p.c.len() == p.m() {
            (p.residual(u.as_slice()), p.objective(u.as_slice()))
        } else {
            (f64::NAN, f64::NAN)
        };
        QpSolution { u, status: QpStatus::Failed { reason: reason.into() }, residual, objective, iterations }
    }
}

/// Solver settings shared by all back ends.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// Relative equality-feasibility tolerance: `u` counts as feasible when
    /// `‖B u − b‖₂ ≤ feas_tol · max(1, ‖b‖₂)`. Default `1e-8`.
    pub feas_tol: f64,
    /// Elastic penalty ρ. `None` (default) means
    /// `ρ = 1e6 · maxᵢ wᵢ / max(‖B‖_F², 1e-12)`.
    pub penalty: Option<f64>,
    /// Iteration cap: per bound-constrained sub-problem for the active-set
    /// back end (exceeding it yields `Failed { reason: "cycling" }`), and the
    /// interior-point iteration limit for Clarabel. Default `200`.
    pub max_iter: usize,
    /// Maximum number of augmented-Lagrangian (multiplier) updates used by the
    /// active-set back end to decide feasibility. Default `50`.
    pub max_outer: usize,
    /// Relative optimality tolerance used to accept bound violations
    /// (`opt_tol · (1 + |bound|)`) and wrong-signed bound multipliers
    /// (`opt_tol · (1 + ‖c‖∞ + ‖W u‖∞)`). Default `1e-9`.
    pub opt_tol: f64,
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings { feas_tol: 1e-8, penalty: None, max_iter: 200, max_outer: 50, opt_tol: 1e-9 }
    }
}

impl QpSettings {
    /// Tolerances positive and finite, `max_iter ≥ 1`, `max_outer ≥ 1`, a given penalty
    /// positive and finite. Errors give the field and the reason.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (field, x) in [("feas_tol", self.feas_tol), ("opt_tol", self.opt_tol)] {
            if !(x.is_finite() && x > 0.0) {
                return Err(FieldError::new(field, format!("must be positive and finite, got {x}")));
            }
        }
        if let Some(r) = self.penalty {
            if !(r.is_finite() && r > 0.0) {
                return Err(FieldError::new("penalty", format!("must be positive and finite, got {r}")));
            }
        }
        if self.max_iter == 0 {
            return Err(FieldError::new("max_iter", "must be at least 1"));
        }
        if self.max_outer == 0 {
            return Err(FieldError::new("max_outer", "must be at least 1"));
        }
        Ok(())
    }

    /// The elastic penalty ρ actually used for problem `p`:
    /// `penalty` if set, else `1e6 · maxᵢ wᵢ / max(‖B‖_F², 1e-12)`.
    pub fn penalty_for(&self, p: &BoxEqQp) -> f64 {
        if let Some(r) = self.penalty {
            return r;
        }
        let wmax = p.w.iter().fold(0.0f64, |a, &x| a.max(x));
        let bf2 = p.b_mat.iter().map(|x| x * x).sum::<f64>();
        1e6 * wmax / bf2.max(1e-12)
    }

    /// Absolute feasibility threshold `τ = feas_tol · max(1, ‖b‖₂)`.
    pub(crate) fn feas_threshold(&self, p: &BoxEqQp) -> f64 {
        let bn = p.b.iter().map(|x| x * x).sum::<f64>().sqrt();
        self.feas_tol * bn.max(1.0)
    }
}

/// A back end: interchangeable solvers for [`BoxEqQp`] with the semantics
/// described in the [module documentation](crate::qp).
pub trait BoxEqQpSolver {
    /// Solves `p` with settings `s`. Never panics on valid or invalid data;
    /// invalid data yields `QpStatus::Failed`.
    fn solve(&mut self, p: &BoxEqQp, s: &QpSettings) -> QpSolution;
    /// [`BoxEqQpSolver::solve`] into a reused solution (back ends on the hot path override
    /// this to avoid allocating).
    fn solve_into(&mut self, p: &BoxEqQp, s: &QpSettings, out: &mut QpSolution) {
        *out = self.solve(p, s);
    }
}

/// Per-index dual violation of `d = g − Bᵀλ` for class `(at_lo, at_hi)`.
fn dual_piece(d: f64, at_lo: bool, at_hi: bool) -> f64 {
    match (at_lo, at_hi) {
        (true, true) => 0.0,
        (true, false) => (-d).max(0.0),
        (false, true) => d.max(0.0),
        (false, false) => d.abs(),
    }
}

/// Finds λ minimising the convex, piecewise quadratic dual violation
/// `Φ(λ) = Σᵢ dual_piece((g − Bᵀλ)ᵢ)²` by a damped semismooth Gauss–Newton
/// iteration (pseudo-inverse steps, Armijo backtracking), started from the
/// least-squares multiplier of the free variables. Returns `max_i dual_piece`.
fn min_dual_violation(p: &BoxEqQp, g: &[f64], lo_act: &[bool], hi_act: &[bool]) -> f64 {
    let (m, n) = (p.m(), p.n());
    let bt = p.b_mat.transpose(); // m×n
    let gv = DVector::from_column_slice(g);
    let eval = |lam: &DVector<f64>| -> (f64, f64, DVector<f64>) {
        let d = &gv - &bt * lam;
        let mut phi = 0.0;
        let mut mx = 0.0f64;
        for i in 0..m {
            let v = dual_piece(d[i], lo_act[i], hi_act[i]);
            phi += v * v;
            mx = mx.max(v);
        }
        (phi, mx, d)
    };
    if n == 0 {
        return eval(&DVector::zeros(0)).1;
    }
    // Gauss–Newton step on the currently "violating" pieces (free ones always count).
    let step = |d: &DVector<f64>, all_free: bool| -> DVector<f64> {
        let rows: Vec<usize> = (0..m)
            .filter(|&i| {
                let free = !lo_act[i] && !hi_act[i];
                free || (!all_free && dual_piece(d[i], lo_act[i], hi_act[i]) > 0.0)
            })
            .collect();
        if rows.is_empty() {
            return DVector::zeros(n);
        }
        let a = DMatrix::from_fn(rows.len(), n, |k, r| bt[(rows[k], r)]);
        let rhs = DVector::from_fn(rows.len(), |k, _| d[rows[k]]);
        let svd = a.svd(true, true);
        let smax = svd.singular_values.iter().fold(0.0f64, |x, &y| x.max(y));
        svd.solve(&rhs, 1e-12 * smax.max(1e-300)).unwrap_or_else(|_| DVector::zeros(n))
    };
    let mut lam = DVector::zeros(n);
    let (_, _, d0) = eval(&lam);
    lam += step(&d0, true);
    let (mut phi, mut mx, mut d) = eval(&lam);
    for _ in 0..100 {
        if mx == 0.0 {
            break;
        }
        let dl = step(&d, false);
        let mut t = 1.0;
        let mut improved = false;
        while t > 1e-10 {
            let cand = &lam + &dl * t;
            let (phi2, mx2, d2) = eval(&cand);
            if phi2 < phi * (1.0 - 1e-4 * t) {
                lam = cand;
                phi = phi2;
                mx = mx2;
                d = d2;
                improved = true;
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    mx
}

/// Relative KKT violation of `u` for the *hard* problem (independent of any
/// solver; no finite differences).
///
/// With `g = W u − c` and index classes (tolerance `1e-7 · (1 + |bound|)`):
/// *free* `F`, *at lower* `L`, *at upper* `U`, *fixed* (both), the reduced
/// gradient `d(λ) = g − Bᵀλ` must satisfy `d_F = 0`, `d_L ≥ 0`, `d_U ≤ 0`
/// (`d_L`, `−d_U` are the bound multipliers). λ is chosen to minimise the
/// squared violation `Σ_F d² + Σ_L (d)₋² + Σ_U (d)₊²` (convex in λ), starting
/// from the least-squares λ of the free variables; this also handles
/// rank-deficient `B_F`, where the free variables alone do not determine λ.
///
/// Returns `max( primal / (1 + ‖b‖∞),  dual / (1 + ‖c‖∞ + ‖W u‖∞) )` where
/// `primal = max(‖B u − b‖∞, max bound violation)` and `dual = max_i` violation of `d_i`.
pub fn kkt_violation(p: &BoxEqQp, u: &DVector<f64>) -> f64 {
    let m = p.m();
    let n = p.n();
    if u.len() != m || p.validate().is_err() {
        return f64::INFINITY;
    }
    let mut primal = 0.0f64;
    for r in 0..n {
        let mut v = -p.b[r];
        for i in 0..m {
            v += p.b_mat[(r, i)] * u[i];
        }
        primal = primal.max(v.abs());
    }
    for i in 0..m {
        primal = primal.max(p.lo[i] - u[i]).max(u[i] - p.hi[i]);
    }
    let g: Vec<f64> = (0..m).map(|i| p.w[i] * u[i] - p.c[i]).collect();
    let lo_act: Vec<bool> =
        (0..m).map(|i| p.lo[i].is_finite() && (u[i] - p.lo[i]).abs() <= 1e-7 * (1.0 + p.lo[i].abs())).collect();
    let hi_act: Vec<bool> =
        (0..m).map(|i| p.hi[i].is_finite() && (u[i] - p.hi[i]).abs() <= 1e-7 * (1.0 + p.hi[i].abs())).collect();
    let dual = min_dual_violation(p, &g, &lo_act, &hi_act);
    let bscale = 1.0 + p.b.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let cscale =
        1.0 + p.c.iter().fold(0.0f64, |a, x| a.max(x.abs())) + (0..m).fold(0.0f64, |a, i| a.max((p.w[i] * u[i]).abs()));
    (primal / bscale).max(dual / cscale)
}

/// Relative KKT violation of `u` for the *elastic* problem
/// `min ½uᵀWu − cᵀu + ½ρ‖Bu − b‖²  s.t. lo ≤ u ≤ hi` (a pure box QP).
///
/// With `g = W u − c + ρ Bᵀ(B u − b)` this is the projected-gradient norm
/// (`|g_i|` for free, `(−g_i)₊` at lower, `(g_i)₊` at upper, same tolerance as
/// [`kkt_violation`]) plus the bound violation, divided by
/// `1 + ‖c‖∞ + ‖W u‖∞ + ‖ρ Bᵀ(B u − b)‖∞`.
pub fn elastic_kkt_violation(p: &BoxEqQp, u: &DVector<f64>, rho: f64) -> f64 {
    let m = p.m();
    let n = p.n();
    if u.len() != m || p.validate().is_err() {
        return f64::INFINITY;
    }
    let mut r = vec![0.0; n];
    for (k, rk) in r.iter_mut().enumerate() {
        *rk = -p.b[k];
        for i in 0..m {
            *rk += p.b_mat[(k, i)] * u[i];
        }
    }
    let mut viol = 0.0f64;
    let mut bviol = 0.0f64;
    let mut scale = 1.0 + p.c.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for i in 0..m {
        let mut pen = 0.0;
        for (k, rk) in r.iter().enumerate() {
            pen += rho * p.b_mat[(k, i)] * rk;
        }
        scale = scale.max(1.0 + (p.w[i] * u[i]).abs() + pen.abs());
        let g = p.w[i] * u[i] - p.c[i] + pen;
        let lo_act = p.lo[i].is_finite() && u[i] - p.lo[i] <= 1e-7 * (1.0 + p.lo[i].abs());
        let hi_act = p.hi[i].is_finite() && p.hi[i] - u[i] <= 1e-7 * (1.0 + p.hi[i].abs());
        let v = match (lo_act, hi_act) {
            (true, true) => 0.0,
            (true, false) => (-g).max(0.0),
            (false, true) => g.max(0.0),
            (false, false) => g.abs(),
        };
        viol = viol.max(v);
        bviol = bviol.max(p.lo[i] - u[i]).max(u[i] - p.hi[i]);
    }
    (viol / scale).max(bviol)
}
