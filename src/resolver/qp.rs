//! QP resolver: minimise `½ uᵀ W u − cᵀ u` subject to `B_S u = b` and the physiological box
//! `lo ≤ u ≤ hi` of [`super::bounds`], rebuilt at every evaluation.
//!
//! With `W = I`, `c = 0` and no bound active the solution equals the pseudoinverse one; with
//! `W ≠ I` it equals the weighted least-norm one (tested). When the equality cannot be met
//! inside the box the back end returns the best achievable `u` of the elastic problem and
//! the evaluation is flagged [`ResolveStatus::Saturated`] with its residual.
//!
//! With actuators the unknowns are `(u, ḟ)`, the matrix `[B_S  D]`, the weights and linear
//! terms those of [`super::ActuatorRates`], and each actuator's rate is boxed by its control
//! window over the look-ahead `h`, `(f_min − f)/h ≤ ḟ ≤ (f_max − f)/h` with
//! `f_min,max = min_control, max_control · F_opt` (like the tension window of a muscle;
//! `actuator_boxes_into`).

use super::{rate_bounds, ActuatorRates, InnerProblem, Resolution, ResolveStatus, Resolver, ResolverKind};
use crate::math::{all_finite, DMat, DVec};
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

/// The actuators' rate boxes after the muscles' (the control window over the look-ahead `h`:
/// `(f_min − f)/h ≤ ḟ ≤ (f_max − f)/h`, open where the control is unbounded), appended to
/// `lo`/`hi`.
pub(crate) fn actuator_boxes_into(p: &InnerProblem, a: &ActuatorRates, lo: &mut Vec<f64>, hi: &mut Vec<f64>) {
    let h = p.lookahead_s;
    for (act, f) in a.actuators.items.iter().zip(a.force.iter()) {
        let (f_min, f_max) = act.force_bounds();
        lo.push((f_min - f) / h);
        hi.push((f_max - f) / h);
    }
}

/// The whole QP's matrix, weights and linear terms: `(B_S, w, c)`, or with actuators
/// `([B_S D], (w, 1/F_opt²), (c, 0))`, and the boxes of every unknown into `lo`/`hi`.
pub(crate) fn problem_parts<'a>(
    p: &InnerProblem<'a>,
    lo: &mut Vec<f64>,
    hi: &mut Vec<f64>,
) -> (&'a DMat, &'a DVec, &'a DVec) {
    rate_boxes_into(p, lo, hi);
    match &p.actuators {
        None => (p.b_s, p.weights, p.recruitment),
        Some(a) => {
            actuator_boxes_into(p, a, lo, hi);
            (a.b_full, a.weights, a.recruitment)
        }
    }
}

/// Copy a QP solution into the resolver's output: its status, `u` (zero when not finite),
/// the residual `‖B_S u − b‖₂` of the returned `u` and the iterations. Both resolvers solve
/// with `B = B_S` and `b`, and every back end reports the residual at the `u` it returns
/// ([`QpSolution::residual`]), so it is not computed again; for the zero fallback it is `‖b‖`.
/// With actuators the solution `(u, ḟ)` is split.
pub(crate) fn resolution_from(sol: &QpSolution, p: &InnerProblem, out: &mut Resolution) {
    let m = p.b_s.ncols() + p.actuators.map_or(0, |a| a.actuators.len());
    let status = match &sol.status {
        QpStatus::Solved => ResolveStatus::Solved,
        QpStatus::Saturated => ResolveStatus::Saturated,
        QpStatus::Failed { reason } => ResolveStatus::Failed(reason.clone()),
    };
    if sol.u.len() == m && all_finite(sol.u.as_slice()) {
        if p.actuators.is_some() {
            out.set_rates(sol.u.as_slice());
        } else {
            out.u.copy_from(&sol.u);
        }
        out.residual = sol.residual;
    } else {
        out.u.fill(0.0);
        out.f_rate.fill(0.0);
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
}

impl Resolver for QpResolver {
    fn kind(&self) -> ResolverKind {
        ResolverKind::Qp
    }

    fn resolve_into(&mut self, p: &InnerProblem, out: &mut Resolution) {
        let (b_mat, w, c) = problem_parts(p, &mut self.lo, &mut self.hi);
        let qp = BoxEqQp { w: w.as_slice(), c: c.as_slice(), b_mat, b: p.b.as_slice(), lo: &self.lo, hi: &self.hi };
        self.qp.solve_into(&qp, &self.settings.solver, &mut self.sol);
        resolution_from(&self.sol, p, out);
    }
}
