//! Reference back end built on the interior-point solver
//! [Clarabel](https://crates.io/crates/clarabel) 0.11.
//!
//! Clarabel solves `min ½ xᵀPx + qᵀx  s.t.  A x + s = h,  s ∈ K`.
//!
//! **Hard problem** (`x = u`): `P = W`, `q = −c` and the rows of `A` are
//!
//! ```text
//!   B u + s = b            s ∈ {0}ⁿ          (equalities)
//!   e_iᵀ u + s = lo_i      s ∈ {0}           (variables with lo_i == hi_i)
//!   e_iᵀ u + s = hi_i      s ≥ 0             (finite upper bounds)
//!  −e_iᵀ u + s = −lo_i     s ≥ 0             (finite lower bounds)
//! ```
//!
//! Infinite bounds produce no row (this *compact* layout is built afresh for every solve).
//!
//! **Cached solvers.** When every bound is finite and no variable is fixed (`lo < hi`, as in
//! every inner problem of the resolvers) the rows are instead, for every variable `i`,
//! `e_iᵀ u + s = hi_i` and `−e_iᵀ u + s = −lo_i` (the *full* layout: `[equalities n][upper
//! m][lower m]`, `B` stored densely with its zeros), so the sparsity pattern depends only on
//! `(n, m)`. One clarabel solver per pattern (hard and elastic) is set up once per back end
//! and later solves only overwrite its data in place (`update_P`, `update_q`, `update_A`,
//! `update_b`), which skips the set-up and the symbolic factorisation. **Elastic problem** (`x = (u, σ)`, σ ∈ ℝⁿ):
//! `P = diag(W, ρ I)`, `q = (−c, 0)` and the equality rows become
//! `B u + σ = b`, so the objective is `½uᵀWu − cᵀu + ½ρ‖b − Bu‖²`; this problem
//! is feasible whenever the box is non-empty.
//!
//! Strategy: solve the hard problem; accept it (`Solved`) if Clarabel reports
//! `Solved`/`AlmostSolved` **and** `‖B u − b‖₂ ≤ τ` (see
//! [`QpSettings::feas_threshold`]). Otherwise (e.g. `PrimalInfeasible`, or any
//! other non-solved status) solve the elastic problem and return `Saturated`.
//! If the elastic solve is not `Solved`/`AlmostSolved` the result is
//! `Failed { reason }` with `u` = Clarabel's last elastic iterate (clipped to
//! the box), or zeros if Clarabel could not even be set up.
//!
//! **Polishing** (on by default, [`ClarabelQp::polish`]). The elastic
//! objective is dominated by `½ρ‖Bu − b‖²`, so Clarabel's relative gap
//! tolerance leaves `u` accurate only to ~1e-5..1e-3 there. Each accepted
//! interior-point answer is therefore polished as OSQP does: the active set is
//! read from Clarabel's slack/dual pairs (`z_j > s_j`), the KKT system on that
//! set is solved exactly with nalgebra (independently of
//! [`ActiveSetQp`](crate::qp::active_set::ActiveSetQp)); violated bounds /
//! wrong-signed multipliers update the set (primal-dual active-set rounds, at
//! most `2m + 2`), and the result is used only once it is box feasible, has
//! correctly signed bound multipliers and (hard problem) `‖Bu − b‖ ≤ τ`.
//!
//! Otherwise `u` is Clarabel's iterate clipped to `[lo, hi]` (interior-point
//! iterates can sit ~1e-10 outside); `residual`/`objective` are evaluated at
//! the returned `u`.

#![allow(clippy::needless_range_loop)] // index-based assembly mirrors the row layout

use crate::qp::boxqp::{BoxEqQp, BoxEqQpSolver, QpSettings, QpSolution, QpStatus};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use nalgebra::{DMatrix, DVector};

