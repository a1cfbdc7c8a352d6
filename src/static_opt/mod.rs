//! Static optimisation: the muscle forces that produce a given joint torque at a posture
//! with the least effort, the field's reference distribution (OpenSim's StaticOptimization).
//!
//! With normalised forces `y_i = Φ_i / F_max,i`:
//!
//! `minimise Σ w_i e_i(y_i)²  subject to  Σ_i R_ij F_max,i y_i = τ_j,  lo_i ≤ y_i ≤ hi_i`,
//!
//! where the effort `e_i` is, by [`StaticOptCost`]:
//! * `force`: `e_i = y_i = Φ_i/F_max,i` (method.md §4, the initial state of the paper's
//!   experiment; the `authors` family keeps this definition so that the paper's experiment
//!   is unchanged);
//! * `activation`: `e_i = a_i`, OpenSim's `StaticOptimization` (activation exponent 2,
//!   `use_muscle_physiology` true), see [OpenSim's definition](#opensims-definition-activation-cost).
//!
//! For the `force` cost the bounds are physiological: `lo_i` from `force_min_frac` and the
//! force the muscle holds at rest with `a_min` (with the family's minimum activation; at
//! `a_min = 0` its passive force, below which the fibre would need a negative activation),
//! `hi_i` from `force_max_frac` and the force the muscle can hold at rest with `a_max`
//! (`model::HillMuscle::force_cap`).
//! Both depend on the contractile length `x_i = L_i − S_i`: given (the current state, as the
//! effort resolver uses it), or consistent with the forces themselves (`S_i = Φ⁻¹(Φ_i)`, a
//! few fixed-point passes; the tendon stretches by at most a few per cent), as for the
//! initial state and the reports. The QP is diagonal and tiny (m variables, n equalities):
//! the warm-started active set solves it, with clarabel as fallback.
//!
//! ## OpenSim's definition (`activation` cost)
//!
//! OpenSim 4.6 `StaticOptimization::record` → `StaticOptimizationTarget` (opensim-core,
//! `OpenSim/Analyses/StaticOptimizationTarget.cpp`) solves, at every frame,
//!
//! `minimise Σ_i w_i a_i²  subject to  Σ_i R_ij S_i a_i = τ_j,  a_min,i ≤ a_i ≤ a_max,i`
//!
//! with `τ = M(q) q̈ + c(q, q̇) + g(q)` (inverse dynamics; OpenSim states it as the
//! accelerations the overridden actuators produce, which is the same linear constraint) and
//! the strength per unit activation `S_i` of `prepareToOptimize`,
//! `Muscle::calcInextensibleTendonActiveFiberForce(s, 1)`:
//!
//! * inextensible tendon at its slack length: the fibre along the line is
//!   `x_i = L_i(q) − L_slack,i`, its rate `ẋ_i = L̇_i = −R_iᵀ q̇` (so the shortening rate is
//!   `u_i = −L̇_i`), the fibre length `L_M = √(x² + h²)` with constant thickness
//!   `h = L_opt sin α_opt`, `cos α = x / L_M` and fibre velocity `v_M = L̇ cos α`
//!   (`MuscleFixedWidthPennationModel::calcFiberLength` / `calcFiberVelocity`);
//! * `S_i = F_max f_L(l̃) f_V(ṽ) cos α` ([`rigid_tendon_strength`]); for Thelen 2003 `f_V`
//!   is taken at full activation (`Thelen2003Muscle::calcActiveFiberForceAlongTendon` with
//!   activation 1); for De Groote–Fregly 2016 OpenSim returns the active fibre force *along
//!   the fibre*, `S_i = F_max f_L f_V` without `cos α`
//!   (`DeGrooteFregly2016Muscle::calcInextensibleTendonActiveFiberForce` returns
//!   `mdi.activeFiberForce`), and sinew matches that; OpenSim's
//!   `Millard2012EquilibriumMuscle` does the same (its SO strengths equal `F_max f_L f_V`
//!   along the fibre: checked against OpenSim 4.6 by `tools/crosscheck/opensim_static_opt.py`);
//! * the force is `F_i = a_i S_i`. **Passive fibre force does not enter**: every muscle's
//!   actuation is overridden (`ScalarActuator::overrideActuation` in
//!   `StaticOptimization::begin`, `setOverrideActuation(s, a_i S_i)` in
//!   `StaticOptimizationTarget::computeAcceleration`), so the tension OpenSim applies along
//!   the path is exactly `a_i S_i`; the passive element is neither added to the joint torques
//!   nor subtracted from τ. The same holds for the force OpenSim reports
//!   (`_StaticOptimization_force.sto`, the override value);
//! * bounds: OpenSim uses each actuator's `min_control`/`max_control`; a `Thelen2003Muscle`
//!   sets `min_control = minimum_activation` (0.01). sinew uses
//!   `max(a_min, minimum_activation)` and `a_max` of the muscle's limits (`resolver.limits`);
//!   the force window `force_min_frac`/`force_max_frac` is not part of OpenSim's problem and
//!   is not applied;
//! * weights: OpenSim's cost is unweighted; [`FrameProblem::weights`] lets a caller add them.
//!
//! The per-frame solver ([`StaticOpt::solve_frame`]) allocates nothing after its first call
//! and is warm-started by the active set's previous working set (a motion's frames change
//! little). A torque the box cannot produce is an outcome, not an error:
//! [`StaticOptStatus::Infeasible`] with the best achievable (elastic) activations and the
//! torque residual.

