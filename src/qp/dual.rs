//! Dual Newton back end for many variables: the structure of [`BoxEqQp`] — few equality rows
//! (n, the coordinates) against many variables (m, the muscles), a diagonal `W` and box
//! bounds — makes the problem an unconstrained one in the n multipliers.
//!
//! # Algorithm
//!
//! For multipliers `λ ∈ ℝⁿ` the box-constrained minimiser of the Lagrangian
//! `½uᵀWu − cᵀu − λᵀ(Bu − b)` is, variable by variable,
//!
//! ```text
//!   u_i(λ) = clip((c + Bᵀλ)_i / w_i, lo_i, hi_i),
//! ```
//!
//! and the dual function `d(λ) = L(u(λ), λ)` is concave, piecewise quadratic and once
//! differentiable with `∇d(λ) = b − B u(λ)` (the negative equality residual) and generalised
//! Hessian `−M(λ)`, `M = B_F W_F⁻¹ B_Fᵀ` over the variables `F` strictly inside their box.
//! The method maximises `d`:
//!
//! 1. Newton direction `Δ = (M + δI)⁻¹ ∇d(λ)` (n × n Cholesky; `δ = 1e-12 · max(diag M,
//!    maxᵢ ‖B_i‖²/w_i)` keeps it defined when few variables are free);
//! 2. exact line search: `φ(t) = d(λ + tΔ)` is concave and piecewise quadratic, so its slope
//!    `φ′(t) = Δᵀb − Σᵢ (BᵀΔ)ᵢ u_i(λ + tΔ)` is piecewise linear and non-increasing; the
//!    breakpoints (where a variable meets a bound) are sorted and walked to the root;
//! 3. `λ ← λ + t*Δ`, until the residual `‖Bu(λ) − b‖` is below the feasibility threshold τ
//!    and the free set is the one the last step assumed (the last step then was the exact
//!    solve of that face: the polish of [`super::ActiveSetQp`]), or below `10⁻³ τ`.
//!
//! Each iteration costs `O(m n² + n³ + m log m)`, against the `O(m³)` factorisations of a
//! primal active set on `W + ρBᵀB`: hundreds of muscles take microseconds to milliseconds.
//!
//! **Infeasibility.** When `φ′` stays positive along `Δ` to `t → ∞` the dual is unbounded, a
//! certificate that `{Bu = b, lo ≤ u ≤ hi}` is empty; so is a step that changes λ but
//! neither the free set nor the residual (it moved along a direction `ν` with `Bᵀν = 0` on
//! the variables that could move, and the residual has a part along `ν`: `d` grows linearly
//! there). The elastic problem
//! `½uᵀWu − cᵀu + ½ρ‖Bu − b‖²` over the box is then solved the same way: its dual is
//! `d(λ) − ‖λ‖²/(2ρ)`, strongly concave (gradient `b − Bu(λ) − λ/ρ`, Hessian `−(M + I/ρ)`),
//! and its maximiser gives the elastic minimiser `u(λ)` ([`QpStatus::Saturated`]), as for
//! every back end.
//!
//! A hard ascent that does not converge within `max_iter` steps also goes to the elastic
//! problem; its answer is `Saturated` only when the elastic residual `ν = b − Bu` proves the
//! equalities infeasible (Farkas: `νᵀb > max over the box of νᵀBu`).
//!
//! **Failures.** Invalid input, a Cholesky pivot that is not positive and finite, no
//! convergence within `max_iter` steps, or a stall without a certificate give
//! [`QpStatus::Failed`] (the caller falls back to clarabel). The multipliers of the last solve warm-start the next one.

#![allow(clippy::needless_range_loop)] // dense index-heavy linear algebra reads best with indices

use crate::qp::boxqp::{BoxEqQp, BoxEqQpSolver, QpSettings, QpSolution, QpStatus};
use nalgebra::DVector;

/// Regularisation of the Newton system relative to its scale (see the module docs).
const NEWTON_REGULARISATION: f64 = 1e-12;
/// A solve stops at once below this fraction of the feasibility threshold τ.
const TIGHT_FRACTION: f64 = 1e-3;
/// Relative margin by which a Farkas certificate must separate `b` from what the box reaches.
const FARKAS_MARGIN: f64 = 1e-9;
/// A residual that moved less than this fraction of its size in a step that kept its face
/// did not move (the infeasibility test of the module docs).
const STILL_RESIDUAL: f64 = 1e-9;

/// How one maximisation of the dual ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ascent {
    /// The gradient is within the threshold.
    Converged,
    /// The dual grows without bound along a direction (the hard problem is infeasible).
    Unbounded,
    /// `max_iter` steps, or a numerical breakdown.
    Stalled,
}

