//! Closed-loop right-hand side and fixed-step integration (method.md §5).
//!
//! State `x = (q, q̇, S)` (size `2n + m`). At every right-hand-side evaluation (continuous
//! feedback, as in the paper): muscle forces `Φ(S)`, torque `τ = RᵀΦ`, actual acceleration
//! `q̈ = M⁻¹(τ − c − g)`, the backstepping law gives `ζ̇_req`, the resolver gives `u`, and
//! `Ṡ = dL/dt + u`.
//!
//! External loads ([`crate::loads`]) act on the plant, `q̈ = M⁻¹(τ + τ_ext − c − g)`: the
//! known ones through the controller's `q̈` (which includes them), the unknown ones added
//! here as `M⁻¹ τ_ext,unknown`.

use super::initial::{InitialPosture, InitialState, SplitMix64};
use super::observer::{Observer, RunInfo, TraceRecorder};
use super::trace::{EvalStats, StepRecord, Trace};
use super::Integrator;
use crate::control::{Backstepping, KnownLoads, Reference};
use crate::control::{ControlOutput, ReferenceSample};
use crate::error::{Result, SinewError};
use crate::loads::{LoadWorkspace, Loads};
use crate::math::{DMat, DVec};
use crate::model::{Model, Workspace};
use crate::problem::Problem;
use crate::resolver::qp::QpBackend;
use crate::resolver::{make_resolver, InnerProblem, MuscleLimits, MuscleState, Resolution, Resolver, ResolverKind};
use crate::static_opt::{StaticOpt, StaticOptProblem, StaticOptStatus};
use std::time::Instant;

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
}

impl SimOptions {
    /// The problem file's settings.
    pub fn from_problem(p: &Problem) -> Self {
        SimOptions {
            resolver: p.resolver.kind,
            t_end_s: p.simulation.t_end_s,
            dt_s: p.simulation.dt_s,
            seed: p.simulation.seed,
            integrator: p.simulation.integrator,
        }
    }
}

/// Everything computed at one right-hand-side evaluation, plus the reused buffers that make
/// [`ClosedLoop::evaluate_into`] allocation-free.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// `ẋ = (q̇, q̈, Ṡ)`.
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
    /// Delivered torque rate `ζ̇ = ṘᵀΦ + B_S Ṡ` (N·m/s).
    pub zeta_rate: DVec,
    /// Actual `V̇`.
    pub v_rate_actual: f64,
    /// Estimated activations.
    pub activation: DVec,
    /// Resolver wall time (µs).
    pub solve_us: f64,
    /// Model quantities (`M`, `c + g`, lengths, moment arms and their rates).
    pub model: Workspace,
    /// Muscle torque `τ = RᵀΦ` (N·m).
    pub tau: DVec,
    /// `ṘᵀΦ` (N·m/s).
    pub t_term: DVec,
    /// External loads at this evaluation (sized on first use for the loop's loads).
    pub loads: LoadWorkspace,
    /// `M⁻¹ τ_ext` of the unknown loads (scratch, rad/s²).
    unknown_accel: DVec,
}

impl Evaluation {
    /// Buffers sized for problem `p`.
    pub fn new(p: &Problem) -> Self {
        Self::for_model(&p.model)
    }

    /// Buffers sized for `model`.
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
            activation: z(m),
            solve_us: 0.0,
            model: Workspace::new(model),
            tau: z(n),
            t_term: z(n),
            loads: LoadWorkspace::new(&Loads::default(), n),
            unknown_accel: z(n),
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
    pub static_opt_cost: crate::static_opt::StaticOptCost,
    /// External loads acting on the plant (the known ones also in the controller's model).
    pub loads: &'a Loads,
}

impl<'a> ClosedLoop<'a> {
    /// The closed loop of a problem, with the look-ahead from its limits (default: the step
    /// `dt_s`).
    pub fn new(problem: &'a Problem, dt_s: f64) -> Self {
        ClosedLoop {
            model: &problem.model,
            controller: &problem.controller,
            reference: &problem.reference,
            weights: &problem.weights,
            recruitment: &problem.recruitment,
            limits: &problem.limits,
            lookahead_s: problem.resolver.limits.lookahead_s.unwrap_or(dt_s),
            static_opt_cost: problem.static_opt.cost,
            loads: &problem.loads,
        }
    }