/// Clarabel-based back end: its tolerances and the cached solvers of the full layout (see
/// the module docs).
pub struct ClarabelQp {
    /// Clarabel `tol_gap_abs` and `tol_gap_rel`. Default `1e-10`.
    pub tol_gap: f64,
    /// Clarabel `tol_feas`. Default `1e-10`.
    pub tol_feas: f64,
    /// Polish the interior-point answer by an exact KKT solve on the active set
    /// identified from Clarabel's slacks/duals (see the module docs). Default `true`.
    pub polish: bool,
    /// Reuse one solver per sparsity pattern, updating its data in place. Default `true`.
    pub reuse: bool,
    hard: Option<Cached>,
    elastic: Option<Cached>,
}

/// A set-up clarabel solver of the full layout for `(n, m)` and the buffers its data are
/// assembled in.
struct Cached {
    n: usize,
    m: usize,
    max_iter: u32,
    solver: DefaultSolver<f64>,
    data: FullData,
}

/// The data of the full layout: `diag(P)`, `q`, the nonzeros of `A` (column by column) and
/// the right-hand side `h`.
#[derive(Default)]
struct FullData {
    pdiag: Vec<f64>,
    q: Vec<f64>,
    anz: Vec<f64>,
    h: Vec<f64>,
}

impl Default for ClarabelQp {
    fn default() -> Self {
        ClarabelQp { tol_gap: 1e-10, tol_feas: 1e-10, polish: true, reuse: true, hard: None, elastic: None }
    }
}

impl Clone for ClarabelQp {
    /// The settings; the clone sets up its own solvers.
    fn clone(&self) -> Self {
        ClarabelQp { hard: None, elastic: None, ..*self }
    }
}

impl std::fmt::Debug for ClarabelQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelQp")
            .field("tol_gap", &self.tol_gap)
            .field("tol_feas", &self.tol_feas)
            .field("polish", &self.polish)
            .field("reuse", &self.reuse)
            .finish_non_exhaustive()
    }
}

/// Outcome of one Clarabel run.
struct Run {
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    status: SolverStatus,
    iterations: usize,
    /// Rows in the full layout (every variable has an upper and a lower row).
    full: bool,
}

/// Which bound of each variable Clarabel considers active (`z_j > s_j` on its row).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Act {
    Free,
    Lower,
    Upper,
}

impl ClarabelQp {
    /// Creates the back end with default (tight, `1e-10`) tolerances.
    pub fn new() -> Self {
        Self::default()
    }

