//! Dense primal active-set back end specialised to diagonal `W`.
//!
//! # Algorithm
//!
//! Notation: a *working set* assigns every variable a [`VarState`]; `X` is the
//! set of variables held at a bound (`u_X` = that bound), `F` the free ones.
//!
//! **1. Reduced (exact) solve for a working set — "polish".** With `u_X` fixed,
//! the KKT system of the hard problem restricted to `F` is
//!
//! ```text
//!   W_F u_F − c_F − B_Fᵀ λ = 0,      B_F u_F = b − B_X u_X
//! ⇒ u_F = W_F⁻¹ (c_F + B_Fᵀ λ),     (B_F W_F⁻¹ B_Fᵀ) λ = b − B_X u_X − B_F W_F⁻¹ c_F .
//! ```
//!
//! The n×n matrix `M = B_F W_F⁻¹ B_Fᵀ` is factorised by a semidefinite LDLᵀ
//! that drops pivots `≤ 1e-12 · max diag(M)`; for a consistent right-hand side
//! this still yields a valid λ (rank-deficient `B_F`), otherwise the equality
//! residual exposes the inconsistency. The working set is **optimal** when
//! `‖Bu − b‖ ≤ τ`, `u_F` lies in its box, and the bound multipliers
//! `μ_i = (W u − c − Bᵀλ)_i` satisfy `μ_i ≥ 0` at lower and `μ_i ≤ 0` at upper
//! bounds (all within `opt_tol`). A stored working set from the previous call
//! (warm start) is tried this way first — when it is still optimal the solve
//! costs one n×n factorisation.
//!
//! **2. Augmented Lagrangian on a box QP.** Otherwise the method of
//! multipliers is run with the elastic penalty ρ:
//!
//! ```text
//!   u_k = argmin_{lo≤u≤hi} ½ uᵀ (W + ρBᵀB) u − (c + Bᵀλ_k + ρ Bᵀ b)ᵀ u
//!   λ_{k+1} = λ_k − ρ (B u_k − b),     λ_0 = 0.
//! ```
//!
//! `u_0` is *exactly* the elastic minimiser (kept for the `Saturated` case).
//! Each box QP has SPD Hessian `H = W + ρBᵀB` and is solved by a textbook
//! primal active-set method (dense Cholesky of `H_FF`, ratio test, drop the
//! most wrong-signed multiplier), warm-started from the previous working set.
//! After every outer step the current working set is polished (step 1); an
//! optimal polish ends the solve with `Solved` and the *exact* minimiser.
//!
//! **Feasibility decision.** The problem is declared infeasible (→ elastic
//! solution, `Saturated`) when `‖B u_k − b‖ > τ` and the residual stalls
//! (`r_k > ½ r_{k−1}` with an unchanged working set) or `max_outer` is
//! reached. For a feasible problem the multiplier iteration contracts the
//! residual by roughly `1/(1 + ρ σ_min(B_F W_F⁻¹ B_Fᵀ))` per step, i.e. by
//! orders of magnitude, so the stall test does not trigger. If polishing keeps
//! failing (degenerate working sets where `B_F` is rank deficient) but
//! `r_k ≤ τ` twice in a row with the same working set, `u_k` itself is returned
//! as `Solved` (it is the exact minimiser for the right-hand side `B u_k`).
//!
//! **Failures.** Invalid input → `Failed`, `u = 0`. A box QP exceeding
//! `max_iter` iterations → `Failed { reason: "cycling" }`; a non-positive
//! Cholesky pivot → `Failed { reason: "cholesky" }`. In both cases `u` is the
//! current (box-feasible) iterate. The caller may then fall back to
//! [`ClarabelQp`](crate::qp::clarabel_qp::ClarabelQp).
//!
//! `iterations` counts box-QP active-set iterations plus polish attempts.
//! All workspaces live in the struct and are sized on first use (or when the
//! dimensions change); the only per-solve allocation is the returned `DVector`.

