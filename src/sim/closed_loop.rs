//! The closed loop's right-hand side (method.md §5): at every evaluation (continuous
//! feedback, as in the paper) muscle forces `Φ(S)`, torque `τ = RᵀΦ`, the plant — `M(q)`'s
//! factor, every external load once, `q̈ = M⁻¹(τ + τ_ext − c − g)` ([`Plant`]) — the
//! backstepping law's `ζ̇_req` from the plant's known part, the resolver's `u`, and
//! `Ṡ = dL/dt + u`.
//!
//! With actuators other than muscles (residuals, reserves; spec gait.md §7) the state is
//! `x = (q, q̇, S, f)`: each actuation `f_j` (N·m or N) is a state whose rate `ḟ_j` is a
//! control. The torque is `τ = RᵀΦ + D(q) f` ([`crate::model::actuators::ActuatorMap`]), its
//! rate `ζ̇ = ṘᵀΦ + Ḋ f + B_S Ṡ + D ḟ`, and the resolver chooses `(u, ḟ)` with
//! `[B_S  D] (u, ḟ) = ζ̇_req − ṘᵀΦ − Ḋ f − B_S dL/dt` ([`crate::resolver::ActuatorRates`]).
//! Whatever meets it delivers `ζ̇ = ζ̇_req`, so `V̇` is the design's as with muscles alone.

use crate::control::{Backstepping, ControlOutput, PlantState, Reference, ReferenceSample};
use crate::math::{cholesky_into, cholesky_solve_in_place, DMat, DVec};
use crate::model::actuators::ActuatorMap;
use crate::model::{Actuators, LoadWorkspace, Loads, Model, MuscleLimits, Workspace};
use crate::resolver::{ActuatorRates, InnerProblem, MuscleState, Resolution, Resolver};
use crate::static_opt::StaticOptCost;
use std::time::Instant;

/// Smallest accepted ratio of a Cholesky pivot `L_jj²` to the diagonal entry `M_jj`: below
/// it `M(q)` is singular to working precision (e.g. exactly at gimbal lock, where round-off
/// leaves a pivot ~1e-33 of the diagonal instead of 0).
pub const MIN_PIVOT_RATIO: f64 = 1e-12;

/// Whether every Cholesky pivot of `m = L Lᵀ` is at least [`MIN_PIVOT_RATIO`] of its
/// diagonal entry.
fn well_conditioned(m: &DMat, l: &DMat) -> bool {
    (0..m.nrows()).all(|j| l[(j, j)] * l[(j, j)] >= MIN_PIVOT_RATIO * m[(j, j)])
}

/// Everything computed at one right-hand-side evaluation, plus the reused buffers that make
/// [`ClosedLoop::evaluate_into`] allocation-free.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// `ẋ = (q̇, q̈, Ṡ, ḟ)`.
    pub xdot: DVec,
    /// Outer-loop quantities.
    pub control: ControlOutput,
    /// The reference at this instant (rad, rad/s, rad/s², rad/s³).
    pub reference: ReferenceSample,
    /// Muscle state (forces, slopes, CE lengths, path rates).
    pub muscles: MuscleState,
    /// `B_S = Rᵀ diag(Φ′)`.
    pub b_s: DMat,
    /// `b = ζ̇_req − ṘᵀΦ − B_S dL/dt`.
    pub b: DVec,
    /// Resolver output.
    pub resolution: Resolution,
    /// Delivered torque rate `ζ̇ = ṘᵀΦ + B_S Ṡ` (`+ Ḋ f + D ḟ` with actuators) (N·m/s).
    pub zeta_rate: DVec,
    /// Actual `V̇`.
    pub v_rate_actual: f64,
    /// Resolver wall time (µs).
    pub solve_us: f64,
    /// Model quantities (`M`, `c + g`, lengths, moment arms and their rates).
    pub model: Workspace,
    /// Torque `τ = RᵀΦ` (`+ D f` with actuators) (N·m).
    pub tau: DVec,
    /// `ṘᵀΦ` (`+ Ḋ f` with actuators) (N·m/s).
    pub t_term: DVec,
    /// The plant at this evaluation: `M(q)`'s factor, the loads, the accelerations.
    pub plant: Plant,
    /// The actuators at this evaluation (sized on first use for the loop's actuators).
    pub actuators: ActuatorEvaluation,
}