pub mod along;

/// Bisection steps of [`rest_floor`] (to round-off; this only bounds the loop).
const REST_FLOOR_ITER: usize = 200;

/// The least tension (N) a muscle of path length `length` holds at rest with activation
/// `a_min` (at `a_min = 0` its passive force): the root of
/// `Φ = force_cap(length − Φ⁻¹(Φ), a_min)`, where the contractile length is the one the
/// tension itself leaves (the tendon stretches with it). The left side grows with `Φ` and the
/// passive part of the right side falls (a longer tendon leaves a shorter fibre), so the root
/// is bracketed by `[0, force_cap(length − L_slack, a_min)]` (widened if the active part
/// rises); bisection returns the upper end, where `Φ ≥ force_cap`.
fn rest_floor(h: &crate::model::HillMuscle, a_min: f64, length: f64) -> f64 {
    let g = |phi: f64| phi - h.force_cap(length - h.tendon_length(phi), a_min);
    let mut hi = h.force_cap(length - h.l_slack, a_min).max(0.0);
    if hi <= 0.0 {
        return 0.0;
    }
    let mut lo = 0.0;
    for _ in 0..REST_FLOOR_ITER {
        if g(hi) >= 0.0 {
            break;
        }
        (lo, hi) = (hi, 2.0 * hi);
    }
    for _ in 0..REST_FLOOR_ITER {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if g(mid) >= 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

use crate::math::{DMat, DVec};
use crate::model::{Actuators, CurveFamily, HillMuscle, Model, MuscleLimits};
use crate::qp::{BoxEqQp, QpSettings, QpSolution, QpStatus};
use crate::qp::{QpBackend, QpBackends};
use serde::{Deserialize, Serialize};

/// Fixed-point passes for contractile lengths consistent with the forces (tendon stretch is
/// ≤ a few % of `L_slack`, so the passes converge fast).
pub const CAP_PASSES: usize = 4;

/// What static optimisation minimises (problem file: `static_optimization.cost`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StaticOptCost {
    /// `Σ (Φ/F_max)²` (default: the paper's initial state).
    #[default]
    Force,
    /// `Σ a²` with `F = a S`, OpenSim's StaticOptimization (activation exponent 2, rigid
    /// tendon, passive force not included; see the module docs). At a posture (initial
    /// state, reports) the muscles are at rest (`L̇ = 0`).
    Activation,
}

/// The `static_optimization` section of the problem file: the one setting used by the
/// reports (`static_opt_force_n`, `force_distance_from_static_opt`) and the effort resolver's
/// target (the initial state always uses [`crate::sim::INITIAL_STATE_COST`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct StaticOptSettings {
    /// The cost (default `force`).
    pub cost: StaticOptCost,
}

