//! Static optimisation: the muscle forces that produce a given joint torque at a posture
//! with the least effort, the field's reference distribution (OpenSim's StaticOptimization).
//!
//! With normalised forces `y_i = Φ_i / F_max,i`:
//!
//! `minimise Σ w_i e_i(y_i)²  subject to  Σ_i R_ij F_max,i y_i = τ_j,  lo_i ≤ y_i ≤ hi_i`,
//!
//! where the effort `e_i` is, by [`StaticOptCost`]:
//! * `force`: `e_i = y_i = Φ_i/F_max,i` (method.md §4, the initial state of the paper's
//!   experiment);
//! * `activation`: `e_i = a_i = (Φ_i/cos α − F_PE,i)/(F_max,i f_L(x_i))`, the activation at
//!   rest (`f_V = 1`; OpenSim's activation exponent 2).
//!
//! The bounds are physiological: `lo_i` from `force_min_frac` and `a_min` (with the family's
//! minimum activation), `hi_i` from `force_max_frac` and the force the muscle can hold at
//! rest with `a_max` ([`crate::model::HillMuscle::force_cap`]). Both depend on the
//! contractile length `x_i = L_i − S_i`: given (the current state, as the effort resolver
//! uses it), or consistent with the forces themselves (`S_i = Φ⁻¹(Φ_i)`, a few fixed-point
//! passes; the tendon stretches by at most a few per cent), as for the initial state and the
//! reports. The QP is diagonal and tiny (m variables, n equalities): the warm-started active
//! set solves it, with clarabel as fallback.

use crate::math::{DMat, DVec};
use crate::model::Model;
use crate::qp::{BoxEqQp, QpSettings, QpSolution, QpStatus};
use crate::resolver::qp::{QpBackend, QpBackends};
use crate::resolver::MuscleLimits;
use serde::{Deserialize, Serialize};

/// Fixed-point passes for contractile lengths consistent with the forces (tendon stretch is
/// ≤ a few % of `L_slack`, so the passes converge fast).
pub const CAP_PASSES: usize = 4;

/// What static optimisation minimises (problem file: `static_optimization.cost`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StaticOptCost {
    /// `Σ (Φ/F_max)²` (default: the paper's initial state).
    #[default]
    Force,
    /// `Σ a²` at rest, as OpenSim's StaticOptimization (activation exponent 2).
    Activation,
}

/// The `static_optimization` section of the problem file: the one setting used by the
/// initial state, the reports (`static_opt_force_n`, `force_distance_from_static_opt`) and
/// the effort resolver's target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct StaticOptSettings {
    /// The cost (default `force`).
    pub cost: StaticOptCost,
}

/// One static-optimisation problem at a posture.
pub struct StaticOptProblem<'a> {
    /// The model (muscle parameters and curves).
    pub model: &'a Model,
    /// Muscle-tendon lengths `L(q)` (m).
    pub lengths: &'a DVec,
    /// Moment arms `R(q)` (m × n, m).
    pub moment_arms: &'a DMat,
    /// The joint torque to produce (N·m, length n).
    pub torque: &'a [f64],
    /// Contractile lengths `x = L − S` to evaluate the curves at; `None`: consistent with the
    /// forces (fixed-point passes).
    pub contractile: Option<&'a DVec>,
    /// Per-muscle weights `w_i > 0`.
    pub weights: &'a DVec,
    /// Per-muscle limits.
    pub limits: &'a [MuscleLimits],
    /// The cost.
    pub cost: StaticOptCost,
}

/// How a static optimisation went.
#[derive(Clone, Debug, PartialEq)]
pub enum StaticOptStatus {
    /// The torque is produced within the bounds.
    Solved,
    /// The torque cannot be produced within the bounds: the forces are the best achievable
    /// (elastic) ones, leaving `residual` (N·m).
    Infeasible {
        /// `‖Rᵀ Φ − τ‖₂` (N·m).
        residual: f64,
    },
    /// A bound cannot be met at all (e.g. the cap is below the minimum force).
    Unbounded {
        /// The muscle.
        muscle: usize,
        /// Its minimum force (N).
        force_min_n: f64,
        /// Its cap (N).
        cap_n: f64,
    },
    /// The solver failed.
    Failed(String),
}

