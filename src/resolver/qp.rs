//! QP resolver: minimise `½ uᵀ W u − cᵀ u` subject to `B_S u = b` and the physiological box
//! `lo ≤ u ≤ hi` of [`super::bounds`], rebuilt at every evaluation.
//!
//! With `W = I`, `c = 0` and no bound active the solution equals the pseudoinverse one; with
//! `W ≠ I` it equals the weighted least-norm one (tested). When the equality cannot be met
//! inside the box the back end returns the best achievable `u` of the elastic problem and
//! the evaluation is flagged [`ResolveStatus::Saturated`] with its residual.

use super::{rate_bounds, InnerProblem, Resolution, ResolveStatus, Resolver, ResolverKind};
use crate::math::{all_finite, DVec};
use crate::qp::{BoxEqQp, QpBackend, QpBackends, QpSolution, QpStatus};
use serde::{Deserialize, Serialize};

/// The physiological box of every muscle ([`rate_bounds`]) for inner problem `p`, into the
/// reused `lo`/`hi` (the QP and effort resolvers share it).
pub(crate) fn rate_boxes_into(p: &InnerProblem, lo: &mut Vec<f64>, hi: &mut Vec<f64>) {
    lo.clear();
    hi.clear();
    let st = p.muscles;
    for (i, mu) in p.model.muscles.iter().enumerate() {
        let bx = rate_bounds(&mu.hill, &p.limits[i], st.s[i], st.phi[i], st.l_ce[i], st.length_rate[i], p.lookahead_s);
        lo.push(bx.lo);
        hi.push(bx.hi);
    }
}

/// Copy a QP solution into the resolver's output: its status, `u` (zero when not finite),
/// the residual `‖B_S u − b‖₂` of the returned `u` and the iterations. Both resolvers solve
/// with `B = B_S` and `b`, and every back end reports the residual at the `u` it returns
/// ([`QpSolution::residual`]), so it is not computed again; for the zero fallback it is `‖b‖`.
pub(crate) fn resolution_from(sol: &QpSolution, p: &InnerProblem, out: &mut Resolution) {
    let m = p.b_s.ncols();
    let status = match &sol.status {
        QpStatus::Solved => ResolveStatus::Solved,
        QpStatus::Saturated => ResolveStatus::Saturated,
        QpStatus::Failed { reason } => ResolveStatus::Failed(reason.clone()),
    };
    if sol.u.len() == m && all_finite(sol.u.as_slice()) {
        out.u.copy_from(&sol.u);
        out.residual = sol.residual;
    } else {
        out.u.fill(0.0);
        out.residual = p.b.norm();
    }
    out.status = status;
    out.iterations = sol.iterations;
}

/// QP resolver settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct QpSettings {
    /// Which back end solves the QP.
    pub backend: QpBackend,
    /// Solver tolerances and elastic penalty.
    pub solver: crate::qp::QpSettings,
}

/// The QP resolver.
pub struct QpResolver {
    settings: QpSettings,
    qp: QpBackends,
    sol: QpSolution,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

impl QpResolver {
    /// New resolver.
    pub fn new(settings: QpSettings) -> Self {
        QpResolver {
            qp: QpBackends::new(settings.backend),
            settings,
            sol: QpSolution {
                u: DVec::zeros(0),
                status: QpStatus::Solved,
                residual: 0.0,
                objective: 0.0,
                iterations: 0,
            },
            lo: Vec::new(),
            hi: Vec::new(),
        }
    }

    /// Evaluations where the active-set back end failed and clarabel answered instead.
    pub fn fallbacks(&self) -> usize {
        self.qp.fallbacks
    }

    /// The box bounds of the last evaluation (m/s).
    pub fn last_bounds(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.hi)
    }
}

impl Resolver for QpResolver {
    fn kind(&self) -> ResolverKind {
        ResolverKind::Qp
    }

    fn resolve_into(&mut self, p: &InnerProblem, out: &mut Resolution) {
        rate_boxes_into(p, &mut self.lo, &mut self.hi);
        let qp = BoxEqQp {
            w: p.weights.as_slice(),
            c: p.recruitment.as_slice(),
            b_mat: p.b_s,
            b: p.b.as_slice(),
            lo: &self.lo,
            hi: &self.hi,
        };
        self.qp.solve_into(&qp, &self.settings.solver, &mut self.sol);
        resolution_from(&self.sol, p, out);
    }
}
