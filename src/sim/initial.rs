//! Initial state (method.md §4): at rest at `q₀`, with initial muscle forces from static
//! optimisation
//!
//! `minimise Σ (Φ_i/F_max,i)²  subject to  R(q₀)ᵀ Φ = g(q₀),  Φ_min ≤ Φ ≤ Φ_cap`,
//!
//! where the cap is physiological: at rest (`u = 0`, `g = 1`)
//! `Φ_cap = a_max F_max f_L(L_CE) + F_PE(L_CE)` with `L_CE = L(q₀) − Φ⁻¹(Φ)`. The tendon
//! stretch is small, so a few fixed-point passes (evaluating `f_L` at the previous pass's
//! `S`) converge. Then `S₀ = Φ⁻¹(Φ₀)`. With actuators other than muscles their controls join
//! the optimisation (cost `x_j²`, [`crate::static_opt::ActuatorColumns`]) and give the
//! initial actuations `f₀ = x F_opt`.

use crate::error::{Result, SinewError};
use crate::math::DVec;
use crate::model::actuators::ActuatorMap;
use crate::model::{Actuators, Model, MuscleLimits};
use crate::qp::QpBackend;
use crate::static_opt::{ActuatorColumns, StaticOpt, StaticOptCost, StaticOptProblem, StaticOptStatus};
use serde::{Deserialize, Serialize};

/// Default half-width of the random initial posture around the target (deg), as in the
/// paper's experiment (±10° per joint).
pub const DEFAULT_SPREAD_DEG: f64 = 10.0;
/// Default half-width of the random initial posture of a translational coordinate (m):
/// ±1 cm changes the length of a muscle spanning it about as much as ±10° does at a 5 cm
/// moment arm (10° × 0.05 m ≈ 0.9 cm).
pub const DEFAULT_SPREAD_M: f64 = 0.01;

fn default_spread_m() -> f64 {
    DEFAULT_SPREAD_M
}

fn is_default_spread_m(x: &f64) -> bool {
    *x == DEFAULT_SPREAD_M
}

/// How the initial posture is chosen (the model always starts at rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialPosture {
    /// Uniformly within `±spread_deg` of the reference's target per rotational (or coupled)
    /// coordinate and within `±spread_m` per translational one, from the seed.
    RandomAroundTarget {
        /// Half-width of the rotations (deg).
        spread_deg: f64,
        /// Half-width of the translations (m; default [`DEFAULT_SPREAD_M`]).
        #[serde(default = "default_spread_m", skip_serializing_if = "is_default_spread_m")]
        spread_m: f64,
    },
    /// A given posture (deg; m for a translational coordinate, as in an OpenSim file
    /// `inDegrees=yes`).
    Fixed {
        /// Joint positions (deg; m for a translational coordinate).
        q_deg: Vec<f64>,
    },
    /// The reference's own starting posture `q_d(0)` (written `{"type": "reference_start"}`;
    /// a struct variant so that unknown fields are rejected).
    ReferenceStart {},
    /// On the reference: `q(0) = q_d(0)` and `q̇(0) = q̇_d(0)`, with the muscle forces from
    /// static optimisation for the torque the control law asks for there,
    /// `Ψ(0) = M q̈_d(0) + c(q_d, q̇_d) + g(q_d)`, so that the run starts with no error at all
    /// (`e(0) = 0`, `w(0) = 0`). The default of a motion reference: a measured motion is
    /// usually already moving at its first frame (Arm26's IK motion at 8°/s), and starting
    /// it from rest would add a transient that has nothing to do with the method. Written
    /// `{"type": "on_reference"}`.
    OnReference {},
}

impl Default for InitialPosture {
    fn default() -> Self {
        InitialPosture::RandomAroundTarget { spread_deg: DEFAULT_SPREAD_DEG, spread_m: DEFAULT_SPREAD_M }
    }
}

/// The static optimisation cost of the initial state: `force`, whose bounds are the tensions
/// the compliant muscle holds at rest between `a_min` and `a_max` (the tendon stretched by the
/// force itself). OpenSim's `activation` cost takes a rigid tendon instead; its forces, put
/// into the compliant model, can lie below a muscle's passive force (arm26 along its motion:
/// BICshort at a = −0.047 at t = 0 and BIClong at −5.7 by t = 0.002 s).
pub const INITIAL_STATE_COST: StaticOptCost = StaticOptCost::Force;

/// The state the simulation starts from.
#[derive(Clone, Debug)]
pub struct InitialState {
    /// Joint angles (rad).
    pub q: DVec,
    /// Joint velocities (rad/s): zero, or `q̇_d(0)` for [`InitialPosture::OnReference`].
    pub qd: DVec,
    /// Muscle forces from static optimisation (N).
    pub phi: DVec,
    /// Tendon lengths `S₀ = Φ⁻¹(Φ₀)` (m).
    pub s: DVec,
    /// The actuators' initial actuations `f₀` (N·m or N; empty without actuators).
    pub actuator_force: DVec,
}

/// Static optimisation at posture `q` (rad) for the joint torque `torque` (N·m; `None`:
/// gravity `g(q)`, i.e. holding the posture at rest), unweighted, with per-muscle limits and
/// the given cost ([`crate::static_opt`]): the forces (N). `context` names the problem in
/// errors; a torque the muscles cannot produce within their limits is an error.
pub fn static_optimisation(
    model: &Model,
    q: &[f64],
    torque: Option<&[f64]>,
    limits: &[MuscleLimits],
    cost: StaticOptCost,
    context: &str,
) -> Result<DVec> {
    static_optimisation_actuated(model, &Actuators::default(), q, torque, limits, cost, context).map(|(phi, _)| phi)
}