#![allow(clippy::needless_range_loop)] // dense index-heavy linear algebra reads best with indices

use crate::qp::boxqp::{BoxEqQp, BoxEqQpSolver, QpSettings, QpSolution, QpStatus};
use nalgebra::{DVector, Dim};

/// Per-variable working-set state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarState {
    /// Not in the working set (`lo < u < hi` expected).
    Free,
    /// Held at its lower bound (also used for fixed variables `lo == hi`).
    AtLower,
    /// Held at its upper bound.
    AtUpper,
}

/// Result of a polish attempt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Polish {
    Optimal,
    NotOptimal,
}

/// The active-set back end; keeps workspaces and the last working set.
#[derive(Clone, Debug, Default)]
pub struct ActiveSetQp {
    m: usize,
    n: usize,
    /// Working set of the last successful solve (warm start).
    warm: Vec<VarState>,
    have_warm: bool,
    /// Current working set.
    state: Vec<VarState>,
    prev_state: Vec<VarState>,
    /// Current iterate / previous solution.
    u: Vec<f64>,
    /// Polished candidate.
    pu: Vec<f64>,
    /// Elastic solution and its working set.
    el_u: Vec<f64>,
    el_state: Vec<VarState>,
    /// Full Hessian `W + ρBᵀB` (m×m, row major) and linear term.
    h: Vec<f64>,
    g: Vec<f64>,
    /// Cholesky workspace (k×k, row major) and right-hand side / solution.
    l: Vec<f64>,
    rhs: Vec<f64>,
    free: Vec<usize>,
    /// Equality multipliers (augmented Lagrangian estimate) and residual.
    lam: Vec<f64>,
    res: Vec<f64>,
    /// Polish workspaces (n×n matrix, rhs/λ, pivots).
    pm: Vec<f64>,
    pl: Vec<f64>,
    pd: Vec<f64>,
    /// Equality multipliers of the last polished solution.
    plam: Vec<f64>,
}

