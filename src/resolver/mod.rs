//! The inner layer: redundancy resolution (method.md §3).
//!
//! Differentiating `ζ = R(q)ᵀ Φ(S)` gives `ζ̇ = T + B_S (dL/dt + u)` with `T = Ṙᵀ Φ` and
//! `B_S = Rᵀ diag(Φ′(S))` (n × m). Setting `ζ̇ = ζ̇_req` leaves `n` equations in `m > n`
//! unknowns:
//!
//! `B_S u = b`, `b = ζ̇_req − T − B_S dL/dt`.
//!
//! With actuators other than muscles (residuals, reserves: [`crate::model::actuators`]) the
//! torque is `ζ = RᵀΦ + D(q) f` with the actuations `f` as states whose rates `ḟ` are
//! controls, so `ζ̇ = ṘᵀΦ + Ḋ f + B_S (dL/dt + u) + D ḟ` and the problem gains one column per
//! actuator ([`ActuatorRates`]):
//!
//! `[B_S  D] (u, ḟ) = b`, `b = ζ̇_req − ṘᵀΦ − Ḋ f − B_S dL/dt`.
//!
//! Every [`Resolver`] turns one such [`InnerProblem`] into a [`Resolution`]: the rates `u`
//! (and `ḟ`) plus diagnostics. Trouble (rank loss, infeasible bounds, solver failure) is a
//! [`ResolveStatus`], never a panic.

pub mod bounds;
pub mod effort;
pub mod pinv;
pub mod qp;

pub use bounds::{rate_bounds, rate_bounds_provisional, BoxKind};
pub use effort::{EffortResolver, EffortSettings};
pub use pinv::{Pinv, PinvSettings};
pub use qp::{QpResolver, QpSettings};

use crate::error::FieldError;
use crate::math::{DMat, DVec};
use crate::model::{Actuators, LimitsPatch, Model, MuscleKinematics, MuscleLimits};
use crate::static_opt::StaticOptCost;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which resolver to use (chosen by data, never by a string matched in several places).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ResolverKind {
    /// Least squares / least norm by the (weighted) pseudoinverse: the paper's baseline.
    #[default]
    Pinv,
    /// Quadratic programme with physiological bounds, solved by clarabel.
    Qp,
    /// The QP steered toward the static-optimisation distribution (effort.md): the same
    /// tracking, forces that do not drift with the path.
    Effort,
}

impl ResolverKind {
    /// All kinds, in comparison order.
    pub const ALL: [ResolverKind; 3] = [ResolverKind::Pinv, ResolverKind::Qp, ResolverKind::Effort];

    /// Whether the resolver honours recruitment terms `c` (the QP resolvers do; the
    /// pseudoinverse has no linear term, so recruitment under it is rejected).
    pub(crate) fn supports_recruitment(self) -> bool {
        !matches!(self, ResolverKind::Pinv)
    }

    /// Short name (`pinv`, `qp`), as on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            ResolverKind::Pinv => "pinv",
            ResolverKind::Qp => "qp",
            ResolverKind::Effort => "effort",
        }
    }
}

impl std::fmt::Display for ResolverKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ResolverKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        ResolverKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown resolver `{s}` (expected one of: pinv, qp, effort)"))
    }
}

/// Resolver section of the problem file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResolverSettings {
    /// Default resolver for `simulate` (overridable by `--resolver`).
    pub kind: ResolverKind,
    /// Per-muscle weights `w_i > 0` in `½ uᵀ W u` ("avoid this muscle"); the key `*` sets
    /// every muscle, a named key overrides it; missing muscles 1.
    pub weights: BTreeMap<String, f64>,
    /// Per-muscle recruitment terms `c_i ≥ 0` in `− cᵀ u` ("recruit this muscle", m/s ·
    /// weight units; `*` as for weights); QP resolvers only (an error under `pinv`);
    /// missing muscles 0.
    pub recruitment: BTreeMap<String, f64>,
    /// Pseudoinverse settings.
    pub pinv: PinvSettings,
    /// Physiological limits of every muscle (QP bounds, initial-force cap, violation counts).
    pub limits: MuscleLimits,
    /// Per-muscle changes of the limits: muscle name (or `*` for every muscle, which a named
    /// entry overrides) → the fields that differ from `limits`.
    pub muscle_limits: BTreeMap<String, LimitsPatch>,
    /// QP settings (back end and tolerances of the `qp` and `effort` resolvers).
    pub qp: QpSettings,
    /// Effort-resolver settings.
    pub effort: EffortSettings,
}