    /// Split `x` into `(q, q̇, S)`.
    pub fn split<'x>(&self, x: &'x DVec) -> (&'x [f64], &'x [f64], &'x [f64]) {
        let n = self.model.dof();
        let s = x.as_slice();
        (&s[..n], &s[n..2 * n], &s[2 * n..])
    }

    /// Evaluate the closed loop at `(t, x)` (allocating form of [`ClosedLoop::evaluate_into`]).
    pub fn evaluate(&self, resolver: &mut dyn Resolver, t: f64, x: &DVec) -> Evaluation {
        let mut ev = Evaluation::for_model(self.model);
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
            ms.phi[i] = mu.hill.force(s[i]);
            ms.phi_slope[i] = mu.hill.force_slope(s[i]);
            ms.l_ce[i] = kin.length[i] - s[i];
            ms.length_rate[i] = kin.length_rate[i];
        }
        ev.tau.gemv_tr(1.0, &kin.moment_arms, &ms.phi, 0.0);
        ev.t_term.gemv_tr(1.0, &kin.moment_arm_rate, &ms.phi, 0.0);
        for j in 0..m {
            for i in 0..n {
                ev.b_s[(i, j)] = kin.moment_arms[(j, i)] * ms.phi_slope[j];
            }
        }
        self.reference.sample_into(t, &mut ev.reference);
        if self.loads.is_empty() {
            self.controller.evaluate_into(model, &mut ev.model, q, qd, &ev.tau, &ev.reference, &mut ev.control);
        } else {
            if ev.loads.samples.len() != self.loads.items.len() {
                ev.loads = LoadWorkspace::new(self.loads, n);
            }
            let known = KnownLoads { loads: self.loads, t_s: t, work: &mut ev.loads };
            self.controller.evaluate_with_loads_into(
                model,
                &mut ev.model,
                q,
                qd,
                &ev.tau,
                &ev.reference,
                Some(known),
                &mut ev.control,
            );
        }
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
        };
        let clock = Instant::now();
        resolver.resolve_into(&inner, &mut ev.resolution);
        ev.solve_us = clock.elapsed().as_secs_f64() * 1e6;
        // Ṡ = dL/dt + u (stored in xdot), ζ̇ = ṘᵀΦ + B_S Ṡ.
        ev.xdot.rows_mut(0, n).copy_from_slice(qd);
        ev.xdot.rows_mut(n, n).copy_from(&ev.control.qdd);
        if self.loads.any_unknown() {
            // The plant also feels the loads the controller does not know: + M⁻¹ τ_unknown.
            ev.unknown_accel.copy_from(&ev.loads.unknown);
            crate::math::cholesky_solve_in_place(&ev.control.chol, &mut ev.unknown_accel);
            let mut acc = ev.xdot.rows_mut(n, n);
            acc += &ev.unknown_accel;
        }
        for i in 0..m {
            ev.xdot[2 * n + i] = ev.muscles.length_rate[i] + ev.resolution.u[i];
        }
        ev.zeta_rate.copy_from(&ev.t_term);
        ev.zeta_rate.gemv(1.0, &ev.b_s, &ev.xdot.rows(2 * n, m), 1.0);
        ev.v_rate_actual = self.controller.v_rate_actual(&ev.control, &ev.zeta_rate);
        for (i, mu) in model.muscles.iter().enumerate() {
            ev.activation[i] = mu.hill.activation(ev.muscles.phi[i], ev.muscles.l_ce[i], ev.resolution.u[i]);
        }
    }
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// Options used.
    pub options: SimOptions,
    /// Initial state.
    pub initial: InitialState,
    /// The records kept in memory: every record for [`simulate`], none for [`simulate_with`]
    /// (whose observers saw them). Its `stats` equal [`Simulation::stats`].
    pub trace: Trace,
    /// Statistics over every evaluation.
    pub stats: EvalStats,
    /// The last record (the state at `t_end`).
    pub last: StepRecord,
    /// Wall time of the integration loop (s).
    pub wall_time_s: f64,
}

/// The initial posture for a seed (rad).
pub fn initial_posture(p: &Problem, seed: u64) -> Result<DVec> {
    let n = p.model.dof();
    match &p.initial {
        InitialPosture::Fixed { q_deg } => Ok(DVec::from_iterator(n, q_deg.iter().map(|x| x.to_radians()))),
        InitialPosture::ReferenceStart {} => Ok(DVec::from_vec(p.reference.sample(0.0).q)),
        InitialPosture::RandomAroundTarget { spread_deg } => {
            let mut rng = SplitMix64::new(seed);
            let target = p.reference.target();
            let spread = spread_deg.to_radians();
            Ok(DVec::from_iterator(n, target.iter().map(|t| t + spread * (2.0 * rng.uniform() - 1.0))))
        }
    }
}