/// One static-optimisation problem at a posture.
pub struct StaticOptProblem<'a> {
    /// The model (muscle parameters and curves).
    pub model: &'a Model,
    /// Muscle-tendon lengths `L(q)` (m).
    pub lengths: &'a DVec,
    /// Moment arms `R(q)` (m × n, m).
    pub moment_arms: &'a DMat,
    /// The joint torque to produce (N·m, length n).
    pub torque: &'a [f64],
    /// Contractile lengths `x = L − S` to evaluate the curves at; `None`: consistent with the
    /// forces (fixed-point passes). Used by the `force` cost only: OpenSim's `activation`
    /// cost takes the tendon at its slack length.
    pub contractile: Option<&'a DVec>,
    /// Per-muscle weights `w_i > 0`.
    pub weights: &'a DVec,
    /// Per-muscle limits.
    pub limits: &'a [MuscleLimits],
    /// The cost.
    pub cost: StaticOptCost,
    /// Actuators other than muscles (`None`: muscles only): their controls are unknowns too,
    /// costing `x_j²` next to the muscles' `w_i e_i²` (OpenSim's cost is over all actuators).
    pub actuators: Option<ActuatorColumns<'a>>,
}

/// The actuators of a static optimisation at one posture (OpenSim's `CoordinateActuator`,
/// `PointActuator`, `TorqueActuator`: [`crate::model::actuators`]): actuator `j` adds the
/// generalized force `d_j(q) x_j F_opt,j` with its control `x_j` in
/// `[min_control, max_control]`, and `x_j²` to the cost (unweighted, as OpenSim's
/// `StaticOptimizationTarget`: a small `optimal_force` makes an actuator dear, so a reserve
/// only fills in what the muscles cannot do).
#[derive(Clone, Copy, Debug)]
pub struct ActuatorColumns<'a> {
    /// The actuators (optimal forces, control bounds), in order.
    pub actuators: &'a Actuators,
    /// Their generalized-force map `D(q)` at the posture (n × k; [`crate::model::actuators::ActuatorMap`]).
    pub map: &'a DMat,
}

impl ActuatorColumns<'_> {
    /// Number of actuators `k`.
    pub fn len(&self) -> usize {
        self.actuators.len()
    }

    /// No actuators.
    pub fn is_empty(&self) -> bool {
        self.actuators.is_empty()
    }
}

/// How a static optimisation went.
#[derive(Clone, Debug, PartialEq)]
pub enum StaticOptStatus {
    /// The torque is produced within the bounds.
    Solved,
    /// The torque cannot be produced within the bounds: the forces are the best achievable
    /// (elastic) ones, leaving `residual` (N·m).
    Infeasible {
        /// `‖Rᵀ Φ − τ‖₂` (N·m).
        residual: f64,
    },
    /// A bound cannot be met at all (e.g. the cap is below the minimum force).
    Unbounded {
        /// The muscle.
        muscle: usize,
        /// Its minimum force (N).
        force_min_n: f64,
        /// Its cap (N).
        cap_n: f64,
    },
    /// The solver failed.
    Failed(String),
}

/// The strength per unit activation `S` (N) of muscle `h` under OpenSim's static
/// optimisation at path length `length_m` (m) and lengthening rate `length_rate_m_s` (m/s):
/// the active fibre force at activation 1 with the tendon inextensible at its slack length,
/// `S = F_max f_L(l̃) f_V(ṽ) cos α` at `x = L − L_slack`, `u = −L̇` (for De Groote–Fregly
/// 2016 and Millard 2012 without `cos α`, as OpenSim computes it; see the module docs). Zero when the fibre
/// has no length along the line (`L ≤ L_slack`, where OpenSim's pennation model has no
/// valid fibre either), never negative.
pub fn rigid_tendon_strength(h: &HillMuscle, length_m: f64, length_rate_m_s: f64) -> f64 {
    let x = length_m - h.l_slack;
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    let along_fibre = h.f_max * h.force_length(x) * h.force_velocity(-length_rate_m_s, x);
    let s = match h.family() {
        CurveFamily::DeGroote2016 | CurveFamily::Millard2012 => along_fibre,
        _ => along_fibre * h.cos_pennation(x),
    };
    if s.is_finite() {
        s.max(0.0)
    } else {
        0.0
    }
}

/// A muscle's fibre in the rigid-tendon state of static optimisation (the tendon
/// inextensible at its slack length, as [`rigid_tendon_strength`]): what a metabolic model
/// reads of the muscle at a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidTendonFibre {
    /// Fibre length `L_M` (m) at `x = L − L_slack` (`HillMuscle::fibre_length`).
    pub fibre_length_m: f64,
    /// Fibre velocity `v_M = L̇ cos α` (m/s, negative when shortening).
    pub fibre_velocity_m_per_s: f64,
    /// Active force–length factor `f_L`.
    pub force_length: f64,
    /// Force–velocity factor `f_V` (Thelen 2003: at full activation, as the strength).
    pub force_velocity: f64,
    /// Passive fibre force along the fibre (N): the parallel element `F_PE(l̃)` plus the
    /// fibre damping `β ṽ F_max` where the family has it (Millard's `getPassiveFiberForce`).
    pub passive_force_n: f64,
}

