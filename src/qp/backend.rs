//! The QP back-end switch: the chosen back end, and for the active set clarabel as its
//! automatic fallback. Every user of a [`BoxEqQp`] (the resolvers, static optimisation)
//! solves through [`QpBackends`].

use super::{ActiveSetQp, BoxEqQp, BoxEqQpSolver, ClarabelQp, QpSolution, QpStatus};
use serde::{Deserialize, Serialize};

/// QP back end. The default is the active set (≈ 1 µs per solve, agreeing with clarabel to
/// ≤ 1e-8 on 12 000 problems, tests/suite/qp_agreement.rs and tests/suite/qp_resolver.rs), with clarabel
/// as automatic fallback and as the selectable reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QpBackend {
    /// The interior-point solver clarabel (the reference; ≈ 50–150 µs per solve).
    Clarabel,
    /// sinew's own dense active-set method, warm-started from the previous evaluation;
    /// falls back to clarabel whenever it reports failure (the default).
    #[default]
    ActiveSet,
}

/// The two QP back ends behind one call: the chosen one, and for the active set clarabel as
/// automatic fallback whenever the active set reports failure.
#[derive(Default)]
pub struct QpBackends {
    /// The chosen back end.
    pub backend: QpBackend,
    clarabel: ClarabelQp,
    active_set: ActiveSetQp,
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
            QpBackend::ActiveSet => {
                self.active_set.solve_into(qp, settings, sol);
                if matches!(sol.status, QpStatus::Failed { .. }) {
                    self.fallbacks += 1;
                    self.active_set.reset();
                    self.clarabel.solve_into(qp, settings, sol);
                }
            }
        }
    }
}