/// The dual Newton back end; keeps its workspaces and the last multipliers (warm start).
#[derive(Clone, Debug, Default)]
pub struct DualNewtonQp {
    m: usize,
    n: usize,
    lam: Vec<f64>,
    warm: bool,
    /// `c + Bᵀλ` and the box minimiser `u(λ)`.
    a: Vec<f64>,
    u: Vec<f64>,
    /// Free flags of the current iterate and of the last Newton step.
    free: Vec<bool>,
    free_step: Vec<bool>,
    /// Gradient, direction, Newton matrix (n×n, row major).
    g: Vec<f64>,
    g_prev: Vec<f64>,
    dir: Vec<f64>,
    mat: Vec<f64>,
    /// `BᵀΔ` and the line search's breakpoints (time, slope change).
    bd: Vec<f64>,
    events: Vec<(f64, f64)>,
}

impl DualNewtonQp {
    /// A new solver without warm-start information.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets the stored multipliers (the next solve starts from λ = 0).
    pub fn reset(&mut self) {
        self.warm = false;
    }

    fn ensure_dims(&mut self, m: usize, n: usize) {
        if self.m == m && self.n == n && self.a.len() == m {
            return;
        }
        self.m = m;
        self.n = n;
        self.warm = false;
        self.lam = vec![0.0; n];
        self.a = vec![0.0; m];
        self.u = vec![0.0; m];
        self.free = vec![false; m];
        self.free_step = vec![false; m];
        self.g = vec![0.0; n];
        self.g_prev = vec![0.0; n];
        self.dir = vec![0.0; n];
        self.mat = vec![0.0; n * n];
        self.bd = vec![0.0; m];
        self.events = Vec::with_capacity(2 * m);
    }