impl ActiveSetQp {
    /// A new solver without warm-start information.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets the stored working set (the next solve starts cold).
    pub fn reset(&mut self) {
        self.have_warm = false;
        self.u.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Equality multipliers λ of the last `Solved` result obtained by polishing
    /// (`W u − c − Bᵀλ − μ_lo + μ_hi = 0`). Only meaningful after such a result.
    pub fn multipliers(&self) -> &[f64] {
        &self.plam
    }

    /// Size the workspaces for `m` variables and `n` rows; `false` when the two dense m × m
    /// matrices cannot be allocated (then nothing is resized).
    fn ensure_dims(&mut self, m: usize, n: usize) -> bool {
        if self.m == m && self.n == n && self.u.len() == m {
            return true;
        }
        let mut h: Vec<f64> = Vec::new();
        let mut l: Vec<f64> = Vec::new();
        let Some(mm) = m.checked_mul(m) else { return false };
        if h.try_reserve_exact(mm).is_err() || l.try_reserve_exact(mm).is_err() {
            return false;
        }
        h.resize(mm, 0.0);
        l.resize(mm, 0.0);
        self.m = m;
        self.n = n;
        self.have_warm = false;
        self.warm = vec![VarState::Free; m];
        self.state = vec![VarState::Free; m];
        self.prev_state = vec![VarState::Free; m];
        self.el_state = vec![VarState::Free; m];
        self.u = vec![0.0; m];
        self.pu = vec![0.0; m];
        self.el_u = vec![0.0; m];
        self.h = h;
        self.g = vec![0.0; m];
        self.l = l;
        self.rhs = vec![0.0; m];
        self.free = Vec::with_capacity(m);
        self.lam = vec![0.0; n];
        self.res = vec![0.0; n];
        self.pm = vec![0.0; n * n];
        self.pl = vec![0.0; n];
        self.pd = vec![0.0; n];
        self.plam = vec![0.0; n];
        true
    }

    /// Makes `state` consistent with the bounds (fixed → AtLower, no state at an
    /// infinite bound) and places `u` accordingly (free entries clipped).
    fn sanitize_state(&mut self, p: &BoxEqQp) {
        for i in 0..self.m {
            let (lo, hi) = (p.lo[i], p.hi[i]);
            let st = if lo == hi {
                VarState::AtLower
            } else {
                match self.state[i] {
                    VarState::AtLower if lo.is_finite() => VarState::AtLower,
                    VarState::AtUpper if hi.is_finite() => VarState::AtUpper,
                    _ => VarState::Free,
                }
            };
            self.state[i] = st;
            self.u[i] = match st {
                VarState::AtLower => lo,
                VarState::AtUpper => hi,
                VarState::Free => {
                    let v = if self.u[i].is_finite() { self.u[i] } else { 0.0 };
                    v.max(lo).min(hi)
                }
            };
        }
    }

    /// Step 1: exact reduced solve for the current `state`; result in `pu`/`plam`. The
    /// reduced system is n × n with n the number of coordinates, known at compile time for
    /// the common sizes ([`crate::math::with_dim`]).
    fn polish(&mut self, p: &BoxEqQp, s: &QpSettings, tau: f64) -> Polish {
        crate::math::with_dim!(self.n, d => self.polish_in(d, p, s, tau))
    }

    /// [`ActiveSetQp::polish`] with `n = nd.value()`.
    #[inline(always)]
    fn polish_in<D: Dim>(&mut self, nd: D, p: &BoxEqQp, s: &QpSettings, tau: f64) -> Polish {
        let (m, n) = (self.m, nd.value());
        let bm = &p.b_mat.as_slice()[..m * n]; // column major: B[(r,i)] = bm[i*n + r]
        let (state, pu) = (&self.state[..m], &mut self.pu[..m]);
        let (pm, pl, pd) = (&mut self.pm[..n * n], &mut self.pl[..n], &mut self.pd[..n]);
        let (w, c, lo, hi) = (&p.w[..m], &p.c[..m], &p.lo[..m], &p.hi[..m]);
        for i in 0..m {
            pu[i] = match state[i] {
                VarState::AtLower => lo[i],
                VarState::AtUpper => hi[i],
                VarState::Free => c[i] / w[i],
            };
        }
        // rhs = b − B pu,  M = Σ_F B_i B_iᵀ / w_i
        pl.copy_from_slice(&p.b[..n]);
        pm.iter_mut().for_each(|x| *x = 0.0);
        for i in 0..m {
            let col = &bm[i * n..(i + 1) * n];
            let ui = pu[i];
            for r in 0..n {
                pl[r] -= col[r] * ui;
            }
            if state[i] == VarState::Free {
                let iw = 1.0 / w[i];
                for r in 0..n {
                    let t = col[r] * iw;
                    for q in 0..=r {
                        pm[r * n + q] += t * col[q];
                    }
                }
            }
        }
        // Semidefinite LDLᵀ (lower part of pm, row major), pivots in pd.
        let dmax = (0..n).fold(0.0f64, |a, r| a.max(pm[r * n + r]));
        let drop = 1e-12 * dmax;
        for k in 0..n {
            let mut d = pm[k * n + k];
            for j in 0..k {
                d -= pm[k * n + j] * pm[k * n + j] * pd[j];
            }
            if d <= drop || !d.is_finite() {
                pd[k] = 0.0;
                for i in k + 1..n {
                    pm[i * n + k] = 0.0;
                }
                continue;
            }
            pd[k] = d;
            for i in k + 1..n {
                let mut v = pm[i * n + k];
                for j in 0..k {
                    v -= pm[i * n + j] * pm[k * n + j] * pd[j];
                }
                pm[i * n + k] = v / d;
            }
        }
        // Solve L D Lᵀ λ = rhs (zero pivots → λ_k = 0).
        for k in 0..n {
            let mut v = pl[k];
            for j in 0..k {
                v -= pm[k * n + j] * pl[j];
            }
            pl[k] = v;
        }
        for k in 0..n {
            pl[k] = if pd[k] > 0.0 { pl[k] / pd[k] } else { 0.0 };
        }
        for k in (0..n).rev() {
            let mut v = pl[k];
            for j in k + 1..n {
                v -= pm[j * n + k] * pl[j];
            }
            pl[k] = v;
        }
        // u_F = W_F⁻¹ (c_F + B_Fᵀ λ), clip tiny bound violations.
        for i in 0..m {
            if state[i] == VarState::Free {
                let col = &bm[i * n..(i + 1) * n];
                let mut t = 0.0;
                for r in 0..n {
                    t += col[r] * pl[r];
                }
                let v = pu[i] + t / w[i];
                if !v.is_finite() {
                    return Polish::NotOptimal;
                }
                let (lo, hi) = (lo[i], hi[i]);
                if v < lo - s.opt_tol * (1.0 + lo.abs()) || v > hi + s.opt_tol * (1.0 + hi.abs()) {
                    return Polish::NotOptimal;
                }
                pu[i] = v.max(lo).min(hi);
            }
        }
        if p.residual(pu) > tau {
            return Polish::NotOptimal;
        }
        // Bound multipliers μ = W u − c − Bᵀλ.
        let mut scale = 1.0 + c.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        for i in 0..m {
            scale = scale.max(1.0 + (w[i] * pu[i]).abs());
        }
        let dtol = s.opt_tol * scale;
        for i in 0..m {
            let st = state[i];
            if st == VarState::Free || lo[i] == hi[i] {
                continue;
            }
            let col = &bm[i * n..(i + 1) * n];
            let mut mu = w[i] * pu[i] - c[i];
            for r in 0..n {
                mu -= col[r] * pl[r];
            }
            let bad = match st {
                VarState::AtLower => mu < -dtol,
                VarState::AtUpper => mu > dtol,
                VarState::Free => false,
            };
            if bad {
                return Polish::NotOptimal;
            }
        }
        self.plam.copy_from_slice(pl);
        Polish::Optimal
    }

    /// Step 2 inner solver: primal active set for
    /// `min ½uᵀHu − gᵀu, lo ≤ u ≤ hi` from the box-feasible `(u, state)`.
    /// Returns the number of iterations, or a failure reason.
    fn box_qp(&mut self, p: &BoxEqQp, max_iter: usize) -> Result<usize, &'static str> {
        let m = self.m;
        let gmax = self.g.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let dtol = 1e-11 * (1.0 + gmax);
        let mut need_solve = true;
        let mut iters = 0;
        loop {
            if iters >= max_iter {
                return Err("cycling");
            }
            iters += 1;
            if need_solve {
                self.free.clear();
                for i in 0..m {
                    if self.state[i] == VarState::Free {
                        self.free.push(i);
                    }
                }
                let k = self.free.len();
                if k > 0 {
                    // H_FF and rhs_F = g_F − H_FX u_X.
                    for a in 0..k {
                        let i = self.free[a];
                        let hrow = &self.h[i * m..(i + 1) * m];
                        for b in 0..=a {
                            self.l[a * k + b] = hrow[self.free[b]];
                        }
                        let mut r = self.g[i];
                        for j in 0..m {
                            if self.state[j] != VarState::Free {
                                r -= hrow[j] * self.u[j];
                            }
                        }
                        self.rhs[a] = r;
                    }
                    if !chol_in_place(&mut self.l, k) {
                        return Err("cholesky");
                    }
                    chol_solve(&self.l, k, &mut self.rhs[..k]);
                    // Ratio test along p = u* − u.
                    let mut alpha = 1.0f64;
                    let mut block: Option<(usize, VarState)> = None;
                    for a in 0..k {
                        let i = self.free[a];
                        let d = self.rhs[a] - self.u[i];
                        if d < 0.0 && p.lo[i].is_finite() {
                            let t = ((p.lo[i] - self.u[i]) / d).max(0.0);
                            if t < alpha {
                                alpha = t;
                                block = Some((i, VarState::AtLower));
                            }
                        } else if d > 0.0 && p.hi[i].is_finite() {
                            let t = ((p.hi[i] - self.u[i]) / d).max(0.0);
                            if t < alpha {
                                alpha = t;
                                block = Some((i, VarState::AtUpper));
                            }
                        }
                    }
                    if let Some((j, st)) = block {
                        for a in 0..k {
                            let i = self.free[a];
                            let v = self.u[i] + alpha * (self.rhs[a] - self.u[i]);
                            self.u[i] = v.max(p.lo[i]).min(p.hi[i]);
                        }
                        self.state[j] = st;
                        self.u[j] = if st == VarState::AtLower { p.lo[j] } else { p.hi[j] };
                        continue; // need_solve stays true
                    }
                    for a in 0..k {
                        let i = self.free[a];
                        self.u[i] = self.rhs[a];
                    }
                }
            }
            // At the minimiser on the working set: check multipliers.
            let mut worst = 0.0;
            let mut wi = usize::MAX;
            for i in 0..m {
                let st = self.state[i];
                if st == VarState::Free || p.lo[i] == p.hi[i] {
                    continue;
                }
                let hrow = &self.h[i * m..(i + 1) * m];
                let mut gr = -self.g[i];
                for j in 0..m {
                    gr += hrow[j] * self.u[j];
                }
                // Lower: need gr ≥ 0; upper: need gr ≤ 0.
                let v = if st == VarState::AtLower { -gr } else { gr };
                if v > dtol && v > worst {
                    worst = v;
                    wi = i;
                }
            }
            if wi == usize::MAX {
                return Ok(iters);
            }
            self.state[wi] = VarState::Free;
            need_solve = true;
        }
    }