impl RigidTendonFibre {
    /// The active fibre force at activation `a` (N, along the fibre): `a F_max f_L f_V`, so
    /// that the static optimisation's force `a S` is this force along the tendon (times
    /// `cos α` for the families whose strength includes it).
    pub fn active_force_n(&self, h: &HillMuscle, a: f64) -> f64 {
        a * h.f_max * self.force_length * self.force_velocity
    }
}

/// The rigid-tendon fibre of muscle `h` at path length `length_m` (m) and lengthening rate
/// `length_rate_m_s` (m/s): `x = L − L_slack`, `L_M` and `v_M = L̇ cos α` from the constant
/// thickness, `f_L(l̃)`, `f_V(ṽ)` with `u = −L̇`, and the passive force. Where the fibre
/// has no length along the line (`L ≤ L_slack`) it carries no force: `f_L = 0`, `f_V = 1`,
/// no passive force, at the length and velocity of `x = 0`.
pub fn rigid_tendon_fibre(h: &HillMuscle, length_m: f64, length_rate_m_s: f64) -> RigidTendonFibre {
    let x = length_m - h.l_slack;
    if x.is_nan() || x <= 0.0 {
        return RigidTendonFibre {
            fibre_length_m: h.fibre_length(0.0),
            fibre_velocity_m_per_s: length_rate_m_s * h.cos_pennation(0.0),
            force_length: 0.0,
            force_velocity: 1.0,
            passive_force_n: 0.0,
        };
    }
    let [fibre_length_m, cos, force_length, force_velocity, parallel_n] = h.fibre_at(x, length_rate_m_s);
    let v = length_rate_m_s * cos;
    RigidTendonFibre {
        fibre_length_m,
        fibre_velocity_m_per_s: v,
        force_length,
        force_velocity,
        passive_force_n: parallel_n + h.fibre_damping() * v / h.v_max * h.f_max,
    }
}

/// One frame of OpenSim's static optimisation (module docs): the state enters through the
/// muscle kinematics, the joint torque through `torque` (inverse dynamics of the motion, or
/// `c + g` to hold a state).
pub struct FrameProblem<'a> {
    /// The model (muscle parameters and curves).
    pub model: &'a Model,
    /// Muscle-tendon lengths `L(q)` (m).
    pub lengths: &'a DVec,
    /// Their rates `L̇ = −R q̇` (m/s).
    pub length_rates: &'a DVec,
    /// Moment arms `R(q)` (m × n, m).
    pub moment_arms: &'a DMat,
    /// The joint torque `τ` the muscles must produce (N·m, length n).
    pub torque: &'a [f64],
    /// Per-muscle limits (`a_min`, `a_max` are used, with the family's minimum activation).
    pub limits: &'a [MuscleLimits],
    /// Per-muscle weights `w_i > 0` of `Σ w_i a_i²`; `None`: all 1 (OpenSim).
    pub weights: Option<&'a DVec>,
    /// Actuators other than muscles (`None`: muscles only, as OpenSim without residual or
    /// reserve actuators); see [`ActuatorColumns`].
    pub actuators: Option<ActuatorColumns<'a>>,
    /// OpenSim's `activation_exponent` and `use_muscle_physiology`.
    pub options: FrameOptions,
}

/// The options of OpenSim's StaticOptimization that change a frame's problem.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameOptions {
    /// `p` of the cost `Σ wᵢ |xᵢ|^p` over every activation and control (OpenSim's
    /// `activation_exponent`, default 2; > 1). For `p ≠ 2` the frame is solved by Newton passes
    /// on the QP ([`StaticOpt::solve_frame`]).
    pub activation_exponent: f64,
    /// OpenSim's `use_muscle_physiology` (default true): the strength per unit activation is
    /// the rigid-tendon active fibre force [`rigid_tendon_strength`]; `false` takes
    /// `max_isometric_force` alone (no force–length–velocity, no pennation), as OpenSim's
    /// `StaticOptimizationTarget::prepareToOptimize` does.
    pub use_muscle_physiology: bool,
}