/// The actuators' part of one evaluation: `D(q)`, `Ḋ`, the actuations `f` of the state and
/// the whole inner problem's matrix, weights and linear terms (reused buffers).
#[derive(Clone, Debug)]
pub struct ActuatorEvaluation {
    /// `D(q)` and `Ḋ`.
    pub map: ActuatorMap,
    /// The actuations `f` of the state (N·m or N).
    pub force: DVec,
    /// `[B_S  D]` (n × (m + k)).
    pub b_full: DMat,
    /// The weights of `(u, ḟ)`: `w`, then `1/F_opt²`.
    pub weights: DVec,
    /// The linear terms of `(u, ḟ)`: `c`, then 0.
    pub recruitment: DVec,
}

impl ActuatorEvaluation {
    /// Buffers for `k` actuators, `n` coordinates and `m` muscles.
    fn new(n: usize, m: usize, k: usize) -> Self {
        ActuatorEvaluation {
            map: ActuatorMap::new(n, k),
            force: DVec::zeros(k),
            b_full: DMat::zeros(n, m + k),
            weights: DVec::zeros(m + k),
            recruitment: DVec::zeros(m + k),
        }
    }
}

/// The plant at one evaluation, computed once (the controller receives its known part as a
/// [`PlantState`]): `M(q) = L Lᵀ`, every external load once, the acceleration of the
/// controller's model `q̈_model = M⁻¹(τ + τ_known − c − g)` and the plant's own
/// `q̈ = q̈_model + M⁻¹ τ_unknown`.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Cholesky factor `L` of `M(q)` (the identity when `M` is singular).
    pub chol: DMat,
    /// `M(q)` was not positive definite (a singular configuration); the evaluation is invalid.
    pub singular: bool,
    /// `q̈_model = M⁻¹(τ + τ_known − c − g)` (rad/s²): the controller's model.
    pub qdd_model: DVec,
    /// The plant's `q̈ = q̈_model + M⁻¹ τ_unknown` (rad/s²).
    pub qdd: DVec,
    /// External loads at this evaluation (sized on first use for the loop's loads).
    pub loads: LoadWorkspace,
    /// `M⁻¹ τ_unknown` (scratch, rad/s²).
    unknown_accel: DVec,
}

impl Evaluation {
    /// Buffers sized for the closed loop `cl` (its model and actuators).
    pub fn for_loop(cl: &ClosedLoop) -> Self {
        let mut ev = Evaluation::for_model(cl.model);
        let (n, m, k) = (cl.model.dof(), cl.model.n_muscles(), cl.actuators.len());
        if k > 0 {
            ev.actuators = ActuatorEvaluation::new(n, m, k);
            ev.resolution = Resolution::sized(m, k);
            ev.xdot = DVec::zeros(cl.state_len());
        }
        ev
    }

    /// Buffers sized for `model` (muscles only; actuators are sized on first use).
    pub fn for_model(model: &Model) -> Self {
        let (n, m) = (model.dof(), model.n_muscles());
        let z = |k: usize| DVec::zeros(k);
        Evaluation {
            xdot: z(2 * n + m),
            control: ControlOutput::zeros(n),
            reference: ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] },
            muscles: MuscleState { s: z(m), phi: z(m), phi_slope: z(m), l_ce: z(m), length_rate: z(m) },
            b_s: DMat::zeros(n, m),
            b: z(n),
            resolution: Resolution::zeros(m),
            zeta_rate: z(n),
            v_rate_actual: 0.0,
            solve_us: 0.0,
            model: Workspace::new(model),
            tau: z(n),
            t_term: z(n),
            plant: Plant {
                chol: DMat::zeros(n, n),
                singular: false,
                qdd_model: z(n),
                qdd: z(n),
                loads: LoadWorkspace::new(&Loads::default(), n),
                unknown_accel: z(n),
            },
            actuators: ActuatorEvaluation::new(n, m, 0),
        }
    }
}

