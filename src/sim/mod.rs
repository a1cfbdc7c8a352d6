//! The simulation: the initial state ([`initial`]), the closed loop's right-hand side with
//! the plant computed once per evaluation ([`closed_loop`]), the integration loop ([`run`]),
//! the per-step record ([`trace`]), the observers that receive it ([`observer`]) and the
//! memory a run kept in memory needs ([`memory`]).

pub mod beside;
pub mod closed_loop;
pub(crate) mod dopri;
pub mod initial;
pub mod memory;
pub mod observer;
pub mod run;
pub mod trace;

use crate::error::FieldError;
use crate::resolver::ResolverKind;
pub use closed_loop::{ClosedLoop, Evaluation, Plant};
pub(crate) use initial::static_optimisation_actuated;
pub use initial::{static_optimisation, InitialPosture, InitialState, INITIAL_STATE_COST};
pub use observer::{Decimated, Observer, RunInfo, TraceRecorder};
pub(crate) use run::run_loop_adaptive;
pub use run::{run_loop, LoopSettings};
pub(crate) use trace::EvalStats;
pub use trace::{StepRecord, Trace};

use serde::{Deserialize, Serialize};

/// Default integration step (s): 1 ms, as in the paper's experiment (method.md §5).
pub const DEFAULT_DT_S: f64 = 1e-3;
/// Default duration (s).
pub const DEFAULT_T_END_S: f64 = 5.0;

/// Integrators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta with the fixed step `dt_s` (4 evaluations per
    /// step; the paper's integrator).
    Rk4,
    /// Explicit Euler with the fixed step `dt_s` (1 evaluation per step; for quick looks only).
    Euler,
    /// Dormand–Prince 5(4) with error control (`simulation.adaptive`) and dense output: its
    /// steps are chosen by the error estimate, the records stay on the `dt_s` grid (the default).
    #[default]
    Dopri5,
}

impl Integrator {
    /// The name used in problem files.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::Euler => "euler",
            Integrator::Dopri5 => "dopri5",
        }
    }
}

impl std::fmt::Display for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "rk4" => Ok(Integrator::Rk4),
            "euler" => Ok(Integrator::Euler),
            "dopri5" => Ok(Integrator::Dopri5),
            _ => Err(format!("unknown integrator `{s}` (expected rk4, euler or dopri5)")),
        }
    }
}

/// Default relative tolerance of [`Integrator::Dopri5`]: chosen on the paper's shoulder run
/// (seeds 0–6, every resolver, with [`DEFAULT_ATOL`] and [`DEFAULT_ATOL_VELOCITY`]) so that
/// `q(t)` stays within 1e-6 rad of a 0.1 ms RK4 reference with a margin of about 2 (largest
/// error 5.3e-7 rad; `cargo run --release --example bench` prints seed 0).
pub const DEFAULT_RTOL: f64 = 3e-8;
/// Default absolute tolerance of [`Integrator::Dopri5`] on the coordinates and tendon
/// lengths (rad or m; tight because of the tendons: with `Φ = k(S − L_s)²` a tendon-length
/// error of 1e-10 m is ~1e-4 N of force in the shoulder's muscles).
pub const DEFAULT_ATOL: f64 = 1e-10;
/// Default absolute tolerance of [`Integrator::Dopri5`] on the coordinate velocities (rad/s
/// or m/s). While the limb holds still `|q̇|` is near zero, so this term alone sets the error
/// scale of the velocities, which then dominate the error norm. On the paper's run (seeds
/// 0–6, every resolver) 3e-10 rad/s (rather than [`DEFAULT_ATOL`]'s 1e-10) saves 6 % (pinv)
/// and 10 % (QP) of the evaluations and keeps `q(t)` within 5.3e-7 rad of a 0.1 ms RK4
/// reference. 1e-9 would save 16 % and 23 % but lets the QP's force window be overshot by
/// up to 1.9e-5 F_max (tests/suite/qp_resolver.rs holds dopri5 to 1e-5 F_max).
pub const DEFAULT_ATOL_VELOCITY: f64 = 3e-10;
/// Default smallest step of [`Integrator::Dopri5`] (s): a step that fails the error test at
/// this size is accepted and counted (`floor_steps`), so a kink of the right-hand side (a
/// QP active-set change, a wrap contact) cannot make the step collapse.
pub const DEFAULT_MIN_STEP_S: f64 = 1e-6;
/// Default largest step of [`Integrator::Dopri5`] (s).
pub const DEFAULT_MAX_STEP_S: f64 = 0.05;

