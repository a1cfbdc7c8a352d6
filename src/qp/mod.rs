//! Small dense QPs with equality and box constraints:
//!
//! `minimise ½ uᵀ W u − cᵀ u  subject to  B u = b,  lo ≤ u ≤ hi`,  `W = diag(w) > 0`.
//!
//! Semantics shared by every back end: if the feasible set is non-empty the exact minimiser
//! is returned ([`QpStatus::Solved`]); otherwise the minimiser of the elastic problem
//! `½ uᵀWu − cᵀu + ½ρ‖Bu − b‖²` over the box ([`QpStatus::Saturated`]).

mod clarabel_qp;

pub use clarabel_qp::ClarabelQp;

use crate::math::{DMat, DVec};
use serde::{Deserialize, Serialize};

/// Problem data (borrowed).
pub struct BoxEqQp<'a> {
    /// Diagonal of `W` (> 0).
    pub w: &'a [f64],
    /// Linear term `c`.
    pub c: &'a [f64],
    /// `B` (n × m).
    pub b_mat: &'a DMat,
    /// `b` (n).
    pub b: &'a [f64],
    /// Lower bounds (may be −∞).
    pub lo: &'a [f64],
    /// Upper bounds (may be +∞).
    pub hi: &'a [f64],
}

/// Outcome.
#[derive(Clone, Debug, PartialEq)]
pub enum QpStatus {
    /// Equality met within the box.
    Solved,
    /// Elastic solution: equality not met.
    Saturated,
    /// Numerical failure.
    Failed {
        /// What went wrong.
        reason: String,
    },
}

/// Solution.
#[derive(Clone, Debug)]
pub struct QpSolution {
    /// Minimiser.
    pub u: DVec,
    /// Outcome.
    pub status: QpStatus,
    /// `‖B u − b‖₂`.
    pub residual: f64,
    /// Objective `½ uᵀWu − cᵀu`.
    pub objective: f64,
    /// Iterations.
    pub iterations: usize,
}

/// Tolerances.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// Relative feasibility tolerance on `‖Bu − b‖`.
    pub feas_tol: f64,
    /// Elastic penalty ρ (`null` = automatic).
    pub penalty: Option<f64>,
    /// Iteration cap.
    pub max_iter: usize,
}

impl Default for QpSettings {
    fn default() -> Self {
        QpSettings { feas_tol: 1e-8, penalty: None, max_iter: 200 }
    }
}

/// A QP back end.
pub trait BoxEqQpSolver {
    /// Solve.
    fn solve(&mut self, p: &BoxEqQp, s: &QpSettings) -> QpSolution;
}