/// A reusable static-optimisation solver (buffers and warm start kept between calls).
#[derive(Default)]
pub struct StaticOpt {
    qp: QpBackends,
    sol: Option<QpSolution>,
    w: Vec<f64>,
    c: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    bm: DMat,
    x: DVec,
    settings: QpSettings,
}

impl StaticOpt {
    /// A solver using `backend` (the active set falls back to clarabel).
    pub fn new(backend: QpBackend) -> Self {
        StaticOpt { qp: QpBackends::new(backend), ..StaticOpt::default() }
    }

    /// Solve `p`, writing the forces (N) into `phi` (length m; also the start of the
    /// fixed-point passes when `p.contractile` is `None`... it is reset to zero there).
    pub fn solve(&mut self, p: &StaticOptProblem, phi: &mut DVec) -> StaticOptStatus {
        let model = p.model;
        let (n, m) = (model.dof(), model.n_muscles());
        if self.bm.shape() != (n, m) {
            self.bm = DMat::zeros(n, m);
            self.x = DVec::zeros(m);
        }
        for (j, mu) in model.muscles.iter().enumerate() {
            for i in 0..n {
                self.bm[(i, j)] = p.moment_arms[(j, i)] * mu.hill.f_max;
            }
        }
        let passes = if p.contractile.is_some() { 1 } else { CAP_PASSES };
        if p.contractile.is_none() {
            phi.fill(0.0);
        }
        let mut status = StaticOptStatus::Solved;
        for _ in 0..passes {
            self.w.clear();
            self.c.clear();
            self.lo.clear();
            self.hi.clear();
            for (j, mu) in model.muscles.iter().enumerate() {
                let h = &mu.hill;
                let x = match p.contractile {
                    Some(x) => x[j],
                    None => p.lengths[j] - h.tendon_length(phi[j]),
                };
                self.x[j] = x;
                let lim = &p.limits[j];
                let cap = h.force_cap(x, lim.a_max) / h.f_max;
                let a_min = lim.a_min.max(h.minimum_activation());
                let floor = if a_min > 0.0 { h.force_cap(x, a_min) / h.f_max } else { 0.0 };
                let lo = lim.force_min_frac.max(floor);
                let hi = cap.min(lim.force_max_frac);
                if hi < lo {
                    return StaticOptStatus::Unbounded { muscle: j, force_min_n: lo * h.f_max, cap_n: hi * h.f_max };
                }
                self.lo.push(lo);
                self.hi.push(hi);
                match p.cost {
                    StaticOptCost::Force => {
                        self.w.push(2.0 * p.weights[j]);
                        self.c.push(0.0);
                    }
                    StaticOptCost::Activation => {
                        // a = (y F_max / cos α − F_PE)/(F_max f_L) = (y − p_y)·k with
                        // k = 1/(f_L cos α), p_y = F_PE cos α / F_max.
                        let cos = h.cos_pennation(x);
                        let k = 1.0 / (h.force_length(x) * cos);
                        let py = h.parallel_force(x) * cos / h.f_max;
                        let wk = 2.0 * p.weights[j] * k * k;
                        self.w.push(wk);
                        self.c.push(wk * py);
                    }
                }
            }
            let qp = BoxEqQp { w: &self.w, c: &self.c, b_mat: &self.bm, b: p.torque, lo: &self.lo, hi: &self.hi };
            let sol = self.sol.get_or_insert_with(|| QpSolution {
                u: DVec::zeros(m),
                status: QpStatus::Solved,
                residual: 0.0,
                objective: 0.0,
                iterations: 0,
            });
            self.qp.solve_into(&qp, &self.settings, sol);
            status = match &sol.status {
                QpStatus::Solved => StaticOptStatus::Solved,
                QpStatus::Saturated => StaticOptStatus::Infeasible { residual: sol.residual },
                QpStatus::Failed { reason } => return StaticOptStatus::Failed(reason.clone()),
            };
            for (j, mu) in model.muscles.iter().enumerate() {
                phi[j] = sol.u[j] * mu.hill.f_max;
            }
        }
        status
    }
}