impl Default for FrameOptions {
    fn default() -> Self {
        FrameOptions { activation_exponent: 2.0, use_muscle_physiology: true }
    }
}

impl FrameOptions {
    /// The exponent must be finite and above 1 (the cost is then strictly convex).
    pub fn validate(&self) -> Result<(), crate::error::FieldError> {
        let p = self.activation_exponent;
        if !p.is_finite() || p <= 1.0 {
            return Err(crate::error::FieldError::new(
                "activation_exponent",
                format!("{p} must be a finite number above 1 (2 is OpenSim's default: Σ a²)"),
            ));
        }
        Ok(())
    }
}

/// Newton passes at most per frame for an activation exponent other than 2.
pub const EXPONENT_PASSES: usize = 60;
/// A pass that moves no unknown by more than this (relative to the largest) ends them.
pub const EXPONENT_STEP_TOL: f64 = 1e-12;
/// The curvature `p (p − 1) |x|^(p−2)` of a pass is taken at `max(|x|, this)`, so that it
/// stays finite and positive at `x = 0` (the step then only converges more slowly there).
pub const EXPONENT_CURVATURE_FLOOR: f64 = 1e-4;

/// The result of one frame: activations, forces and strengths per muscle and the outcome.
/// Reused between frames (its vectors keep their length).
#[derive(Clone, Debug)]
pub struct FrameSolution {
    /// Activations `a_i` (dimensionless).
    pub activation: DVec,
    /// Forces along the path `F_i = a_i S_i` (N).
    pub force: DVec,
    /// Strengths per unit activation `S_i` (N), [`rigid_tendon_strength`].
    pub strength: DVec,
    /// How the frame went.
    pub status: StaticOptStatus,
    /// `‖Σ_i R_i F_i − τ‖₂` (N·m) at the returned forces.
    pub residual_n_m: f64,
    /// QP iterations (warm-started frames need few).
    pub iterations: usize,
    /// The actuators' controls `x_j` (empty without actuators).
    pub actuator_control: DVec,
    /// Their actuations `x_j F_opt,j` (N·m or N; empty without actuators).
    pub actuator_force: DVec,
    /// Their generalized force per coordinate `D(q) f` (N·m or N; empty without actuators).
    pub actuator_torque: DVec,
}

impl Default for FrameSolution {
    fn default() -> Self {
        FrameSolution {
            activation: DVec::zeros(0),
            force: DVec::zeros(0),
            strength: DVec::zeros(0),
            status: StaticOptStatus::Solved,
            residual_n_m: 0.0,
            iterations: 0,
            actuator_control: DVec::zeros(0),
            actuator_force: DVec::zeros(0),
            actuator_torque: DVec::zeros(0),
        }
    }
}

impl FrameSolution {
    /// An empty solution for `m` muscles.
    pub fn new(m: usize) -> Self {
        FrameSolution {
            activation: DVec::zeros(m),
            force: DVec::zeros(m),
            strength: DVec::zeros(m),
            ..FrameSolution::default()
        }
    }
}

/// A reusable static-optimisation solver (buffers and warm start kept between calls).
#[derive(Default)]
pub struct StaticOpt {
    qp: QpBackends,
    sol: Option<QpSolution>,
    w: Vec<f64>,
    c: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    bm: DMat,
    x: DVec,
    settings: QpSettings,
    /// Zero length rates (the muscles at rest) for the `activation` cost at a posture.
    rest: DVec,
    /// The per-frame solution the `activation` cost at a posture is solved into.
    frame: FrameSolution,
    /// The actuations of the last [`StaticOpt::solve`] (N·m or N, one per actuator).
    actuator_force: DVec,
}

/// The QP's unknowns: `m` muscle variables, then one control per actuator.
fn unknowns(m: usize, act: Option<ActuatorColumns>) -> usize {
    m + act.map_or(0, |a| a.len())
}

impl StaticOpt {
    /// A solver using `backend` (the active set falls back to clarabel).
    pub fn new(backend: QpBackend) -> Self {
        StaticOpt { qp: QpBackends::new(backend), ..StaticOpt::default() }
    }