/// The closed loop: what one right-hand-side evaluation uses (model, controller, reference and
/// the resolver's per-muscle data), borrowed.
#[derive(Clone, Copy)]
pub struct ClosedLoop<'a> {
    /// The model.
    pub model: &'a Model,
    /// The outer loop.
    pub controller: &'a Backstepping,
    /// The desired motion.
    pub reference: &'a Reference,
    /// Per-muscle weights `w`.
    pub weights: &'a DVec,
    /// Per-muscle recruitment `c`.
    pub recruitment: &'a DVec,
    /// Per-muscle limits.
    pub limits: &'a [MuscleLimits],
    /// Tension-window look-ahead (s).
    pub lookahead_s: f64,
    /// Static-optimisation cost (the effort resolver's target).
    pub static_opt_cost: StaticOptCost,
    /// External loads acting on the plant (the known ones also in the controller's model).
    pub loads: &'a Loads,
    /// Actuators other than muscles (empty: muscles only); their actuations are states.
    pub actuators: &'a Actuators,
}

impl ClosedLoop<'_> {
    /// The length of the state `x = (q, q̇, S, f)`: `2n + m + k`.
    pub fn state_len(&self) -> usize {
        2 * self.model.dof() + self.model.n_muscles() + self.actuators.len()
    }

    /// The state `x = (q, q̇, S, f)`.
    pub fn state(&self, q: &[f64], qd: &[f64], s: &[f64], f: &[f64]) -> DVec {
        DVec::from_iterator(self.state_len(), q.iter().chain(qd).chain(s).chain(f).copied())
    }

    /// Split `x` into `(q, q̇, S)`.
    pub fn split<'x>(&self, x: &'x DVec) -> (&'x [f64], &'x [f64], &'x [f64]) {
        let (n, m) = (self.model.dof(), self.model.n_muscles());
        let s = x.as_slice();
        (&s[..n], &s[n..2 * n], &s[2 * n..2 * n + m])
    }

    /// The actuations `f` of `x` (N·m or N; empty without actuators).
    pub(crate) fn actuator_forces<'x>(&self, x: &'x DVec) -> &'x [f64] {
        let (n, m) = (self.model.dof(), self.model.n_muscles());
        &x.as_slice()[2 * n + m..]
    }

    /// The actuators' part of the evaluation at `x` (after the muscles' torque, `ṘᵀΦ` and
    /// `B_S`, with the dual frames of `q` in `ev.model`): `D`, `Ḋ`, `f`, then `τ += D f`,
    /// `ṘᵀΦ += Ḋ f`, and `[B_S D]` with its weights and linear terms. Sizes the buffers on
    /// first use.
    fn actuators_into(&self, x: &DVec, ev: &mut Evaluation) {
        let (n, m, k) = (self.model.dof(), self.model.n_muscles(), self.actuators.len());
        let act = &mut ev.actuators;
        if act.force.len() != k || act.b_full.ncols() != m + k {
            *act = ActuatorEvaluation::new(n, m, k);
            ev.resolution.f_rate = DVec::zeros(k);
        }
        if ev.xdot.len() != self.state_len() {
            ev.xdot = DVec::zeros(self.state_len());
        }
        act.map.update_with_rate(self.actuators, &self.model.tree, ev.model.frames_dual());
        act.force.copy_from_slice(self.actuator_forces(x));
        ev.tau.gemv(1.0, &act.map.d, &act.force, 1.0);
        ev.t_term.gemv(1.0, &act.map.d_rate, &act.force, 1.0);
        act.b_full.columns_mut(0, m).copy_from(&ev.b_s);
        act.b_full.columns_mut(m, k).copy_from(&act.map.d);
        act.weights.rows_mut(0, m).copy_from(self.weights);
        act.recruitment.rows_mut(0, m).copy_from(self.recruitment);
        for (j, a) in self.actuators.items.iter().enumerate() {
            act.weights[m + j] = ActuatorRates::weight(a.optimal_force);
            act.recruitment[m + j] = 0.0;
        }
    }

    /// Evaluate the closed loop at `(t, x)` (allocating form of [`ClosedLoop::evaluate_into`]).
    pub fn evaluate(&self, resolver: &mut dyn Resolver, t: f64, x: &DVec) -> Evaluation {
        let mut ev = Evaluation::for_loop(self);
        self.evaluate_into(resolver, t, x, &mut ev);
        ev
    }

    /// Evaluate the closed loop at `(t, x)` into `ev`: the hot path, free of heap allocation
    /// for the pseudoinverse and active-set resolvers.
    pub fn evaluate_into(&self, resolver: &mut dyn Resolver, t: f64, x: &DVec, ev: &mut Evaluation) {
        let model = self.model;
        let (n, m) = (model.dof(), model.n_muscles());
        let (q, qd, s) = self.split(x);
        model.evaluate_into(q, qd, &mut ev.model);
        let kin = &ev.model.kin;
        let ms = &mut ev.muscles;
        for (i, mu) in model.muscles.iter().enumerate() {
            ms.s[i] = s[i];
            (ms.phi[i], ms.phi_slope[i]) = mu.hill.force_and_slope(s[i]);
            ms.l_ce[i] = kin.length[i] - s[i];
            ms.length_rate[i] = kin.length_rate[i];
        }
        ev.tau.gemv_tr(1.0, &kin.moment_arms, &ms.phi, 0.0);
        ev.t_term.gemv_tr(1.0, &kin.moment_arm_rate, &ms.phi, 0.0);
        // B_S = Rᵀ diag(Φ′): column j of B_S (n × m, column-major) is row j of R (m × n,
        // column-major) scaled by Φ′_j.
        let arms = kin.moment_arms.as_slice();
        for (j, col) in ev.b_s.as_mut_slice().chunks_exact_mut(n).enumerate() {
            let slope = ms.phi_slope[j];
            for (i, b) in col.iter_mut().enumerate() {
                *b = arms[i * m + j] * slope;
            }
        }
        let k = self.actuators.len();
        if k > 0 {
            self.actuators_into(x, ev);
        }
        self.reference.sample_into(t, &mut ev.reference);
        self.plant_into(t, qd, &ev.tau, &mut ev.model, &mut ev.plant);
        let known = self.loads.any_known().then_some((&ev.plant.loads.known, &ev.plant.loads.known_rate));
        let plant = PlantState { chol: &ev.plant.chol, qdd: &ev.plant.qdd_model, known_loads: known };
        self.controller.evaluate_into(model, &mut ev.model, q, qd, &ev.tau, &ev.reference, &plant, &mut ev.control);
        // b = ζ̇_req − ṘᵀΦ − B_S dL/dt
        ev.b.copy_from(&ev.control.zeta_rate_req);
        ev.b -= &ev.t_term;
        ev.b.gemv(-1.0, &ev.b_s, &ev.muscles.length_rate, 1.0);
        let inner = InnerProblem {
            model,
            b_s: &ev.b_s,
            b: &ev.b,
            muscles: &ev.muscles,
            weights: self.weights,
            recruitment: self.recruitment,
            limits: self.limits,
            lookahead_s: self.lookahead_s,
            kinematics: &ev.model.kin,
            torque: &ev.tau,
            static_opt_cost: self.static_opt_cost,
            actuators: (k > 0).then_some(ActuatorRates {
                actuators: self.actuators,
                map: &ev.actuators.map.d,
                b_full: &ev.actuators.b_full,
                weights: &ev.actuators.weights,
                recruitment: &ev.actuators.recruitment,
                force: &ev.actuators.force,
            }),
        };
        let clock = Instant::now();
        resolver.resolve_into(&inner, &mut ev.resolution);
        ev.solve_us = clock.elapsed().as_secs_f64() * 1e6;
        // Ṡ = dL/dt + u (stored in xdot), ζ̇ = ṘᵀΦ + B_S Ṡ (+ Ḋ f, in t_term, + D ḟ).
        ev.xdot.rows_mut(0, n).copy_from_slice(qd);
        ev.xdot.rows_mut(n, n).copy_from(&ev.plant.qdd);
        for i in 0..m {
            ev.xdot[2 * n + i] = ev.muscles.length_rate[i] + ev.resolution.u[i];
        }
        ev.zeta_rate.copy_from(&ev.t_term);
        ev.zeta_rate.gemv(1.0, &ev.b_s, &ev.xdot.rows(2 * n, m), 1.0);
        if k > 0 {
            ev.xdot.rows_mut(2 * n + m, k).copy_from(&ev.resolution.f_rate);
            ev.zeta_rate.gemv(1.0, &ev.actuators.map.d, &ev.resolution.f_rate, 1.0);
        }
        ev.v_rate_actual = self.controller.v_rate_actual(&ev.control, &ev.zeta_rate);
    }

    /// The plant at `(t, q, q̇)` with muscle torque `tau`, from the model quantities of the
    /// last [`Model::evaluate_into`] in `ws`: `M`'s factor, every load once (the known ones'
    /// rate along the motion by dual numbers, with `q̈_model`), `q̈_model` and `q̈`.
    fn plant_into(&self, t: f64, qd: &[f64], tau: &DVec, ws: &mut Workspace, plant: &mut Plant) {
        let n = self.model.dof();
        plant.singular =
            !cholesky_into(&ws.mass_matrix, &mut plant.chol) || !well_conditioned(&ws.mass_matrix, &plant.chol);
        if plant.singular {
            // M(q) lost positive definiteness: a singular configuration of the joint chain
            // (e.g. gimbal lock of a ball joint written as three revolutes). Reported by the
            // loop; the numbers below are not used.
            plant.chol.fill_with_identity();
        }
        for i in 0..n {
            plant.qdd_model[i] = tau[i] - ws.bias[i];
        }
        if !self.loads.is_empty() {
            if plant.loads.samples.len() != self.loads.items.len() {
                plant.loads = LoadWorkspace::new(self.loads, n);
            }
            self.loads.evaluate_into(&self.model.tree, ws.frames(), t, qd, &mut plant.loads);
            plant.qdd_model += &plant.loads.known;
        }
        cholesky_solve_in_place(&plant.chol, &mut plant.qdd_model);
        if self.loads.any_known() {
            let qdd = plant.qdd_model.as_slice();
            self.loads.known_rate_into(&self.model.tree, ws.frames_dual(), t, qd, qdd, &mut plant.loads);
        }
        plant.qdd.copy_from(&plant.qdd_model);
        if self.loads.any_unknown() {
            // The plant also feels the loads the controller does not know: + M⁻¹ τ_unknown.
            plant.unknown_accel.copy_from(&plant.loads.unknown);
            cholesky_solve_in_place(&plant.chol, &mut plant.unknown_accel);
            plant.qdd += &plant.unknown_accel;
        }
    }
}

impl Evaluation {
    /// The activations `a = HillMuscle::activation(Φ, L − S, u)` of this evaluation's forces,
    /// contractile lengths and resolved rates, into `out` (computed for records only: the
    /// dynamics do not need them).
    pub(crate) fn activations_into(&self, model: &Model, out: &mut DVec) {
        for (i, mu) in model.muscles.iter().enumerate() {
            out[i] = mu.hill.activation(self.muscles.phi[i], self.muscles.l_ce[i], self.resolution.u[i]);
        }
    }
}