/// Error control of the adaptive integrator (`simulation.adaptive`).
///
/// A step of size `h` is accepted when the RMS over the state of
/// `err_i / (atol_i + rtol·max(|x_i|, |x̂_i|))` is ≤ 1 (`atol_i` = `atol_velocity` for the
/// coordinate velocities, `atol` for the coordinates and tendon lengths), `err` being the
/// difference of the 5th- and 4th-order solutions; the next step is `h·min(5, max(0.2, 0.9·err^(−1/5)))`, clamped
/// to `[min_step_s, max_step_s]` (Hairer, Nørsett & Wanner, *Solving Ordinary Differential
/// Equations I*, 2nd ed., 1993, §II.4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveSettings {
    /// Relative tolerance (dimensionless).
    pub rtol: f64,
    /// Absolute tolerance on the coordinates and tendon lengths (rad or m).
    pub atol: f64,
    /// Absolute tolerance on the coordinate velocities (rad/s or m/s).
    pub atol_velocity: f64,
    /// Smallest step (s).
    pub min_step_s: f64,
    /// Largest step (s).
    pub max_step_s: f64,
    /// How the outputs of a record between two step ends are obtained.
    pub record_outputs: RecordOutputs,
}

/// The outputs of a `dopri5` record on the `dt_s` grid (its state `q`, `q̇`, `S` and the
/// forces `Φ(S)` always come from the dense output).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RecordOutputs {
    /// `u`, activations, `V̇`, ζ̇ error, residual and load columns interpolated linearly
    /// between the evaluations at the ends of the step, `V` by the cubic Hermite polynomial
    /// through their `V` and actual `V̇` (no evaluation of its own; the default).
    #[default]
    Interpolated,
    /// A full evaluation (controller and resolver) at the record's state: exact outputs at
    /// the cost of one evaluation per record (counted in `record_evaluations`).
    Evaluated,
}

impl Default for AdaptiveSettings {
    fn default() -> Self {
        AdaptiveSettings {
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
            atol_velocity: DEFAULT_ATOL_VELOCITY,
            min_step_s: DEFAULT_MIN_STEP_S,
            max_step_s: DEFAULT_MAX_STEP_S,
            record_outputs: RecordOutputs::default(),
        }
    }
}

impl AdaptiveSettings {
    /// Check: tolerances positive and finite (rtol below 1), `0 < min_step_s ≤ max_step_s`.
    /// Errors name the field (relative to `simulation.adaptive`) and give the reason.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol < 1.0) {
            return Err(FieldError::new("rtol", format!("must be in (0, 1), got {}", self.rtol)));
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return Err(FieldError::new("atol", format!("must be positive and finite, got {}", self.atol)));
        }
        if !(self.atol_velocity.is_finite() && self.atol_velocity > 0.0) {
            return Err(FieldError::new(
                "atol_velocity",
                format!("must be positive and finite, got {}", self.atol_velocity),
            ));
        }
        if !(self.min_step_s.is_finite() && self.min_step_s > 0.0) {
            return Err(FieldError::new("min_step_s", format!("must be positive and finite, got {}", self.min_step_s)));
        }
        if !(self.max_step_s.is_finite() && self.max_step_s >= self.min_step_s) {
            return Err(FieldError::new(
                "max_step_s",
                format!("must be finite and at least min_step_s ({} s), got {}", self.min_step_s, self.max_step_s),
            ));
        }
        Ok(())
    }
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
    /// Error control of the adaptive integrator (unused by `rk4` and `euler`).
    pub adaptive: AdaptiveSettings,
}