    /// Write the solution held in workspace `src` into `out` (no allocation when `out.u`
    /// already has `m` entries).
    fn finish_into(&mut self, p: &BoxEqQp, src: Src, status: QpStatus, iters: usize, out: &mut QpSolution) {
        self.have_warm = matches!(status, QpStatus::Solved | QpStatus::Saturated);
        let u = match src {
            Src::Pu => &self.pu,
            Src::U => &self.u,
            Src::ElU => &self.el_u,
        };
        if out.u.len() != u.len() {
            out.u = DVector::zeros(u.len());
        }
        out.u.copy_from_slice(u);
        out.residual = p.residual(u);
        out.objective = p.objective(u);
        out.status = status;
        out.iterations = iters;
    }
}

/// Which workspace vector holds the answer.
#[derive(Clone, Copy)]
enum Src {
    Pu,
    U,
    ElU,
}

/// In-place Cholesky `A = L Lᵀ` of the k×k row-major matrix (lower triangle read/written).
fn chol_in_place(a: &mut [f64], k: usize) -> bool {
    for j in 0..k {
        let mut d = a[j * k + j];
        for q in 0..j {
            d -= a[j * k + q] * a[j * k + q];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j * k + j] = d;
        for i in j + 1..k {
            let mut v = a[i * k + j];
            for q in 0..j {
                v -= a[i * k + q] * a[j * k + q];
            }
            a[i * k + j] = v / d;
        }
    }
    true
}