/// [`static_optimisation`] with the actuators `actuators` (their controls join the
/// unknowns): the muscle forces (N) and the actuations `x F_opt` (N·m or N).
pub(crate) fn static_optimisation_actuated(
    model: &Model,
    actuators: &Actuators,
    q: &[f64],
    torque: Option<&[f64]>,
    limits: &[MuscleLimits],
    cost: StaticOptCost,
    context: &str,
) -> Result<(DVec, DVec)> {
    let n = model.dof();
    let m = model.n_muscles();
    let kin = model.muscle_kinematics(q, &vec![0.0; n]);
    let mut map = ActuatorMap::new(n, actuators.len());
    map.update(actuators, &model.tree, &model.tree.frames(q));
    let gravity = model.dynamics(q, &vec![0.0; n]).gravity;
    let tau: &[f64] = torque.unwrap_or(gravity.as_slice());
    let weights = DVec::from_element(m, 1.0);
    let problem = StaticOptProblem {
        model,
        lengths: &kin.length,
        moment_arms: &kin.moment_arms,
        torque: tau,
        contractile: None,
        weights: &weights,
        limits,
        cost,
        actuators: (!actuators.is_empty()).then_some(ActuatorColumns { actuators, map: &map.d }),
    };
    let mut phi = DVec::zeros(m);
    let round = |v: &[f64], s: f64| v.iter().map(|x| (x * s).round() / s).collect::<Vec<_>>();
    let mut solver = StaticOpt::new(QpBackend::ActiveSet);
    match solver.solve(&problem, &mut phi) {
        StaticOptStatus::Solved => Ok((phi, solver.actuator_force().clone())),
        StaticOptStatus::Infeasible { residual } => Err(SinewError::Infeasible {
            context: format!("{context}: static optimisation"),
            reason: format!(
                "q = {} cannot be held within the muscle{} limits: the best forces leave a torque error of {residual:.3} N·m (torque {:?} N·m)",
                model.posture_text(q, 2),
                if actuators.is_empty() { "" } else { " and actuator" },
                round(tau, 1000.0),
            ),
        }),
        StaticOptStatus::Unbounded { muscle, force_min_n, cap_n } => Err(SinewError::Infeasible {
            context: format!("{context}: static optimisation"),
            reason: format!(
                "muscle {} cannot even reach its minimum force {force_min_n:.1} N at q = {} (cap {cap_n:.1} N)",
                model.muscles[muscle].name,
                model.posture_text(q, 2),
            ),
        }),
        StaticOptStatus::Failed(reason) => {
            Err(SinewError::Infeasible { context: format!("{context}: static optimisation"), reason })
        }
    }
}

impl InitialState {
    /// Rest at `q` with forces from static optimisation (holding `q` against gravity).
    pub fn at_rest(model: &Model, q: DVec, limits: &[MuscleLimits], context: &str) -> Result<Self> {
        let none = Actuators::default();
        Self::at_rest_with_loads(model, &none, q, &crate::model::loads::Loads::default(), limits, context)
    }

    /// Rest at `q` under external loads, with the actuators `actuators`: the muscles and
    /// actuators hold `R(q₀)ᵀ Φ + D(q₀) f = g(q₀) − τ_ext(0, q₀, 0)` for the loads the
    /// controller knows (an unknown load is a surprise to it, so they hold `g(q₀)` only).
    pub fn at_rest_with_loads(
        model: &Model,
        actuators: &Actuators,
        q: DVec,
        loads: &crate::model::loads::Loads,
        limits: &[MuscleLimits],
        context: &str,
    ) -> Result<Self> {
        let n = q.len();
        let torque = if loads.any_known() {
            let mut w = crate::model::loads::LoadWorkspace::new(loads, n);
            let zero = vec![0.0; n];
            loads.evaluate_into(&model.tree, &model.tree.frames(q.as_slice()), 0.0, &zero, &mut w);
            Some(model.dynamics(q.as_slice(), &zero).gravity - &w.known)
        } else {
            None
        };
        Self::with_torque(model, actuators, q, None, torque.as_ref().map(|t| t.as_slice()), limits, context)
    }

    /// At `q` moving at `qd` (`None`: at rest) with forces from static optimisation for the
    /// torque `torque` (N·m; `None`: gravity, holding `q`) over the muscles and the actuators
    /// `actuators`, as [`InitialPosture::OnReference`] uses it with `Ψ(0)`.
    ///
    /// The forces are those of [`INITIAL_STATE_COST`] whatever the problem's
    /// `static_opt.cost`: the state must be one the compliant muscles hold with activations
    /// in `[a_min, a_max]`.
    pub(crate) fn with_torque(
        model: &Model,
        actuators: &Actuators,
        q: DVec,
        qd: Option<DVec>,
        torque: Option<&[f64]>,
        limits: &[MuscleLimits],
        context: &str,
    ) -> Result<Self> {
        let (phi, actuator_force) =
            static_optimisation_actuated(model, actuators, q.as_slice(), torque, limits, INITIAL_STATE_COST, context)
                .map_err(|e| match e {
                SinewError::Infeasible { context: c, reason } => {
                    SinewError::Infeasible { context: c.replace("static optimisation", "initial posture"), reason }
                }
                e => e,
            })?;
        let s = DVec::from_iterator(
            model.n_muscles(),
            model.muscles.iter().zip(phi.iter()).map(|(mu, f)| mu.hill.tendon_length(*f)),
        );
        Ok(InitialState { qd: qd.unwrap_or_else(|| DVec::zeros(q.len())), q, phi, s, actuator_force })
    }
}