    /// `u(λ)`, the free set and the gradient `b − Bu − λ/ρ` (no `λ/ρ` term for the hard
    /// problem, `inv_rho = 0`); returns `‖gradient‖₂`.
    fn primal(&mut self, p: &BoxEqQp, inv_rho: f64) -> f64 {
        let (m, n) = (self.m, self.n);
        let bm = &p.b_mat.as_slice()[..m * n]; // column major: B[(r,i)] = bm[i*n + r]
        for r in 0..n {
            self.g[r] = p.b[r] - inv_rho * self.lam[r];
        }
        for i in 0..m {
            let col = &bm[i * n..(i + 1) * n];
            let mut a = p.c[i];
            for r in 0..n {
                a += col[r] * self.lam[r];
            }
            self.a[i] = a;
            let v = a / p.w[i];
            let (ui, free) = if v <= p.lo[i] {
                (p.lo[i], false)
            } else if v >= p.hi[i] {
                (p.hi[i], false)
            } else {
                (v, true)
            };
            self.u[i] = ui;
            self.free[i] = free;
            for r in 0..n {
                self.g[r] -= col[r] * ui;
            }
        }
        self.g.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    /// The Newton direction `(M + I/ρ + δI)⁻¹ g` into `dir`; `false` on a breakdown.
    fn newton_direction(&mut self, p: &BoxEqQp, inv_rho: f64) -> bool {
        let (m, n) = (self.m, self.n);
        let bm = &p.b_mat.as_slice()[..m * n];
        let mat = &mut self.mat[..n * n];
        mat.iter_mut().for_each(|x| *x = 0.0);
        let mut col_scale = 0.0f64;
        for i in 0..m {
            let col = &bm[i * n..(i + 1) * n];
            let iw = 1.0 / p.w[i];
            if self.free[i] {
                for r in 0..n {
                    let t = col[r] * iw;
                    for q in 0..=r {
                        mat[r * n + q] += t * col[q];
                    }
                }
            }
            col_scale = col_scale.max(col.iter().map(|x| x * x).sum::<f64>() * iw);
        }
        let dmax = (0..n).fold(col_scale, |acc, r| acc.max(mat[r * n + r]));
        let delta = NEWTON_REGULARISATION * dmax.max(f64::MIN_POSITIVE) + inv_rho;
        for r in 0..n {
            mat[r * n + r] += delta;
        }
        // Cholesky (lower triangle, row major), then the two triangular solves.
        for j in 0..n {
            let mut d = mat[j * n + j];
            for q in 0..j {
                d -= mat[j * n + q] * mat[j * n + q];
            }
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let d = d.sqrt();
            mat[j * n + j] = d;
            for i in j + 1..n {
                let mut v = mat[i * n + j];
                for q in 0..j {
                    v -= mat[i * n + q] * mat[j * n + q];
                }
                mat[i * n + j] = v / d;
            }
        }
        let x = &mut self.dir[..n];
        x.copy_from_slice(&self.g[..n]);
        for i in 0..n {
            let mut v = x[i];
            for q in 0..i {
                v -= mat[i * n + q] * x[q];
            }
            x[i] = v / mat[i * n + i];
        }
        for i in (0..n).rev() {
            let mut v = x[i];
            for q in i + 1..n {
                v -= mat[q * n + i] * x[q];
            }
            x[i] = v / mat[i * n + i];
        }
        x.iter().all(|v| v.is_finite())
    }

    /// The exact maximiser `t* ≥ 0` of `φ(t) = d(λ + tΔ)` (see the module docs); `None` when
    /// `φ` grows without bound.
    fn line_search(&mut self, p: &BoxEqQp, inv_rho: f64) -> Option<f64> {
        let (m, n) = (self.m, self.n);
        let bm = &p.b_mat.as_slice()[..m * n];
        let dir = &self.dir[..n];
        // φ′(0) = Δᵀg > 0, and the slope of φ′ from the free variables and the λ/ρ term.
        let mut value: f64 = dir.iter().zip(&self.g).map(|(d, g)| d * g).sum();
        let mut slope = -inv_rho * dir.iter().map(|d| d * d).sum::<f64>();
        self.events.clear();
        for i in 0..m {
            let col = &bm[i * n..(i + 1) * n];
            let mut d = 0.0;
            for r in 0..n {
                d += col[r] * dir[r];
            }
            self.bd[i] = d;
            if d == 0.0 {
                continue;
            }
            let k = d * d / p.w[i];
            // Times at which (a_i + t d)/w_i meets lo_i and hi_i; free in between.
            let t_lo = (p.w[i] * p.lo[i] - self.a[i]) / d;
            let t_hi = (p.w[i] * p.hi[i] - self.a[i]) / d;
            let (enter, exit) = if d > 0.0 { (t_lo, t_hi) } else { (t_hi, t_lo) };
            let enter = if enter.is_nan() { f64::NEG_INFINITY } else { enter };
            let exit = if exit.is_nan() { f64::INFINITY } else { exit };
            if exit <= 0.0 || exit <= enter {
                continue;
            }
            if enter <= 0.0 {
                slope -= k;
            } else {
                self.events.push((enter, -k));
            }
            if exit.is_finite() {
                self.events.push((exit, k));
            }
        }
        self.events.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
        let mut t0 = 0.0;
        for &(te, ds) in &self.events {
            let at = value + slope * (te - t0);
            if at <= 0.0 && slope < 0.0 {
                return Some(t0 - value / slope);
            }
            value = at;
            t0 = te;
            slope += ds;
        }
        if slope < 0.0 {
            Some(t0 - value / slope)
        } else if value <= 0.0 {
            Some(t0)
        } else {
            None
        }
    }

    /// Maximise the dual of the hard (`inv_rho = 0`) or elastic problem from the current λ.
    fn ascend(&mut self, p: &BoxEqQp, s: &QpSettings, tau: f64, inv_rho: f64, iters: &mut usize) -> Ascent {
        let n = self.n;
        let mut have_step = false;
        loop {
            let gn = self.primal(p, inv_rho);
            if !gn.is_finite() {
                return Ascent::Stalled;
            }
            let same_face = have_step && self.free == self.free_step;
            if gn <= TIGHT_FRACTION * tau || (gn <= tau && same_face) {
                return Ascent::Converged;
            }
            // A step that changed λ but neither the face nor the residual moved along a
            // direction ν with Bᵀν = 0 on every variable it could free, and the residual has a
            // part along ν: `d` grows linearly along ν, the equalities cannot be met.
            let dg = self.g.iter().zip(&self.g_prev).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            if inv_rho == 0.0 && same_face && dg <= STILL_RESIDUAL * gn {
                return Ascent::Unbounded;
            }
            self.g_prev.copy_from_slice(&self.g);
            if *iters >= s.max_iter {
                return if gn <= tau { Ascent::Converged } else { Ascent::Stalled };
            }
            *iters += 1;
            if !self.newton_direction(p, inv_rho) {
                return Ascent::Stalled;
            }
            self.free_step.copy_from_slice(&self.free);
            have_step = true;
            let Some(t) = self.line_search(p, inv_rho) else { return Ascent::Unbounded };
            if !(t.is_finite() && t >= 0.0) {
                return Ascent::Stalled;
            }
            for r in 0..n {
                self.lam[r] += t * self.dir[r];
            }
        }
    }

    /// Whether the residual `ν = b − Bu` of the current iterate proves the equalities
    /// infeasible over the box (Farkas): `νᵀb > max_{lo ≤ u ≤ hi} νᵀBu`, by more than
    /// rounding.
    fn infeasibility_proven(&self, p: &BoxEqQp) -> bool {
        let (m, n) = (self.m, self.n);
        let bm = &p.b_mat.as_slice()[..m * n];
        let mut nu = p.b.to_vec();
        for i in 0..m {
            for r in 0..n {
                nu[r] -= bm[i * n + r] * self.u[i];
            }
        }
        let target: f64 = nu.iter().zip(p.b).map(|(a, b)| a * b).sum();
        let nu_norm = nu.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (mut reach, mut scale) = (0.0, target.abs());
        for i in 0..m {
            let col = &bm[i * n..(i + 1) * n];
            let d: f64 = (0..n).map(|r| col[r] * nu[r]).sum();
            // (`Bᵀν` at rounding level counts as zero: an unbounded variable then reaches nothing.)
            let col_norm = col.iter().map(|x| x * x).sum::<f64>().sqrt();
            let d = if d.abs() <= 1e-10 * col_norm * nu_norm { 0.0 } else { d };
            let best = if d > 0.0 {
                d * p.hi[i]
            } else if d < 0.0 {
                d * p.lo[i]
            } else {
                0.0
            };
            if !best.is_finite() {
                return false;
            }
            reach += best;
            scale += best.abs();
        }
        target - reach > FARKAS_MARGIN * scale.max(f64::MIN_POSITIVE)
    }

    fn finish_into(&mut self, p: &BoxEqQp, status: QpStatus, iters: usize, out: &mut QpSolution) {
        if out.u.len() != self.m {
            out.u = DVector::zeros(self.m);
        }
        out.u.copy_from_slice(&self.u);
        out.residual = p.residual(&self.u);
        out.objective = p.objective(&self.u);
        out.status = status;
        out.iterations = iters;
    }
}

impl BoxEqQpSolver for DualNewtonQp {
    fn solve(&mut self, p: &BoxEqQp, s: &QpSettings) -> QpSolution {
        let mut out = QpSolution {
            u: DVector::zeros(p.m()),
            status: QpStatus::Solved,
            residual: 0.0,
            objective: 0.0,
            iterations: 0,
        };
        self.solve_into(p, s, &mut out);
        out
    }