/// Largest number of integration steps a run may take (`t_end_s / dt_s`): 10⁷ steps, i.e.
/// 10⁴ s at the default 1 ms step, hours of wall time. Longer requests are refused before
/// the run starts, with an error naming the field, instead of running for days.
pub const MAX_STEPS: f64 = 1e7;

/// Check a duration and step: both positive and finite, `dt ≤ t_end`, and at most
/// [`MAX_STEPS`] steps. Errors name the field (`t_end_s` or `dt_s`) and give the reason.
pub(crate) fn check_duration(t_end_s: f64, dt_s: f64) -> Result<(), FieldError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(FieldError::new("dt_s", format!("must be positive and finite, got {dt_s}")));
    }
    if !(t_end_s.is_finite() && t_end_s > 0.0) {
        return Err(FieldError::new("t_end_s", format!("must be positive and finite, got {t_end_s}")));
    }
    if dt_s > t_end_s {
        return Err(FieldError::new("dt_s", format!("must not exceed t_end_s ({t_end_s} s), got {dt_s}")));
    }
    let steps = t_end_s / dt_s;
    if steps > MAX_STEPS {
        return Err(FieldError::new(
            "t_end_s",
            format!(
                "t_end_s / dt_s = {steps:.3e} steps exceeds the cap of {MAX_STEPS:.0e} steps per run (t_end_s = {t_end_s}, dt_s = {dt_s}); shorten the run or enlarge the step"
            ),
        ));
    }
    Ok(())
}

/// The one rule of a run's duration, step and error control: [`check_duration`] and
/// [`AdaptiveSettings::validate`] (its fields under `adaptive.`).
pub(crate) fn check_run(t_end_s: f64, dt_s: f64, adaptive: &AdaptiveSettings) -> Result<(), FieldError> {
    check_duration(t_end_s, dt_s)?;
    adaptive.validate().map_err(|e| e.within("adaptive"))
}

impl SimulationSettings {
    /// Check the duration, step and error control (`check_run`).
    pub fn validate(&self) -> Result<(), FieldError> {
        check_run(self.t_end_s, self.dt_s, &self.adaptive)
    }
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            t_end_s: DEFAULT_T_END_S,
            dt_s: DEFAULT_DT_S,
            integrator: Integrator::default(),
            seed: 0,
            adaptive: AdaptiveSettings::default(),
        }
    }
}

/// Run options (defaults from the problem file, overridable from the CLI).
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Resolver.
    pub resolver: ResolverKind,
    /// Duration (s).
    pub t_end_s: f64,
    /// Step (s).
    pub dt_s: f64,
    /// Seed of the random initial posture.
    pub seed: u64,
    /// Integrator.
    pub integrator: Integrator,
    /// Error control of the adaptive integrator.
    pub adaptive: AdaptiveSettings,
}

impl SimOptions {
    /// Check the duration, step and error control (`check_run`).
    pub fn validate(&self) -> Result<(), FieldError> {
        check_run(self.t_end_s, self.dt_s, &self.adaptive)
    }
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// Options used.
    pub options: SimOptions,
    /// Initial state.
    pub initial: InitialState,
    /// The records kept in memory: every record for [`crate::run::simulate::simulate`], none for
    /// [`crate::run::simulate::simulate_with`]
    /// (whose observers saw them). Its `stats` equal [`Simulation::stats`].
    pub trace: Trace,
    /// Statistics over every evaluation.
    pub stats: EvalStats,
    /// The last record (the state at `t_end`).
    pub last: StepRecord,
    /// Wall time of the integration loop (s), the observers included.
    pub wall_time_s: f64,
    /// Of `wall_time_s`, the time the loop spent on the observers' behalf (s): handing the
    /// records over to the observers' thread ([`beside`]; on one core, their `record` calls:
    /// writing files, building summaries, the `so_distance` they ask for) and waiting for them
    /// to finish after the last step.
    pub recording_wall_time_s: f64,
}