    /// The activations of the last [`StaticOpt::solve`] with the `activation` cost (empty
    /// before one).
    pub fn activation(&self) -> &DVec {
        &self.frame.activation
    }

    /// The actuations `x_j F_opt,j` (N·m or N) of the last [`StaticOpt::solve`], one per
    /// actuator of its problem (empty without actuators).
    pub fn actuator_force(&self) -> &DVec {
        &self.actuator_force
    }

    /// The actuators' columns of the QP after the `m` muscle columns: `B_:,m+j = d_j F_opt,j`,
    /// the control bounds, weight 2 (the cost `x_j²`) and no linear term.
    fn push_actuators(&mut self, m: usize, act: Option<ActuatorColumns>) {
        let Some(act) = act else { return };
        let n = self.bm.nrows();
        for (j, a) in act.actuators.items.iter().enumerate() {
            for i in 0..n {
                self.bm[(i, m + j)] = act.map[(i, j)] * a.optimal_force;
            }
            self.lo.push(a.min_control);
            self.hi.push(a.max_control);
            self.w.push(2.0);
            self.c.push(0.0);
        }
    }

    /// Newton passes for the cost `Σ sᵢ |xᵢ|^p` (`sᵢ` = half the quadratic weights the frame set,
    /// i.e. each muscle's weight and 1 per actuator) from the `p = 2` solution in `self.sol`:
    /// each pass solves the QP of the cost's second-order model at the iterate (curvature
    /// `sᵢ p (p−1) |xᵢ|^(p−2)`, floored at [`EXPONENT_CURVATURE_FLOOR`]) under the same
    /// constraints, then backtracks along the step until the cost falls (every point between
    /// two feasible iterates is feasible: the constraints are linear). Stops when a step moves
    /// nothing by more than [`EXPONENT_STEP_TOL`], after [`EXPONENT_PASSES`], or when a pass's
    /// QP fails (keeping the last iterate).
    fn exponent_passes(&mut self, exponent: f64, torque: &[f64]) {
        let k = self.w.len();
        let scale: Vec<f64> = self.w.iter().map(|w| 0.5 * w).collect();
        let cost = |x: &DVec| x.iter().zip(&scale).map(|(xi, si)| si * xi.abs().powf(exponent)).sum::<f64>();
        let Some(sol) = self.sol.as_mut() else { return };
        let mut x = sol.u.clone();
        let mut iterations = sol.iterations;
        for _ in 0..EXPONENT_PASSES {
            for i in 0..k {
                let a = x[i].abs();
                let h = scale[i] * exponent * (exponent - 1.0) * a.max(EXPONENT_CURVATURE_FLOOR).powf(exponent - 2.0);
                let g = scale[i] * exponent * a.powf(exponent - 1.0) * x[i].signum();
                self.w[i] = h;
                self.c[i] = g - h * x[i];
            }
            let qp = BoxEqQp { w: &self.w, c: &self.c, b_mat: &self.bm, b: torque, lo: &self.lo, hi: &self.hi };
            let sol = self.sol.as_mut().expect("set by the first solve");
            self.qp.solve_into(&qp, &self.settings, sol);
            iterations += sol.iterations;
            if sol.status != QpStatus::Solved || sol.u.iter().any(|v| !v.is_finite()) {
                break;
            }
            let d = &sol.u - &x;
            let (f0, slope) = (cost(&x), (0..k).map(|i| (self.c[i] + self.w[i] * x[i]) * d[i]).sum::<f64>());
            let mut t = 1.0;
            let mut next = &x + &d;
            while cost(&next) > f0 + 1e-4 * t * slope && t > 1e-8 {
                t *= 0.5;
                next = &x + &d * t;
            }
            let moved = (&next - &x).amax();
            x = next;
            if moved <= EXPONENT_STEP_TOL * (1.0 + x.amax()) {
                break;
            }
        }
        let sol = self.sol.as_mut().expect("set by the first solve");
        sol.u.copy_from(&x);
        sol.iterations = iterations;
        sol.status = QpStatus::Solved;
    }

    /// The shape of the buffers for `n` coordinates, `m` muscles and `k` QP unknowns.
    fn size(&mut self, n: usize, m: usize, k: usize) {
        if self.bm.shape() != (n, k) {
            self.bm = DMat::zeros(n, k);
            self.x = DVec::zeros(m);
        }
    }