/// Fill `rec` (a reused record) from the evaluation at `(t, x)`.
fn record_into(rec: &mut StepRecord, ev: &Evaluation, t: f64, x: &DVec, n: usize, m: usize) {
    rec.t = t;
    rec.q.copy_from(&x.rows(0, n));
    rec.qd.copy_from(&x.rows(n, n));
    rec.q_ref.copy_from_slice(&ev.reference.q);
    rec.s.copy_from(&x.rows(2 * n, m));
    rec.phi.copy_from(&ev.muscles.phi);
    rec.u.copy_from(&ev.resolution.u);
    rec.activation.copy_from(&ev.activation);
    rec.v = ev.control.v;
    rec.v_rate_design = ev.control.v_rate_design;
    rec.v_rate_actual = ev.v_rate_actual;
    let mut e2 = 0.0;
    for i in 0..n {
        let d = ev.zeta_rate[i] - ev.control.zeta_rate_req[i];
        e2 += d * d;
    }
    rec.zeta_rate_error = e2.sqrt();
    if rec.status != ev.resolution.status {
        rec.status.clone_from(&ev.resolution.status);
    }
    rec.residual = ev.resolution.residual;
    rec.solve_us = ev.solve_us;
}

/// The external-load columns of a record (nothing without loads).
fn record_loads_into(rec: &mut StepRecord, ev: &Evaluation, loads: &Loads) {
    if !loads.is_empty() {
        loads.write_values(&ev.loads, &mut rec.loads);
    }
}

/// The distance of the forces from static optimisation at each record (unweighted, at the
/// current posture, muscle torque and contractile lengths; warm-started), for the
/// `so_distance` column: it shows the drift of the rate-level resolvers and the convergence
/// of `effort` over time.
struct SoDistance {
    solver: StaticOpt,
    ones: DVec,
    phi: DVec,
}

impl SoDistance {
    fn new(cl: ClosedLoop) -> Self {
        let m = cl.model.n_muscles();
        SoDistance {
            solver: StaticOpt::new(QpBackend::ActiveSet),
            ones: DVec::from_element(m, 1.0),
            phi: DVec::zeros(m),
        }
    }

    fn of(&mut self, cl: ClosedLoop, ev: &Evaluation) -> f64 {
        let p = StaticOptProblem {
            model: cl.model,
            lengths: &ev.model.kin.length,
            moment_arms: &ev.model.kin.moment_arms,
            torque: ev.tau.as_slice(),
            contractile: Some(&ev.muscles.l_ce),
            weights: &self.ones,
            limits: cl.limits,
            cost: cl.static_opt_cost,
        };
        if self.solver.solve(&p, &mut self.phi) != StaticOptStatus::Solved {
            return f64::NAN;
        }
        let mut d2 = 0.0;
        for (i, mu) in cl.model.muscles.iter().enumerate() {
            let d = (ev.muscles.phi[i] - self.phi[i]) / mu.hill.f_max;
            d2 += d * d;
        }
        d2.sqrt()
    }
}

/// The first non-finite quantity of a record, named for an error message.
fn first_non_finite(rec: &StepRecord, joints: &[String], muscles: &[String]) -> Option<String> {
    let vectors: [(&str, &DVec, &[String]); 7] = [
        ("q", &rec.q, joints),
        ("q̇", &rec.qd, joints),
        ("q_ref", &rec.q_ref, joints),
        ("tendon length S", &rec.s, muscles),
        ("force", &rec.phi, muscles),
        ("rate u", &rec.u, muscles),
        ("activation", &rec.activation, muscles),
    ];
    for (what, v, names) in vectors {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Some(format!("{what} of {} = {}", names[i], v[i]));
        }
    }
    for (what, x) in [("V", rec.v), ("design V̇", rec.v_rate_design), ("actual V̇", rec.v_rate_actual)] {
        if !x.is_finite() {
            return Some(format!("{what} = {x}"));
        }
    }
    None
}

/// Fixed-step integration state: the closed loop, its resolver and reused buffers.
struct Stepper<'a, 'r> {
    cl: ClosedLoop<'a>,
    resolver: &'r mut dyn Resolver,
    ev: Evaluation,
    k: [DVec; 4],
    problem_name: &'a str,
}

