//! The loop: initial state ([`initial`]), closed-loop right-hand side and fixed-step
//! integration ([`mod@simulate`]), the per-step record ([`trace`]) and the observers that
//! receive it ([`observer`]).

pub mod initial;
pub mod observer;
pub mod simulate;
pub mod trace;

pub use initial::{static_optimisation, InitialPosture, InitialState};
pub use observer::{Decimated, Observer, RunInfo, TraceRecorder};
pub use simulate::{
    initial_posture, run_loop, simulate, simulate_with, ClosedLoop, Evaluation, LoopOutcome, LoopSettings, SimOptions,
    Simulation,
};
pub use trace::{CsvTrace, EvalStats, StepRecord, Trace};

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

/// Largest number of integration steps a run may take (`t_end_s / dt_s`): 10⁷ steps, i.e.
/// 10⁴ s at the default 1 ms step, hours of wall time. Longer requests are refused before
/// the run starts, with an error naming the field, instead of running for days.
pub const MAX_STEPS: f64 = 1e7;

/// Check a duration and step: both positive and finite, `dt ≤ t_end`, and at most
/// [`MAX_STEPS`] steps. Errors name the field (`t_end_s` or `dt_s`) and give the reason.
pub fn check_duration(t_end_s: f64, dt_s: f64) -> Result<(), (String, String)> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(("dt_s".into(), format!("must be positive and finite, got {dt_s}")));
    }
    if !(t_end_s.is_finite() && t_end_s > 0.0) {
        return Err(("t_end_s".into(), format!("must be positive and finite, got {t_end_s}")));
    }
    if dt_s > t_end_s {
        return Err(("dt_s".into(), format!("must not exceed t_end_s ({t_end_s} s), got {dt_s}")));
    }
    let steps = t_end_s / dt_s;
    if steps > MAX_STEPS {
        return Err((
            "t_end_s".into(),
            format!(
                "t_end_s / dt_s = {steps:.3e} steps exceeds the cap of {MAX_STEPS:.0e} steps per run (t_end_s = {t_end_s}, dt_s = {dt_s}); shorten the run or enlarge the step"
            ),
        ));
    }
    Ok(())
}

impl SimulationSettings {
    /// Check the duration and step ([`check_duration`]).
    pub fn validate(&self) -> Result<(), (String, String)> {
        check_duration(self.t_end_s, self.dt_s)
    }
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings { t_end_s: DEFAULT_T_END_S, dt_s: DEFAULT_DT_S, integrator: Integrator::Rk4, seed: 0 }
    }
}