    /// Solve `p`, writing the forces (N) into `phi` (length m; also the start of the
    /// fixed-point passes when `p.contractile` is `None`... it is reset to zero there) and the
    /// actuations into [`StaticOpt::actuator_force`].
    pub fn solve(&mut self, p: &StaticOptProblem, phi: &mut DVec) -> StaticOptStatus {
        let model = p.model;
        let (n, m) = (model.dof(), model.n_muscles());
        let k = unknowns(m, p.actuators);
        if self.actuator_force.len() != k - m {
            self.actuator_force = DVec::zeros(k - m);
        }
        if p.cost == StaticOptCost::Activation {
            // OpenSim's definition depends on L(q) and L̇ only (rigid tendon): at rest.
            if self.rest.len() != m {
                self.rest = DVec::zeros(m);
            }
            let rest = std::mem::take(&mut self.rest);
            let mut frame = std::mem::take(&mut self.frame);
            let fp = FrameProblem {
                model,
                lengths: p.lengths,
                length_rates: &rest,
                moment_arms: p.moment_arms,
                torque: p.torque,
                limits: p.limits,
                weights: Some(p.weights),
                actuators: p.actuators,
                options: FrameOptions::default(),
            };
            self.solve_frame(&fp, &mut frame);
            phi.copy_from(&frame.force);
            if k > m {
                self.actuator_force.copy_from(&frame.actuator_force);
            }
            let status = frame.status.clone();
            self.rest = rest;
            self.frame = frame;
            return status;
        }
        self.size(n, m, k);
        for (j, mu) in model.muscles.iter().enumerate() {
            for i in 0..n {
                self.bm[(i, j)] = p.moment_arms[(j, i)] * mu.hill.f_max;
            }
        }
        let passes = if p.contractile.is_some() { 1 } else { CAP_PASSES };
        if p.contractile.is_none() {
            phi.fill(0.0);
        }
        let mut status = StaticOptStatus::Solved;
        for _ in 0..passes {
            self.w.clear();
            self.c.clear();
            self.lo.clear();
            self.hi.clear();
            for (j, mu) in model.muscles.iter().enumerate() {
                let h = &mu.hill;
                let x = match p.contractile {
                    Some(x) => x[j],
                    None => p.lengths[j] - h.tendon_length(phi[j]),
                };
                self.x[j] = x;
                let lim = &p.limits[j];
                let cap = h.force_cap(x, lim.a_max) / h.f_max;
                let a_min = lim.a_min.max(h.minimum_activation());
                let floor = match p.contractile {
                    Some(_) => h.force_cap(x, a_min),
                    None => rest_floor(h, a_min, p.lengths[j]),
                } / h.f_max;
                let lo = lim.force_min_frac.max(floor);
                let hi = cap.min(lim.force_max_frac);
                if hi < lo {
                    return StaticOptStatus::Unbounded { muscle: j, force_min_n: lo * h.f_max, cap_n: hi * h.f_max };
                }
                self.lo.push(lo);
                self.hi.push(hi);
                self.w.push(2.0 * p.weights[j]);
                self.c.push(0.0);
            }
            self.push_actuators(m, p.actuators);
            let qp = BoxEqQp { w: &self.w, c: &self.c, b_mat: &self.bm, b: p.torque, lo: &self.lo, hi: &self.hi };
            let sol = self.sol.get_or_insert_with(|| QpSolution {
                u: DVec::zeros(k),
                status: QpStatus::Solved,
                residual: 0.0,
                objective: 0.0,
                iterations: 0,
            });
            self.qp.solve_into(&qp, &self.settings, sol);
            status = match &sol.status {
                QpStatus::Solved => StaticOptStatus::Solved,
                QpStatus::Saturated => StaticOptStatus::Infeasible { residual: sol.residual },
                QpStatus::Failed { reason } => return StaticOptStatus::Failed(reason.clone()),
            };
            for (j, mu) in model.muscles.iter().enumerate() {
                phi[j] = sol.u[j] * mu.hill.f_max;
            }
            if let Some(act) = p.actuators {
                for (j, a) in act.actuators.items.iter().enumerate() {
                    self.actuator_force[j] = a.force_at(sol.u[m + j]);
                }
            }
        }
        status
    }