impl Stepper<'_, '_> {
    /// Evaluate at `(t, x)`, account it, and keep `ẋ` in slot `slot`. Fails when the state
    /// reaches a singular configuration of the joint tree or stops being finite.
    fn eval(&mut self, t: f64, x: &DVec, stats: &mut EvalStats, slot: usize) -> Result<()> {
        self.cl.evaluate_into(self.resolver, t, x, &mut self.ev);
        stats.add(&self.ev.resolution.status, self.ev.solve_us, self.ev.resolution.iterations);
        if self.ev.control.singular || !self.ev.xdot.iter().all(|v| v.is_finite()) {
            let n = self.cl.model.dof();
            let q: Vec<f64> = x.rows(0, n).iter().map(|v| (v.to_degrees() * 100.0).round() / 100.0).collect();
            let reason = if self.ev.control.singular {
                format!("M(q) is singular at q = {q:?} deg (a singular configuration of the joint tree, e.g. gimbal lock of three revolutes in series)")
            } else {
                let names = self.cl.model.tree.coordinate_names();
                let what = (0..x.len())
                    .find(|&i| !self.ev.xdot[i].is_finite())
                    .map(|i| {
                        if i < n {
                            format!("the velocity of {}", names[i])
                        } else if i < 2 * n {
                            format!("the acceleration of {}", names[i - n])
                        } else {
                            format!("the tendon-length rate of {}", self.cl.model.muscles[i - 2 * n].name)
                        }
                    })
                    .unwrap_or_default();
                format!("the state stopped being finite ({what}) at q = {q:?} deg")
            };
            return Err(SinewError::Infeasible {
                context: format!("{}: simulation at t = {t:.4} s", self.problem_name),
                reason,
            });
        }
        self.k[slot].copy_from(&self.ev.xdot);
        Ok(())
    }

    /// Finish the step of `h` from `t` whose first evaluation ([`Stepper::eval`] into slot 0)
    /// is done; `tmp` is a buffer of the state's size.
    fn finish_step(
        &mut self,
        integrator: Integrator,
        t: f64,
        h: f64,
        x: &mut DVec,
        tmp: &mut DVec,
        stats: &mut EvalStats,
    ) -> Result<()> {
        match integrator {
            Integrator::Euler => x.axpy(h, &self.k[0], 1.0),
            Integrator::Rk4 => {
                for (slot, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
                    tmp.copy_from(x);
                    tmp.axpy(c * h, &self.k[slot - 1], 1.0);
                    self.eval(t + c * h, tmp, stats, slot)?;
                }
                let [k1, k2, k3, k4] = &self.k;
                x.axpy(h / 6.0, k1, 1.0);
                x.axpy(h / 3.0, k2, 1.0);
                x.axpy(h / 3.0, k3, 1.0);
                x.axpy(h / 6.0, k4, 1.0);
            }
        }
        Ok(())
    }
}

/// Integration settings of one run of the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopSettings {
    /// Duration (s).
    pub t_end_s: f64,
    /// Step (s).
    pub dt_s: f64,
    /// Integrator.
    pub integrator: Integrator,
}

/// What the loop returns: the statistics, the final record and the wall time.
#[derive(Clone, Debug)]
pub struct LoopOutcome {
    /// Statistics over every evaluation.
    pub stats: EvalStats,
    /// The last record.
    pub last: StepRecord,
    /// Wall time (s).
    pub wall_time_s: f64,
}