    fn solve_into(&mut self, p: &BoxEqQp, s: &QpSettings, out: &mut QpSolution) {
        if let Err(e) = p.validate() {
            *out = QpSolution::failed(p, DVector::zeros(p.m()), e, 0);
            return;
        }
        self.ensure_dims(p.m(), p.n());
        if !(self.warm && self.lam.iter().all(|x| x.is_finite())) {
            self.lam.iter_mut().for_each(|x| *x = 0.0);
        }
        let tau = s.feas_threshold(p);
        let mut iters = 0;
        let hard = self.ascend(p, s, tau, 0.0, &mut iters);
        if hard == Ascent::Converged {
            self.warm = true;
            return self.finish_into(p, QpStatus::Solved, iters, out);
        }
        // Unbounded (or stalled): the elastic problem, from λ = 0 (the hard iterate may have
        // run off to infinity).
        let rho = s.penalty_for(p);
        self.lam.iter_mut().for_each(|x| *x = 0.0);
        let mut elastic_iters = 0;
        let elastic = self.ascend(p, s, tau, 1.0 / rho, &mut elastic_iters);
        iters += elastic_iters;
        if elastic != Ascent::Converged {
            self.warm = false;
            let u = DVector::from_column_slice(&self.u);
            *out = QpSolution::failed(p, u, "dual Newton did not converge (elastic problem)", iters);
            return;
        }
        // Borderline: the elastic minimiser meets the equalities within τ (the feasible set
        // is empty by less than the tolerance), as the other back ends count it. Otherwise
        // infeasibility must be proven (Farkas), or the caller's fallback decides.
        let status = if p.residual(&self.u) <= tau {
            QpStatus::Solved
        } else if hard == Ascent::Unbounded || self.infeasibility_proven(p) {
            QpStatus::Saturated
        } else {
            self.warm = false;
            let u = DVector::from_column_slice(&self.u);
            *out = QpSolution::failed(p, u, "dual Newton did not converge", iters);
            return;
        };
        self.warm = true;
        self.finish_into(p, status, iters, out);
    }
}