    /// The clarabel settings: verbosity off, the iteration cap, the tolerances; no presolve
    /// and no dropped zeros (both forbid data updates). Iterative refinement of the KKT
    /// solves stays on: without it the interior-point iterations stall short of the 1e-10
    /// tolerances on some resolver problems (`InsufficientProgress`, tests/suite/qp_resolver.rs).
    fn settings(&self, s: &QpSettings) -> Result<DefaultSettings<f64>, String> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(s.max_iter.min(u32::MAX as usize) as u32)
            .tol_gap_abs(self.tol_gap)
            .tol_gap_rel(self.tol_gap)
            .tol_feas(self.tol_feas)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .build()
            .map_err(|e| format!("clarabel settings: {e:?}"))
    }

    /// Whether `p` fits the full layout: every bound finite, no fixed variable.
    fn fits_full(p: &BoxEqQp) -> bool {
        (0..p.m()).all(|i| p.lo[i].is_finite() && p.hi[i].is_finite() && p.lo[i] < p.hi[i])
    }

    /// Assemble the data of the full layout for `p` into `c` (`rho` as in [`Self::run`]).
    fn fill_full(c: &mut FullData, p: &BoxEqQp, rho: Option<f64>) {
        let (n, m) = (p.n(), p.m());
        c.pdiag.clear();
        c.pdiag.extend_from_slice(p.w);
        c.q.clear();
        c.q.extend(p.c.iter().map(|x| -x));
        if let Some(r) = rho {
            c.pdiag.extend(std::iter::repeat_n(r, n));
            c.q.extend(std::iter::repeat_n(0.0, n));
        }
        c.anz.clear();
        for i in 0..m {
            for r in 0..n {
                c.anz.push(p.b_mat[(r, i)]);
            }
            c.anz.push(1.0);
            c.anz.push(-1.0);
        }
        if rho.is_some() {
            c.anz.extend(std::iter::repeat_n(1.0, n));
        }
        c.h.clear();
        c.h.extend_from_slice(p.b);
        c.h.extend_from_slice(p.hi);
        c.h.extend(p.lo.iter().map(|x| -x));
    }

    /// Set up a solver of the full layout for `p`.
    fn setup_full(&self, p: &BoxEqQp, s: &QpSettings, rho: Option<f64>) -> Result<Cached, String> {
        let (n, m) = (p.n(), p.m());
        let nx = if rho.is_some() { m + n } else { m };
        let mut colptr = Vec::with_capacity(nx + 1);
        let mut rowval = Vec::new();
        colptr.push(0);
        for i in 0..m {
            rowval.extend(0..n);
            rowval.push(n + i);
            rowval.push(n + m + i);
            colptr.push(rowval.len());
        }
        if rho.is_some() {
            for r in 0..n {
                rowval.push(r);
                colptr.push(rowval.len());
            }
        }
        let mut data = FullData::default();
        Self::fill_full(&mut data, p, rho);
        let a = CscMatrix::new(n + 2 * m, nx, colptr, rowval, data.anz.clone());
        let pm = CscMatrix::new(nx, nx, (0..=nx).collect(), (0..nx).collect(), data.pdiag.clone());
        let mut cones: Vec<SupportedConeT<f64>> = Vec::with_capacity(2);
        if n > 0 {
            cones.push(ZeroConeT(n));
        }
        cones.push(NonnegativeConeT(2 * m));
        let solver = DefaultSolver::new(&pm, &data.q, &a, &data.h, &cones, self.settings(s)?)
            .map_err(|e| format!("clarabel setup: {e:?}"))?;
        Ok(Cached { n, m, max_iter: s.max_iter.min(u32::MAX as usize) as u32, solver, data })
    }

    /// Solve `p` with the cached solver of the full layout (set up on first use, or when the
    /// dimensions or the iteration cap change).
    fn run_full(&mut self, p: &BoxEqQp, s: &QpSettings, rho: Option<f64>) -> Result<Run, String> {
        let max_iter = s.max_iter.min(u32::MAX as usize) as u32;
        let slot = if rho.is_some() { &self.elastic } else { &self.hard };
        let fresh = !matches!(slot, Some(c) if c.n == p.n() && c.m == p.m() && c.max_iter == max_iter);
        let cached = if fresh {
            let c = self.setup_full(p, s, rho)?;
            let slot = if rho.is_some() { &mut self.elastic } else { &mut self.hard };
            slot.insert(c)
        } else {
            let slot = if rho.is_some() { &mut self.elastic } else { &mut self.hard };
            let c = slot.as_mut().expect("checked above");
            Self::fill_full(&mut c.data, p, rho);
            let update = |c: &mut Cached| -> Result<(), clarabel::solver::DataUpdateError> {
                c.solver.update_P(&c.data.pdiag)?;
                c.solver.update_q(&c.data.q)?;
                c.solver.update_A(&c.data.anz)?;
                c.solver.update_b(&c.data.h)
            };
            update(c).map_err(|e| format!("clarabel data update: {e}"))?;
            c
        };
        cached.solver.solve();
        let sol = &cached.solver.solution;
        Ok(Run {
            x: sol.x.clone(),
            s: sol.s.clone(),
            z: sol.z.clone(),
            status: sol.status,
            iterations: sol.iterations as usize,
            full: true,
        })
    }

    /// Builds and solves the hard (`rho = None`) or elastic (`rho = Some(ρ)`) problem: with
    /// the cached solver when `p` fits the full layout (and [`ClarabelQp::reuse`]), else
    /// with a solver of the compact layout set up for this problem alone.
    fn run(&mut self, p: &BoxEqQp, s: &QpSettings, rho: Option<f64>) -> Result<Run, String> {
        if self.reuse && Self::fits_full(p) {
            return self.run_full(p, s, rho);
        }
        self.run_compact(p, s, rho)
    }

    /// The compact layout (see the module docs), set up afresh.
    fn run_compact(&self, p: &BoxEqQp, s: &QpSettings, rho: Option<f64>) -> Result<Run, String> {
        let m = p.m();
        let n = p.n();
        let nx = if rho.is_some() { m + n } else { m };

        // Row layout: [equalities n][fixed nf][upper nu][lower nl].
        let fixed: Vec<bool> = (0..m).map(|i| p.lo[i] == p.hi[i]).collect();
        let nf = fixed.iter().filter(|&&f| f).count();
        let nu = (0..m).filter(|&i| !fixed[i] && p.hi[i].is_finite()).count();
        let nl = (0..m).filter(|&i| !fixed[i] && p.lo[i].is_finite()).count();
        let nrows = n + nf + nu + nl;

        let mut h = vec![0.0; nrows];
        h[..n].copy_from_slice(p.b);
        let (mut fr, mut ur, mut lr) = (n, n + nf, n + nf + nu);
        let mut colptr = Vec::with_capacity(nx + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for i in 0..m {
            for r in 0..n {
                let v = p.b_mat[(r, i)];
                if v != 0.0 {
                    rowval.push(r);
                    nzval.push(v);
                }
            }
            if fixed[i] {
                rowval.push(fr);
                nzval.push(1.0);
                h[fr] = p.lo[i];
                fr += 1;
            } else {
                if p.hi[i].is_finite() {
                    rowval.push(ur);
                    nzval.push(1.0);
                    h[ur] = p.hi[i];
                    ur += 1;
                }
                if p.lo[i].is_finite() {
                    rowval.push(lr);
                    nzval.push(-1.0);
                    h[lr] = -p.lo[i];
                    lr += 1;
                }
            }
            colptr.push(rowval.len());
        }
        if rho.is_some() {
            for r in 0..n {
                rowval.push(r);
                nzval.push(1.0);
                colptr.push(rowval.len());
            }
        }
        let a = CscMatrix::new(nrows, nx, colptr, rowval, nzval);

        // P: diagonal (hence upper triangular).
        let mut pdiag: Vec<f64> = p.w.to_vec();
        if let Some(r) = rho {
            pdiag.extend(std::iter::repeat_n(r, n));
        }
        let pm = CscMatrix::new(nx, nx, (0..=nx).collect(), (0..nx).collect(), pdiag);
        let mut q: Vec<f64> = p.c.iter().map(|x| -x).collect();
        q.resize(nx, 0.0);

        let mut cones: Vec<SupportedConeT<f64>> = Vec::with_capacity(2);
        if n + nf > 0 {
            cones.push(ZeroConeT(n + nf));
        }
        if nu + nl > 0 {
            cones.push(NonnegativeConeT(nu + nl));
        }

        let settings = self.settings(s)?;
        let mut solver =
            DefaultSolver::new(&pm, &q, &a, &h, &cones, settings).map_err(|e| format!("clarabel setup: {e:?}"))?;
        solver.solve();
        let sol = &solver.solution;
        Ok(Run {
            x: sol.x.clone(),
            s: sol.s.clone(),
            z: sol.z.clone(),
            status: sol.status,
            iterations: sol.iterations as usize,
            full: false,
        })
    }

    /// Active set from Clarabel's slacks/duals: a finite bound row `j` is active
    /// when `z_j > s_j` (strict complementarity picks the larger of the pair);
    /// fixed variables count as `Lower`. Row layout as in [`Self::run`].
    fn active_set(p: &BoxEqQp, run: &Run) -> Vec<Act> {
        let (m, n) = (p.m(), p.n());
        let on = |j: usize| run.z.get(j).copied().unwrap_or(0.0) > run.s.get(j).copied().unwrap_or(1.0);
        if run.full {
            return (0..m)
                .map(|i| {
                    if on(n + m + i) {
                        Act::Lower
                    } else if on(n + i) {
                        Act::Upper
                    } else {
                        Act::Free
                    }
                })
                .collect();
        }
        let fixed: Vec<bool> = (0..m).map(|i| p.lo[i] == p.hi[i]).collect();
        let nf = fixed.iter().filter(|&&f| f).count();
        let nu = (0..m).filter(|&i| !fixed[i] && p.hi[i].is_finite()).count();
        let (mut ur, mut lr) = (n + nf, n + nf + nu);
        let mut act = vec![Act::Free; m];
        for i in 0..m {
            if fixed[i] {
                act[i] = Act::Lower;
                continue;
            }
            if p.hi[i].is_finite() {
                if on(ur) {
                    act[i] = Act::Upper;
                }
                ur += 1;
            }
            if p.lo[i].is_finite() {
                if on(lr) {
                    act[i] = Act::Lower;
                }
                lr += 1;
            }
        }
        act
    }

    /// Exact re-solve on Clarabel's active set (nalgebra dense linear algebra),
    /// accepted only if it is box feasible and sign-correct (tolerance
    /// `opt_tol`), and for the hard problem equality feasible (`≤ τ`).
    ///
    /// Hard (`rho = None`): solve `[W_F −B_Fᵀ; B_F 0] (u_F, λ) = (c_F, b − B_X u_X)`
    /// by SVD (rank-deficient `B` allowed), `μ = W u − c − Bᵀλ`.
    /// Elastic: solve `(W_F + ρB_FᵀB_F) u_F = c_F + ρB_Fᵀ(b − B_X u_X)` by
    /// Cholesky, `μ = W u − c + ρBᵀ(Bu − b)`. Bound multipliers must satisfy
    /// `μ ≥ 0` at lower and `μ ≤ 0` at upper bounds.
    ///
    /// Returns `Ok(u)` when accepted, `Err(true)` when `act` was corrected
    /// (violated bounds added, wrong-signed multipliers freed — a primal-dual
    /// active-set update) and another round may help, `Err(false)` otherwise.
    fn polish_round(p: &BoxEqQp, s: &QpSettings, act: &mut [Act], rho: Option<f64>) -> Result<DVector<f64>, bool> {
        let (m, n) = (p.m(), p.n());
        let bm = p.b_mat;
        let free: Vec<usize> = (0..m).filter(|&i| act[i] == Act::Free).collect();
        let k = free.len();
        let mut u = DVector::from_fn(m, |i, _| match act[i] {
            Act::Lower => p.lo[i],
            Act::Upper => p.hi[i],
            Act::Free => 0.0,
        });
        // r0 = b − B_X u_X
        let r0 = DVector::from_fn(n, |r, _| p.b[r] - (0..m).map(|i| bm[(r, i)] * u[i]).sum::<f64>());
        let lam = match rho {
            None => {
                // Free variables: min ½u_FᵀW_F u_F − c_Fᵀu_F s.t. B_F u_F = r0. With
                // y = W_F^{1/2} u_F, A = B_F W_F^{-1/2}, y0 = W_F^{-1/2} c_F the minimiser is
                // y = y0 + A⁺(r0 − A y0) and λ = (AAᵀ)⁺(r0 − A y0), both from one SVD of A
                // (conditioned like B itself, unlike the full KKT matrix when B ≫ W).
                let sw: Vec<f64> = free.iter().map(|&i| p.w[i].sqrt()).collect();
                let mut lam = DVector::zeros(n);
                if k > 0 {
                    let a = DMatrix::from_fn(n, k, |r, c| bm[(r, free[c])] / sw[c]);
                    let y0 = DVector::from_fn(k, |c, _| p.c[free[c]] / sw[c]);
                    let rhs = &r0 - &a * &y0;
                    let svd = a.svd(true, true);
                    let smax = svd.singular_values.iter().fold(0.0f64, |x, &y| x.max(y));
                    let cut = 1e-13 * smax;
                    let dy = svd.solve(&rhs, cut).map_err(|_| false)?;
                    for (c, &i) in free.iter().enumerate() {
                        u[i] = (y0[c] + dy[c]) / sw[c];
                    }
                    let uu = svd.u.as_ref().ok_or(false)?;
                    for (j, &sigma) in svd.singular_values.iter().enumerate() {
                        if sigma > cut {
                            let col = uu.column(j);
                            lam += col * (col.dot(&rhs) / (sigma * sigma));
                        }
                    }
                }
                Some(lam)
            }
            Some(rho) => {
                if k > 0 {
                    let h = DMatrix::from_fn(k, k, |a, c| {
                        let (i, j) = (free[a], free[c]);
                        let v = rho * (0..n).map(|r| bm[(r, i)] * bm[(r, j)]).sum::<f64>();
                        if a == c {
                            v + p.w[i]
                        } else {
                            v
                        }
                    });
                    let rhs = DVector::from_fn(k, |a, _| {
                        let i = free[a];
                        p.c[i] + rho * (0..n).map(|r| bm[(r, i)] * r0[r]).sum::<f64>()
                    });
                    let sol = h.cholesky().ok_or(false)?.solve(&rhs);
                    for (a, &i) in free.iter().enumerate() {
                        u[i] = sol[a];
                    }
                }
                None
            }
        };
        let mut changed = false;
        for &i in &free {
            let (lo, hi) = (p.lo[i], p.hi[i]);
            if !u[i].is_finite() {
                return Err(false);
            }
            if u[i] < lo - s.opt_tol * (1.0 + lo.abs()) {
                act[i] = Act::Lower;
                changed = true;
            } else if u[i] > hi + s.opt_tol * (1.0 + hi.abs()) {
                act[i] = Act::Upper;
                changed = true;
            }
            u[i] = u[i].max(lo).min(hi);
        }
        let res = bm * &u - DVector::from_column_slice(p.b);
        if rho.is_none() && res.norm() > s.feas_threshold(p) && !changed {
            return Err(false);
        }
        let mut mu = DVector::from_fn(m, |i, _| p.w[i] * u[i] - p.c[i]);
        match (&lam, rho) {
            (Some(l), _) => mu -= bm.transpose() * l,
            (None, Some(rho)) => mu += bm.transpose() * &res * rho,
            _ => {}
        }
        // Tolerance: opt_tol relative to ‖c‖∞ + ‖Wu‖∞, plus (elastic) the rounding
        // level of ρBᵀ(Bu − b): 1e-12 · ρ ‖B‖_F (‖B‖_F ‖u‖ + ‖b‖).
        let mut scale = 1.0 + p.c.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        for i in 0..m {
            scale = scale.max(1.0 + (p.w[i] * u[i]).abs());
        }
        let mut tol = s.opt_tol * scale;
        if let Some(rho) = rho {
            let bf = bm.norm();
            let bn = p.b.iter().map(|x| x * x).sum::<f64>().sqrt();
            tol += 1e-12 * rho * bf * (bf * u.norm() + bn);
        }
        for i in 0..m {
            if p.lo[i] == p.hi[i] {
                continue;
            }
            let bad = match act[i] {
                Act::Lower => mu[i] < -tol,
                Act::Upper => mu[i] > tol,
                Act::Free => false,
            };
            if bad {
                act[i] = Act::Free;
                changed = true;
            }
        }
        if changed {
            Err(true)
        } else {
            Ok(u)
        }
    }

    /// Clipped Clarabel iterate, replaced by the polished one when that is accepted.
    fn extract(&self, p: &BoxEqQp, s: &QpSettings, run: &Run, rho: Option<f64>) -> DVector<f64> {
        if self.polish {
            // First guess: Clarabel's complementarity pairs; second: the bounds the iterate
            // sits on (a degenerate bound with a zero multiplier can fool the first).
            for guess in [Self::active_set(p, run), Self::proximity_set(p, &run.x)] {
                let mut act = guess;
                for _ in 0..2 * p.m() + 2 {
                    match Self::polish_round(p, s, &mut act, rho) {
                        Ok(u) => return u,
                        Err(true) => continue,
                        Err(false) => break,
                    }
                }
            }
        }
        Self::clip(p, &run.x)
    }

    /// Variables within `PROXIMITY · (1 + |bound|)` of a bound, taken as active there.
    fn proximity_set(p: &BoxEqQp, x: &[f64]) -> Vec<Act> {
        const PROXIMITY: f64 = 1e-7;
        (0..p.m())
            .map(|i| {
                let u = x.get(i).copied().unwrap_or(0.0);
                if p.lo[i] == p.hi[i] || (p.lo[i].is_finite() && u - p.lo[i] <= PROXIMITY * (1.0 + p.lo[i].abs())) {
                    Act::Lower
                } else if p.hi[i].is_finite() && p.hi[i] - u <= PROXIMITY * (1.0 + p.hi[i].abs()) {
                    Act::Upper
                } else {
                    Act::Free
                }
            })
            .collect()
    }

    /// Takes the first `m` entries of `x`, clipped to the box (NaN → 0).
    fn clip(p: &BoxEqQp, x: &[f64]) -> DVector<f64> {
        DVector::from_fn(p.m(), |i, _| {
            let v = x.get(i).copied().unwrap_or(0.0);
            let v = if v.is_finite() { v } else { 0.0 };
            v.max(p.lo[i]).min(p.hi[i])
        })
    }
}