impl ResolverSettings {
    /// Check the settings of every resolver (not the per-muscle maps, which need the model).
    /// Errors give the field relative to `resolver` and the reason.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.pinv.validate().map_err(|e| e.within("pinv"))?;
        self.qp.solver.validate().map_err(|e| e.within("qp.solver"))?;
        self.effort.validate().map_err(|e| e.within("effort"))?;
        self.limits.validate().map_err(|e| e.within("limits"))
    }
}

impl Default for ResolverSettings {
    fn default() -> Self {
        ResolverSettings {
            kind: ResolverKind::Pinv,
            weights: BTreeMap::new(),
            recruitment: BTreeMap::new(),
            pinv: PinvSettings::default(),
            limits: MuscleLimits::default(),
            muscle_limits: BTreeMap::new(),
            qp: QpSettings::default(),
            effort: EffortSettings::default(),
        }
    }
}

/// Per-muscle state the bounds need, at one evaluation.
#[derive(Clone, Debug)]
pub struct MuscleState {
    /// Tendon length `S` (m).
    pub s: DVec,
    /// Force `Φ(S)` (N).
    pub phi: DVec,
    /// `Φ′(S)` (N/m).
    pub phi_slope: DVec,
    /// Contractile length along the line `x = L − S` (m).
    pub l_ce: DVec,
    /// `dL/dt` (m/s).
    pub length_rate: DVec,
}

/// One inner-layer problem `B_S u = b` with the data the bounds need.
#[derive(Clone, Debug)]
pub struct InnerProblem<'a> {
    /// The model (Hill parameters).
    pub model: &'a Model,
    /// `B_S = Rᵀ diag(Φ′)` (n × m, N).
    pub b_s: &'a DMat,
    /// Right-hand side `b` (N·m/s).
    pub b: &'a DVec,
    /// Muscle state.
    pub muscles: &'a MuscleState,
    /// Per-muscle weights `w > 0`.
    pub weights: &'a DVec,
    /// Per-muscle recruitment `c ≥ 0`.
    pub recruitment: &'a DVec,
    /// Physiological limits (per muscle).
    pub limits: &'a [MuscleLimits],
    /// Look-ahead horizon `h` of the tension window (s).
    pub lookahead_s: f64,
    /// Muscle lengths and moment arms at the state (and their rates).
    pub kinematics: &'a MuscleKinematics,
    /// The torque now, `τ = RᵀΦ` (+ `D f` with actuators) (N·m).
    pub torque: &'a DVec,
    /// The static-optimisation cost (the effort resolver's target).
    pub static_opt_cost: StaticOptCost,
    /// Actuators other than muscles (`None`: muscles only): the unknowns are then `(u, ḟ)`.
    pub actuators: Option<ActuatorRates<'a>>,
}

/// The actuators of an inner problem: actuator `j`'s actuation `f_j` (N·m or N) is a state
/// whose rate `ḟ_j` is an unknown next to the muscles' `u`, with the column `d_j(q)` in
/// `[B_S  D] (u, ḟ) = b`. Every resolver weighs a rate as the static-optimisation cost weighs
/// the control `x_j = f_j / F_opt,j`: `½ (ḟ_j / F_opt,j)²` (weight `1/F_opt,j²`, next to the
/// muscles' `½ w_i u_i²`), so a weak reserve (small `F_opt`) is dear and a strong residual
/// cheap. The QP resolvers keep the actuation inside its control window over the look-ahead
/// `h`: `min_control F_opt ≤ f + h ḟ ≤ max_control F_opt`.
#[derive(Clone, Copy, Debug)]
pub struct ActuatorRates<'a> {
    /// The actuators (optimal forces, control bounds), in order.
    pub actuators: &'a Actuators,
    /// `D(q)` (n × k).
    pub map: &'a DMat,
    /// `[B_S  D]` (n × (m + k)): the muscles' columns, then the actuators'.
    pub b_full: &'a DMat,
    /// The weights of `(u, ḟ)`: the muscles' `w`, then `1/F_opt,j²`.
    pub weights: &'a DVec,
    /// The linear terms of `(u, ḟ)`: the muscles' recruitment `c`, then 0.
    pub recruitment: &'a DVec,
    /// The actuations now `f` (N·m or N).
    pub force: &'a DVec,
}

