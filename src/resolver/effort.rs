//! The effort-aware resolver (`effort`, spec effort.md): keep the certificate, steer the
//! redundancy toward the static-optimisation distribution.
//!
//! Every `u` with `B_S u = b` delivers the required torque rate, so it gives the same error
//! dynamics, `V(t)` and `q(t)`. Among them this resolver takes the one closest to a rate `u*`
//! that moves every tendon toward the length it would have in the effort-optimal
//! distribution for the torque the muscles produce now:
//!
//! 1. muscle torque `τ = R(q)ᵀ Φ(S)`;
//! 2. `Φ* = argmin Σ w_i e_i(Φ_i)²  s.t.  R(q)ᵀ Φ = τ,  Φ_min ≤ Φ ≤ Φ_cap`
//!    ([`crate::static_opt`], at the current contractile lengths, with the resolver weights
//!    `w` and the problem's static-optimisation cost), warm-started;
//! 3. `S*_i = Φ⁻¹(Φ*_i)` and `u*_i = (S*_i − S_i)/T_e − dL_i/dt`, so that `u = u*` gives
//!    `Ṡ = (S* − S)/T_e` (working in tendon length keeps this defined for a slack muscle);
//! 4. `min ½ (u − u*)ᵀ W (u − u*) − cᵀu  s.t.  B_S u = b,  lo ≤ u ≤ hi` with the QP resolver's
//!    physiological box ([`super::bounds`]). With no bound active the solution is `u*`
//!    projected onto the constraint, `u = u* + W⁻¹B_Sᵀ(B_S W⁻¹B_Sᵀ)⁻¹(b − B_S u*)`.
//!
//! With actuators (residuals, reserves) step 2 is the static optimisation over the muscles and
//! the actuators for the whole torque `RᵀΦ + D f` (the same cost, `Σ w e² + Σ x²`), step 3
//! adds the target rate `ḟ*_j = (f*_j − f_j)/T_e` of each actuation, and step 4 centres the
//! actuators' rates on it with their weights and control windows ([`super::ActuatorRates`]).
//!
//! When step 2 is infeasible (the torque cannot be produced inside the box) the previous
//! target is kept (or `u* = −dL/dt`, hold the tendons, when there is none) and the evaluation
//! is counted ([`Resolver::infeasible_targets`], `resolver_stats.infeasible_targets` in the
//! summary).
//!
//! `T_e` ([`EffortSettings::time_constant_s`]) trades convergence speed for rate effort:
//! smaller pulls harder toward static optimisation; larger is gentler. As `T_e → ∞` the
//! target becomes `u* = −dL/dt`: the resolver then holds the tendon lengths (and so the
//! forces) as closely as the constraint allows, i.e. it is the QP resolver with its objective
//! centred on `u = −dL/dt` instead of `u = 0`.

use super::qp::{problem_parts, resolution_from, QpBoxes, QpSettings};
use super::{InnerProblem, Resolution, Resolver, ResolverKind};
use crate::error::FieldError;
use crate::math::DVec;
use crate::qp::QpBackends;
use crate::qp::{QpSolution, QpStatus};
use crate::static_opt::{ActuatorColumns, StaticOpt, StaticOptProblem, StaticOptStatus};
use serde::{Deserialize, Serialize};

/// Default time constant `T_e` of the pull toward static optimisation (s): the prototype of
/// effort.md reached ‖(F − F_SO)/F_max‖ ≈ 1e-4 at the end of the paper's 5 s run with it.
pub const DEFAULT_EFFORT_TIME_CONSTANT_S: f64 = 0.1;

/// Settings of the effort resolver (`resolver.effort`). Its QP back end and box are those
/// of `resolver.qp` and `resolver.limits`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EffortSettings {
    /// Time constant `T_e` (s, > 0; may be very large): tendons approach their
    /// static-optimisation lengths as `e^(−t/T_e)` when no bound is active. Smaller pulls
    /// harder but costs rate effort; larger is gentler. Default 0.1 s.
    pub time_constant_s: f64,
}

impl Default for EffortSettings {
    fn default() -> Self {
        EffortSettings { time_constant_s: DEFAULT_EFFORT_TIME_CONSTANT_S }
    }
}

