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
//!
//! **Provisional floors.** Finding the tension window's activation floor is most of the cost of
//! a box (a root search over the muscle curves, [`super::bounds`]), and at most solutions the
//! floor is not active. So the QP is solved first with each floor that would be a lower bound
//! left at the upper end of its bracket (a box inside the exact one, same upper bound); a
//! muscle whose solution meets that bound gets its exact box and the QP is solved again. The
//! problem is convex, so a solution that meets none of the provisional bounds solves the exact
//! problem too (tested against the KKT conditions over the exact boxes).

use super::bounds::{rate_bounds_provisional, BoxKind, RateBox};
use super::{rate_bounds, ActuatorRates, InnerProblem, Resolution, ResolveStatus, Resolver, ResolverKind};
use crate::math::{all_finite, DMat, DVec};
use crate::qp::{BoxEqQp, QpBackend, QpBackends, QpSolution, QpStatus};
use serde::{Deserialize, Serialize};

/// How close to a provisional lower bound a solution counts as on it, as a fraction of the
/// box's scale `max(hi − lo, |lo|, 1 mm/s)`: generous, since a false "on it" only costs the
/// exact box and one more solve, while a missed one would keep a bound tighter than the
/// exact box's (the active-set back end returns an active bound exactly).
const ON_PROVISIONAL_BOUND: f64 = 1e-6;

/// The fraction of a box above its lower bound within which a solution makes the next
/// evaluation's box exact at once (a solution that close is likely to meet a provisional
/// bound next time, and a second solve costs more than the exact box). On the walk
/// (gait10dof18musc, 0.6–1.9 s) 0.1 executes fewer instructions than 0.03 or 0.3, and fewer
/// than the lower bound alone: qp 1.616 → 1.573 G, effort 1.914 → 1.805 G (callgrind).
const NEAR_LOWER_BOUND: f64 = 0.1;

/// The boxes of every unknown of a QP resolver (the muscles' physiological boxes, then the
/// actuators'), with the muscles' activation floors left provisional where they would be the
/// lower bound ([`rate_bounds_provisional`]) and made exact only for the muscles whose
/// provisional bound the solution meets ([`QpBoxes::solve`]).
#[derive(Default)]
pub(crate) struct QpBoxes {
    /// Lower bounds.
    lo: Vec<f64>,
    /// Upper bounds.
    hi: Vec<f64>,
    /// Which muscle boxes are provisional.
    kinds: Vec<BoxKind>,
    /// The muscles whose `u` was on or near its lower bound at the last solution
    /// ([`NEAR_LOWER_BOUND`]): their boxes are made exact at once (the lower bound stays met
    /// from one evaluation to the next, and a provisional box there would cost a second
    /// solve). This saves work and changes no result beyond round-off (the back end reaches
    /// the same solution by another path).
    eager: Vec<bool>,
}

/// Muscle `i`'s box in inner problem `p`: exact ([`rate_bounds`]) or with a provisional floor
/// ([`rate_bounds_provisional`]).
fn muscle_box(p: &InnerProblem, i: usize, exact: bool) -> (RateBox, BoxKind) {
    let (hill, lim, st) = (&p.model.muscles[i].hill, &p.limits[i], p.muscles);
    let (s, phi, x, l_rate) = (st.s[i], st.phi[i], st.l_ce[i], st.length_rate[i]);
    if exact {
        (rate_bounds(hill, lim, s, phi, x, l_rate, p.lookahead_s), BoxKind::Exact)
    } else {
        rate_bounds_provisional(hill, lim, s, phi, x, l_rate, p.lookahead_s)
    }
}