/// Solves `L Lᵀ x = x` in place with the factor from [`chol_in_place`].
fn chol_solve(l: &[f64], k: usize, x: &mut [f64]) {
    for i in 0..k {
        let mut v = x[i];
        for q in 0..i {
            v -= l[i * k + q] * x[q];
        }
        x[i] = v / l[i * k + i];
    }
    for i in (0..k).rev() {
        let mut v = x[i];
        for q in i + 1..k {
            v -= l[q * k + i] * x[q];
        }
        x[i] = v / l[i * k + i];
    }
}

impl BoxEqQpSolver for ActiveSetQp {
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
        let (m, n) = (p.m(), p.n());
        if !self.ensure_dims(m, n) {
            *out = QpSolution::failed(p, DVector::zeros(m), "out of memory for the dense m × m matrices", 0);
            return;
        }
        let tau = s.feas_threshold(p);
        let rho = s.penalty_for(p);
        let mut iters = 0usize;

        // Fast path: previous working set.
        if self.have_warm {
            self.state.copy_from_slice(&self.warm);
            self.sanitize_state(p);
            iters += 1;
            if self.polish(p, s, tau) == Polish::Optimal {
                self.warm.copy_from_slice(&self.state);
                self.u.copy_from_slice(&self.pu);
                return self.finish_into(p, Src::Pu, QpStatus::Solved, iters, out);
            }
        } else {
            self.state.iter_mut().for_each(|x| *x = VarState::Free);
        }
        self.sanitize_state(p);

