//! The QP back-end switch: the chosen back end, and for the active set clarabel as its
//! automatic fallback. Every user of a [`BoxEqQp`] (the resolvers, static optimisation)
//! solves through [`QpBackends`]. The default picks its method by size: the dense primal
//! active set up to [`ACTIVE_SET_MAX_VARIABLES`] variables (its `O(m³)` factorisations are the
//! fastest there), the dual Newton method on the n multipliers above (`O(m n²)` per step).

use super::{ActiveSetQp, BoxEqQp, BoxEqQpSolver, ClarabelQp, DualNewtonQp, QpSolution, QpStatus};

/// The most variables (muscles, with reserves) the default back end solves with the dense
/// active set; larger problems go to the dual Newton method. The crossover of the two on the
/// shoulder grown to m muscles (`cargo run --release --example bench_qp -- --scaling`) is
/// near m = 30; every bundled problem (m ≤ 16 with reserves) stays on the active set.
pub const ACTIVE_SET_MAX_VARIABLES: usize = 32;
use serde::{Deserialize, Serialize};

/// QP back end. The default is the active set (≈ 1 µs per solve, agreeing with clarabel to
/// ≤ 1e-8 on 12 000 problems, tests/suite/qp_agreement.rs and tests/suite/qp_resolver.rs), with clarabel
/// as automatic fallback and as the selectable reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QpBackend {
    /// The interior-point solver clarabel (the reference; ≈ 50–150 µs per solve).
    Clarabel,
    /// sinew's own methods, warm-started from the previous evaluation: the dense active set
    /// up to [`ACTIVE_SET_MAX_VARIABLES`] variables, the dual Newton method above; falls
    /// back to clarabel whenever it reports failure (the default).
    #[default]
    ActiveSet,
    /// The dual Newton method at every size ([`DualNewtonQp`]), with the clarabel fallback.
    DualNewton,
}

/// The two QP back ends behind one call: the chosen one, and for the active set clarabel as
/// automatic fallback whenever the active set reports failure.
#[derive(Default)]
pub struct QpBackends {
    /// The chosen back end.
    pub backend: QpBackend,
    clarabel: ClarabelQp,
    active_set: ActiveSetQp,
    dual: DualNewtonQp,
    /// Solves where the active-set back end failed and clarabel answered instead.
    pub fallbacks: usize,
}

impl QpBackends {
    /// Back ends for `backend`.
    pub fn new(backend: QpBackend) -> Self {
        QpBackends { backend, ..QpBackends::default() }
    }

    /// Solve `qp` into `sol` with the chosen back end (and the fallback).
    pub fn solve_into(&mut self, qp: &BoxEqQp, settings: &super::QpSettings, sol: &mut QpSolution) {
        match self.backend {
            QpBackend::Clarabel => self.clarabel.solve_into(qp, settings, sol),
            QpBackend::ActiveSet if qp.m() <= ACTIVE_SET_MAX_VARIABLES => {
                self.active_set.solve_into(qp, settings, sol);
                if matches!(sol.status, QpStatus::Failed { .. }) {
                    self.fallbacks += 1;
                    self.active_set.reset();
                    self.clarabel.solve_into(qp, settings, sol);
                }
            }
            QpBackend::ActiveSet | QpBackend::DualNewton => {
                self.dual.solve_into(qp, settings, sol);
                if matches!(sol.status, QpStatus::Failed { .. }) {
                    self.fallbacks += 1;
                    self.dual.reset();
                    self.clarabel.solve_into(qp, settings, sol);
                }
            }
        }
    }
}