impl QpBoxes {
    /// The boxes of inner problem `p` (muscles' provisional, actuators' exact), reusing the
    /// storage.
    fn fill(&mut self, p: &InnerProblem) {
        self.lo.clear();
        self.hi.clear();
        self.kinds.clear();
        self.eager.resize(p.model.muscles.len(), false);
        for i in 0..p.model.muscles.len() {
            let (bx, kind) = muscle_box(p, i, self.eager[i]);
            self.lo.push(bx.lo);
            self.hi.push(bx.hi);
            self.kinds.push(kind);
        }
        if let Some(a) = &p.actuators {
            actuator_boxes_into(p, a, &mut self.lo, &mut self.hi);
        }
    }

    /// Whether `u` (of unknown `i`) is on its lower bound (a `u` that is not finite counts
    /// as on it).
    fn on_lower_bound(&self, i: usize, u: &[f64]) -> bool {
        let (lo, hi) = (self.lo[i], self.hi[i]);
        let scale = (hi - lo).max(lo.abs()).max(1e-3);
        !(u.get(i).is_some_and(|&ui| ui - lo > ON_PROVISIONAL_BOUND * scale))
    }

    /// Whether `u` (of unknown `i`) is on its lower bound or within [`NEAR_LOWER_BOUND`] of
    /// its box above it.
    fn near_lower_bound(&self, i: usize, u: &[f64]) -> bool {
        let (lo, hi) = (self.lo[i], self.hi[i]);
        let near = NEAR_LOWER_BOUND * (hi - lo).max(0.0);
        self.on_lower_bound(i, u) || u.get(i).is_some_and(|&ui| ui - lo <= near)
    }

    /// Make exact ([`rate_bounds`]) the provisional box of every muscle whose `u` is on its
    /// lower bound; whether any was.
    fn refine_where_met(&mut self, p: &InnerProblem, u: &[f64]) -> bool {
        let mut refined = false;
        for i in 0..self.kinds.len() {
            if self.kinds[i] == BoxKind::ProvisionalFloor && self.on_lower_bound(i, u) {
                let (bx, kind) = muscle_box(p, i, true);
                (self.lo[i], self.hi[i], self.kinds[i]) = (bx.lo, bx.hi, kind);
                refined = true;
            }
        }
        refined
    }

    /// Solve `min ½ uᵀ W u − cᵀ u  s.t.  B u = b` over inner problem `p`'s boxes into `sol`:
    /// over the provisional boxes first, then, while the solution meets a provisional lower
    /// bound, again with those boxes exact (each round makes at least one box exact, so there
    /// are at most `m + 1` solves; one is usual). The result is the solution over the exact
    /// boxes: the problem is convex, and the exact box differs from the provisional one only
    /// by points beyond a lower bound the solution does not meet.
    pub(crate) fn solve(
        &mut self,
        qp: &mut QpBackends,
        settings: &crate::qp::QpSettings,
        p: &InnerProblem,
        (b_mat, w, c): (&DMat, &[f64], &[f64]),
        sol: &mut QpSolution,
    ) {
        self.fill(p);
        loop {
            let problem = BoxEqQp { w, c, b_mat, b: p.b.as_slice(), lo: &self.lo, hi: &self.hi };
            qp.solve_into(&problem, settings, sol);
            if !self.refine_where_met(p, sol.u.as_slice()) {
                for i in 0..self.eager.len() {
                    self.eager[i] = self.near_lower_bound(i, sol.u.as_slice());
                }
                return;
            }
        }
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
/// `([B_S D], (w, 1/F_opt²), (c, 0))`.
pub(crate) fn problem_parts<'a>(p: &InnerProblem<'a>) -> (&'a DMat, &'a DVec, &'a DVec) {
    match &p.actuators {
        None => (p.b_s, p.weights, p.recruitment),
        Some(a) => (a.b_full, a.weights, a.recruitment),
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
    boxes: QpBoxes,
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
            boxes: QpBoxes::default(),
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
        let (b_mat, w, c) = problem_parts(p);
        self.boxes.solve(&mut self.qp, &self.settings.solver, p, (b_mat, w.as_slice(), c.as_slice()), &mut self.sol);
        resolution_from(&self.sol, p, out);
    }
}