    /// One frame of OpenSim's static optimisation (module docs) into `out` (resized to the
    /// model's muscles and the actuators if needed; after that no allocation). The QP is in
    /// the activations and the actuator controls `x`:
    /// `min ½ (a, x)ᵀ (2 diag(w, 1)) (a, x)  s.t.  B a + Σ_j d_j F_opt,j x_j = τ,  bounds`
    /// with `B_ji = R_ij S_i`.
    pub fn solve_frame(&mut self, p: &FrameProblem, out: &mut FrameSolution) {
        let model = p.model;
        let (n, m) = (model.dof(), model.n_muscles());
        let k = unknowns(m, p.actuators);
        self.size(n, m, k);
        if out.activation.len() != m || out.force.len() != m || out.strength.len() != m {
            *out = FrameSolution::new(m);
        }
        let (na, nt) = if k > m { (k - m, n) } else { (0, 0) };
        if out.actuator_control.len() != na || out.actuator_torque.len() != nt {
            out.actuator_control = DVec::zeros(na);
            out.actuator_force = DVec::zeros(na);
            out.actuator_torque = DVec::zeros(nt);
        }
        self.w.clear();
        self.c.clear();
        self.lo.clear();
        self.hi.clear();
        for (j, mu) in model.muscles.iter().enumerate() {
            let h = &mu.hill;
            let s = if p.options.use_muscle_physiology {
                rigid_tendon_strength(h, p.lengths[j], p.length_rates[j])
            } else {
                h.f_max
            };
            out.strength[j] = s;
            for i in 0..n {
                self.bm[(i, j)] = p.moment_arms[(j, i)] * s;
            }
            let lim = &p.limits[j];
            let lo = lim.a_min.max(h.minimum_activation());
            let hi = lim.a_max;
            if hi < lo {
                out.activation.fill(f64::NAN);
                out.force.fill(f64::NAN);
                out.actuator_control.fill(f64::NAN);
                out.actuator_force.fill(f64::NAN);
                out.actuator_torque.fill(f64::NAN);
                out.residual_n_m = f64::NAN;
                out.iterations = 0;
                out.status = StaticOptStatus::Unbounded { muscle: j, force_min_n: lo * s, cap_n: hi * s };
                return;
            }
            self.lo.push(lo);
            self.hi.push(hi);
            self.w.push(2.0 * p.weights.map_or(1.0, |w| w[j]));
            self.c.push(0.0);
        }
        self.push_actuators(m, p.actuators);
        let qp = BoxEqQp { w: &self.w, c: &self.c, b_mat: &self.bm, b: p.torque, lo: &self.lo, hi: &self.hi };
        let sol = self.sol.get_or_insert_with(|| QpSolution {
            u: DVec::zeros(k),
            status: QpStatus::Solved,
            residual: 0.0,
            objective: 0.0,
            iterations: 0,
        });
        self.qp.solve_into(&qp, &self.settings, sol);
        let exponent = p.options.activation_exponent;
        if exponent != 2.0 && sol.status == QpStatus::Solved {
            self.exponent_passes(exponent, p.torque);
        }
        let sol = self.sol.as_mut().expect("solved above");
        out.iterations = sol.iterations;
        out.status = match &sol.status {
            QpStatus::Solved => StaticOptStatus::Solved,
            QpStatus::Saturated => StaticOptStatus::Infeasible { residual: sol.residual },
            QpStatus::Failed { reason } => StaticOptStatus::Failed(reason.clone()),
        };
        let ok = sol.u.len() == k && sol.u.iter().all(|a| a.is_finite());
        for j in 0..m {
            let a = if ok { sol.u[j] } else { f64::NAN };
            out.activation[j] = a;
            out.force[j] = a * out.strength[j];
        }
        if let Some(act) = p.actuators {
            for (j, a) in act.actuators.items.iter().enumerate() {
                let x = if ok { sol.u[m + j] } else { f64::NAN };
                out.actuator_control[j] = x;
                out.actuator_force[j] = a.force_at(x);
            }
            out.actuator_torque.gemv(1.0, act.map, &out.actuator_force, 0.0);
        }
        let mut r2 = 0.0;
        for i in 0..n {
            let actuated = if nt > 0 { out.actuator_torque[i] } else { 0.0 };
            let r = (0..m).map(|j| self.bm[(i, j)] * out.activation[j]).sum::<f64>() + actuated - p.torque[i];
            r2 += r * r;
        }
        out.residual_n_m = r2.sqrt();
    }
}