        // H = W + ρ BᵀB.
        let bm = p.b_mat.as_slice();
        for i in 0..m {
            let ci = &bm[i * n..(i + 1) * n];
            for j in 0..=i {
                let cj = &bm[j * n..(j + 1) * n];
                let mut v = 0.0;
                for r in 0..n {
                    v += ci[r] * cj[r];
                }
                v *= rho;
                self.h[i * m + j] = v;
                self.h[j * m + i] = v;
            }
            self.h[i * m + i] += p.w[i];
        }
        self.lam.iter_mut().for_each(|x| *x = 0.0);

        let mut prev_r = f64::INFINITY;
        let mut prev_small = false;
        let mut last_r = f64::INFINITY;
        for k in 0..s.max_outer.max(1) {
            // g = c + Bᵀ(λ + ρ b)
            for i in 0..m {
                let ci = &bm[i * n..(i + 1) * n];
                let mut v = p.c[i];
                for r in 0..n {
                    v += ci[r] * (self.lam[r] + rho * p.b[r]);
                }
                self.g[i] = v;
            }
            self.prev_state.copy_from_slice(&self.state);
            match self.box_qp(p, s.max_iter) {
                Ok(it) => iters += it,
                Err(reason) => {
                    let u = DVector::from_column_slice(&self.u);
                    self.have_warm = false;
                    *out = QpSolution::failed(p, u, reason, iters + s.max_iter);
                    return;
                }
            }
            // residual r = B u − b
            for r in 0..n {
                self.res[r] = -p.b[r];
            }
            for i in 0..m {
                let ci = &bm[i * n..(i + 1) * n];
                for r in 0..n {
                    self.res[r] += ci[r] * self.u[i];
                }
            }
            let rn = self.res.iter().map(|x| x * x).sum::<f64>().sqrt();
            last_r = rn;
            if k == 0 {
                self.el_u.copy_from_slice(&self.u);
                self.el_state.copy_from_slice(&self.state);
            }
            iters += 1;
            if self.polish(p, s, tau) == Polish::Optimal {
                self.warm.copy_from_slice(&self.state);
                self.u.copy_from_slice(&self.pu);
                return self.finish_into(p, Src::Pu, QpStatus::Solved, iters, out);
            }
            let same = self.state == self.prev_state;
            if rn <= tau {
                if prev_small && same {
                    // Degenerate working set: accept the multiplier iterate.
                    self.warm.copy_from_slice(&self.state);
                    return self.finish_into(p, Src::U, QpStatus::Solved, iters, out);
                }
                prev_small = true;
            } else {
                prev_small = false;
                if k >= 1 && same && rn > 0.5 * prev_r {
                    break; // stalled: infeasible
                }
            }
            prev_r = rn;
            for r in 0..n {
                self.lam[r] -= rho * self.res[r];
            }
        }
        if last_r <= tau {
            self.warm.copy_from_slice(&self.state);
            return self.finish_into(p, Src::U, QpStatus::Solved, iters, out);
        }
        // Infeasible: elastic solution.
        self.warm.copy_from_slice(&self.el_state);
        self.u.copy_from_slice(&self.el_u);
        self.finish_into(p, Src::ElU, QpStatus::Saturated, iters, out)
    }
}