impl EffortSettings {
    /// `time_constant_s` positive (not NaN; `+∞` allowed).
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.time_constant_s > 0.0 {
            Ok(())
        } else {
            Err(FieldError::new("time_constant_s", format!("must be positive, got {}", self.time_constant_s)))
        }
    }
}

/// The effort-aware resolver.
pub struct EffortResolver {
    settings: EffortSettings,
    qp_settings: QpSettings,
    static_opt: StaticOpt,
    inner: QpBackends,
    sol: QpSolution,
    phi_target: DVec,
    phi_new: DVec,
    /// The actuations of the target (N·m or N; empty without actuators).
    f_target: DVec,
    have_target: bool,
    boxes: QpBoxes,
    c: Vec<f64>,
    /// Evaluations whose static optimisation was infeasible (the previous target was kept).
    infeasible: usize,
}

impl EffortResolver {
    /// New resolver with the QP resolver's settings (back end, tolerances).
    pub fn new(settings: EffortSettings, qp_settings: QpSettings) -> Self {
        EffortResolver {
            static_opt: StaticOpt::new(qp_settings.backend),
            inner: QpBackends::new(qp_settings.backend),
            settings,
            qp_settings,
            sol: QpSolution {
                u: DVec::zeros(0),
                status: QpStatus::Solved,
                residual: 0.0,
                objective: 0.0,
                iterations: 0,
            },
            phi_target: DVec::zeros(0),
            phi_new: DVec::zeros(0),
            f_target: DVec::zeros(0),
            have_target: false,
            boxes: QpBoxes::default(),
            c: Vec::new(),
            infeasible: 0,
        }
    }
}

impl Resolver for EffortResolver {
    fn kind(&self) -> ResolverKind {
        ResolverKind::Effort
    }

    fn infeasible_targets(&self) -> usize {
        self.infeasible
    }

    fn resolve_into(&mut self, p: &InnerProblem, out: &mut Resolution) {
        let m = p.b_s.ncols();
        let k = p.actuators.map_or(0, |a| a.actuators.len());
        let st = p.muscles;
        if self.phi_target.len() != m || self.f_target.len() != k {
            self.phi_target = DVec::zeros(m);
            self.phi_new = DVec::zeros(m);
            self.f_target = DVec::zeros(k);
            self.have_target = false;
        }
        // Steps 1–2: the effort-optimal forces for the torque the muscles produce now.
        let lengths = &p.kinematics.length;
        let so = StaticOptProblem {
            model: p.model,
            lengths,
            moment_arms: &p.kinematics.moment_arms,
            torque: p.torque.as_slice(),
            contractile: Some(&st.l_ce),
            weights: p.weights,
            limits: p.limits,
            cost: p.static_opt_cost,
            actuators: p.actuators.map(|a| ActuatorColumns { actuators: a.actuators, map: a.map }),
        };
        // On failure the previous target stays.
        if self.static_opt.solve(&so, &mut self.phi_new) == StaticOptStatus::Solved {
            self.phi_target.copy_from(&self.phi_new);
            if k > 0 {
                self.f_target.copy_from(self.static_opt.actuator_force());
            }
            self.have_target = true;
        } else {
            self.infeasible += 1;
        }
        // Step 3: target rates, and step 4's linear term c + W u*.
        let te = self.settings.time_constant_s;
        self.c.clear();
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let pull = if self.have_target { (mu.hill.tendon_length(self.phi_target[i]) - st.s[i]) / te } else { 0.0 };
            let u_star = pull - st.length_rate[i];
            self.c.push(p.recruitment[i] + p.weights[i] * u_star);
        }
        if let Some(a) = &p.actuators {
            for j in 0..k {
                let pull = if self.have_target { (self.f_target[j] - a.force[j]) / te } else { 0.0 };
                self.c.push(a.recruitment[m + j] + a.weights[m + j] * pull);
            }
        }
        let (b_mat, w, _) = problem_parts(p);
        self.boxes.solve(&mut self.inner, &self.qp_settings.solver, p, (b_mat, w.as_slice(), &self.c), &mut self.sol);
        resolution_from(&self.sol, p, out);
    }
}
