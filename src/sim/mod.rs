//! The loop: initial state ([`initial`]), closed-loop right-hand side and fixed-step
//! integration ([`mod@simulate`]), and the per-step record ([`trace`]).

pub mod initial;
pub mod simulate;
pub mod trace;

pub use initial::{static_optimisation, InitialPosture, InitialState};
pub use simulate::{initial_posture, simulate, ClosedLoop, Evaluation, SimOptions, Simulation};
pub use trace::{StepRecord, Trace};

use serde::{Deserialize, Serialize};

/// Default integration step (s): 1 ms, as in the paper's experiment (method.md §5).
pub const DEFAULT_DT_S: f64 = 1e-3;
/// Default duration (s).
pub const DEFAULT_T_END_S: f64 = 5.0;

/// Fixed-step integrators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta (4 evaluations per step).
    #[default]
    Rk4,
    /// Explicit Euler (1 evaluation per step; for quick looks only).
    Euler,
}

/// Simulation section of the problem file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSettings {
    /// Duration (s).
    pub t_end_s: f64,
    /// Step (s).
    pub dt_s: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// Seed of the random initial posture.
    pub seed: u64,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings { t_end_s: DEFAULT_T_END_S, dt_s: DEFAULT_DT_S, integrator: Integrator::Rk4, seed: 0 }
    }
}
