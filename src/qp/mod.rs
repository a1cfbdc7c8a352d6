//! Quadratic-programming back ends for the inner layer and for static optimisation.
//!
//! Problem class ([`BoxEqQp`]): `min ½uᵀWu − cᵀu  s.t.  Bu = b, lo ≤ u ≤ hi`
//! with diagonal `W > 0`, small dense `B` (n×m, n = 2..4, m = 6..16).
//!
//! Three interchangeable back ends implement [`BoxEqQpSolver`]:
//! * [`ActiveSetQp`] — own dense primal active-set / multiplier method (fast, warm-startable);
//! * [`DualNewtonQp`] — own Newton method on the n-dimensional dual, for many variables
//!   (static optimisation of hundreds of muscles);
//! * [`ClarabelQp`] — reference interior-point solver via the `clarabel` crate.
//!
//! Both return the exact minimiser when the feasible set is non-empty
//! ([`QpStatus::Solved`]) and otherwise the minimiser of the elastic problem
//! `½uᵀWu − cᵀu + ½ρ‖Bu − b‖²` over the box ([`QpStatus::Saturated`]).

pub mod active_set;
mod backend;
pub(crate) mod boxqp;
pub(crate) mod clarabel_qp;
pub mod dual;

pub use active_set::ActiveSetQp;
pub use backend::{QpBackend, QpBackends, ACTIVE_SET_MAX_VARIABLES};
pub use boxqp::{elastic_kkt_violation, kkt_violation, BoxEqQp, BoxEqQpSolver, QpSettings, QpSolution, QpStatus};
pub use clarabel_qp::ClarabelQp;
pub use dual::DualNewtonQp;