fn is_ok(st: SolverStatus) -> bool {
    matches!(st, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

impl BoxEqQpSolver for ClarabelQp {
    fn solve(&mut self, p: &BoxEqQp, s: &QpSettings) -> QpSolution {
        if let Err(e) = p.validate() {
            return QpSolution::failed(p, DVector::zeros(p.m()), e, 0);
        }
        let tau = s.feas_threshold(p);
        let mut iters = 0;
        match self.run(p, s, None) {
            Ok(run) => {
                iters += run.iterations;
                if is_ok(run.status) {
                    let u = self.extract(p, s, &run, None);
                    let res = p.residual(u.as_slice());
                    if res <= tau {
                        return QpSolution {
                            objective: p.objective(u.as_slice()),
                            u,
                            status: QpStatus::Solved,
                            residual: res,
                            iterations: iters,
                        };
                    }
                }
            }
            Err(e) => return QpSolution::failed(p, DVector::zeros(p.m()), e, 0),
        }
        let rho = s.penalty_for(p);
        match self.run(p, s, Some(rho)) {
            Ok(run) => {
                iters += run.iterations;
                if is_ok(run.status) {
                    let u = self.extract(p, s, &run, Some(rho));
                    QpSolution {
                        residual: p.residual(u.as_slice()),
                        objective: p.objective(u.as_slice()),
                        u,
                        status: QpStatus::Saturated,
                        iterations: iters,
                    }
                } else {
                    let u = Self::clip(p, &run.x);
                    QpSolution::failed(p, u, format!("clarabel elastic: {:?}", run.status), iters)
                }
            }
            Err(e) => QpSolution::failed(p, DVector::zeros(p.m()), e, iters),
        }
    }
}