impl ActuatorRates<'_> {
    /// The weight of actuator `j`'s rate: `1/F_opt,j²`.
    pub fn weight(optimal_force: f64) -> f64 {
        1.0 / (optimal_force * optimal_force)
    }
}

/// How an evaluation went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResolveStatus {
    /// `B_S u = b` met (to tolerance) within all bounds.
    Solved,
    /// The equality could not be met (rank loss or bounds): best achievable `u` returned.
    Saturated,
    /// The solver failed; `u` is the fallback named in the message.
    Failed(String),
}

/// The rates and diagnostics of one evaluation.
#[derive(Clone, Debug)]
pub struct Resolution {
    /// CE shortening rates `u` (m/s).
    pub u: DVec,
    /// The actuators' rates `ḟ` (N·m/s or N/s; empty without actuators).
    pub f_rate: DVec,
    /// Outcome.
    pub status: ResolveStatus,
    /// `‖B_S u + D ḟ − b‖₂` (N·m/s).
    pub residual: f64,
    /// Solver iterations (0 for direct methods).
    pub iterations: usize,
}

impl Resolution {
    /// A zero resolution for `m` muscles (a buffer for [`Resolver::resolve_into`]).
    pub fn zeros(m: usize) -> Self {
        Self::sized(m, 0)
    }

    /// A zero resolution for `m` muscles and `k` actuators.
    pub fn sized(m: usize, k: usize) -> Self {
        Resolution {
            u: DVec::zeros(m),
            f_rate: DVec::zeros(k),
            status: ResolveStatus::Solved,
            residual: 0.0,
            iterations: 0,
        }
    }

    /// Split the solution `uf = (u, ḟ)` of the whole problem into `u` and `ḟ`.
    pub(crate) fn set_rates(&mut self, uf: &[f64]) {
        let m = self.u.len();
        self.u.copy_from_slice(&uf[..m]);
        self.f_rate.copy_from_slice(&uf[m..]);
    }
}

/// A redundancy resolver: interchangeable back ends for the inner layer.
pub trait Resolver: Send {
    /// Which kind this is.
    fn kind(&self) -> ResolverKind;
    /// Solve one inner problem into `out` (`out.u` has one entry per muscle, `out.f_rate` one
    /// per actuator). The hot path: implementations avoid heap allocation.
    fn resolve_into(&mut self, p: &InnerProblem, out: &mut Resolution);
    /// Evaluations whose static-optimisation target was infeasible so far (the `effort`
    /// resolver; 0 for the others).
    fn infeasible_targets(&self) -> usize {
        0
    }
    /// Solve one inner problem (allocating convenience form of [`Resolver::resolve_into`]).
    fn resolve(&mut self, p: &InnerProblem) -> Resolution {
        let mut out = Resolution::sized(p.b_s.ncols(), p.actuators.map_or(0, |a| a.actuators.len()));
        self.resolve_into(p, &mut out);
        out
    }
}

/// Build the resolver of the given kind.
pub fn make_resolver(kind: ResolverKind, settings: &ResolverSettings) -> Box<dyn Resolver> {
    match kind {
        ResolverKind::Pinv => Box::new(Pinv::new(settings.pinv.clone())),
        ResolverKind::Qp => Box::new(QpResolver::new(settings.qp.clone())),
        ResolverKind::Effort => Box::new(EffortResolver::new(settings.effort.clone(), settings.qp.clone())),
    }
}