/// The loop: integrate the closed loop `cl` with `resolver` from `x0` (`(q, q̇, S)`) under
/// `settings`, reporting every record to `obs`. Takes only what it uses; `name` labels
/// errors. Refuses runs longer than [`super::MAX_STEPS`] before starting; a state or output
/// that stops being finite ends the run with an error naming the first such quantity and
/// the time (the observers have seen every record before it).
pub fn run_loop(
    cl: ClosedLoop,
    resolver: &mut dyn Resolver,
    x0: &DVec,
    settings: &LoopSettings,
    name: &str,
    obs: &mut dyn Observer,
) -> Result<LoopOutcome> {
    super::check_duration(settings.t_end_s, settings.dt_s).map_err(|(f, r)| SinewError::Invalid {
        path: name.into(),
        field: format!("simulation.{f}"),
        reason: r,
    })?;
    let (n, m) = (cl.model.dof(), cl.model.n_muscles());
    let joint_names = cl.model.tree.coordinate_names();
    let muscle_names: Vec<String> = cl.model.muscles.iter().map(|mu| mu.name.clone()).collect();
    let steps = (settings.t_end_s / settings.dt_s).round() as usize;
    let dim = 2 * n + m;
    let mut x = x0.clone();
    let mut st = Stepper {
        cl,
        resolver,
        ev: Evaluation::for_model(cl.model),
        k: [DVec::zeros(dim), DVec::zeros(dim), DVec::zeros(dim), DVec::zeros(dim)],
        problem_name: name,
    };
    let mut rec = StepRecord::zeros(n, m);
    let mut tmp = DVec::zeros(dim);
    let mut distance = SoDistance::new(cl);
    let mut stats = EvalStats::default();
    obs.start(&RunInfo {
        problem: name.to_string(),
        resolver: st.resolver.kind(),
        records: steps + 1,
        joint_names: joint_names.clone(),
        muscle_names: muscle_names.clone(),
        dt_s: settings.dt_s,
        load_columns: cl.loads.column_names(&joint_names),
    });
    let clock = Instant::now();
    let h = settings.dt_s;
    let result = (|| -> Result<()> {
        for k in 0..=steps {
            let t = k as f64 * h;
            st.eval(t, &x, &mut stats, 0)?;
            record_into(&mut rec, &st.ev, t, &x, n, m);
            record_loads_into(&mut rec, &st.ev, cl.loads);
            rec.so_distance = distance.of(cl, &st.ev);
            if let Some(what) = first_non_finite(&rec, &joint_names, &muscle_names) {
                return Err(SinewError::Infeasible {
                    context: format!("{name}: simulation at t = {t:.4} s"),
                    reason: format!("the run stopped being finite: {what}"),
                });
            }
            obs.record(&rec)?;
            if k < steps {
                st.finish_step(settings.integrator, t, h, &mut x, &mut tmp, &mut stats)?;
            }
        }
        Ok(())
    })();
    obs.finish();
    stats.infeasible_targets = st.resolver.infeasible_targets();
    result?;
    Ok(LoopOutcome { stats, last: rec, wall_time_s: clock.elapsed().as_secs_f64() })
}

/// Simulate `p` with options `o`, reporting every record to `obs` (nothing is kept in
/// memory but the last record): the initial state by static optimisation at the initial
/// posture, then [`run_loop`].
pub fn simulate_with(p: &Problem, o: &SimOptions, obs: &mut dyn Observer) -> Result<Simulation> {
    super::check_duration(o.t_end_s, o.dt_s).map_err(|(f, r)| SinewError::Invalid {
        path: p.path.clone(),
        field: format!("simulation.{f}"),
        reason: r,
    })?;
    if p.model.n_muscles() == 0 {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "muscles".into(),
            reason: "the model has no muscles: there is nothing to resolve (inspect and validate still work)".into(),
        });
    }
    if !o.resolver.supports_recruitment() && p.recruitment.iter().any(|c| *c != 0.0) {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "resolver.recruitment".into(),
            reason: format!(
                "recruitment terms need a QP resolver; the `{}` resolver has no linear term and would ignore them",
                o.resolver
            ),
        });
    }
    let q0 = initial_posture(p, o.seed)?;
    let initial = InitialState::at_rest_with_loads(&p.model, q0, &p.loads, &p.limits, p.static_opt.cost, &p.name)?;
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let mut x = DVec::zeros(2 * n + m);
    x.rows_mut(0, n).copy_from(&initial.q);
    x.rows_mut(2 * n, m).copy_from(&initial.s);
    let mut resolver = make_resolver(o.resolver, &p.resolver);
    let settings = LoopSettings { t_end_s: o.t_end_s, dt_s: o.dt_s, integrator: o.integrator };
    let out = run_loop(ClosedLoop::new(p, o.dt_s), resolver.as_mut(), &x, &settings, &p.name, obs)?;
    Ok(Simulation {
        options: o.clone(),
        initial,
        trace: Trace { stats: out.stats.clone(), ..Trace::default() },
        stats: out.stats,
        last: out.last,
        wall_time_s: out.wall_time_s,
    })
}

/// Simulate `p` with options `o`, keeping every record in memory (`Simulation::trace`).
pub fn simulate(p: &Problem, o: &SimOptions) -> Result<Simulation> {
    let mut rec = TraceRecorder::default();
    let mut sim = simulate_with(p, o, &mut rec)?;
    rec.trace.stats = sim.stats.clone();
    sim.trace = rec.trace;
    Ok(sim)
}
