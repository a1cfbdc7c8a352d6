//! Closed-loop right-hand side and fixed-step integration (method.md §5).
//!
//! State `x = (q, q̇, S)` (size `2n + m`). At every right-hand-side evaluation (continuous
//! feedback, as in the paper): muscle forces `Φ(S)`, torque `τ = RᵀΦ`, actual acceleration
//! `q̈ = M⁻¹(τ − c − g)`, the backstepping law gives `ζ̇_req`, the resolver gives `u`, and
//! `Ṡ = dL/dt + u`.

use super::initial::{InitialPosture, InitialState, SplitMix64};
use super::trace::{EvalStats, StepRecord, Trace};
use super::Integrator;
use crate::control::{ControlOutput, ReferenceSample};
use crate::error::{Result, SinewError};
use crate::math::{DMat, DVec};
use crate::model::Workspace;
use crate::problem::Problem;
use crate::progress::Progress;
use crate::resolver::{make_resolver, InnerProblem, MuscleState, Resolution, Resolver, ResolverKind};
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
    /// Show a progress bar on stderr (only for runs longer than a second).
    pub progress: bool,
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
            progress: false,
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
}

impl Evaluation {
    /// Buffers sized for problem `p`.
    pub fn new(p: &Problem) -> Self {
        let (n, m) = (p.model.dof(), p.model.n_muscles());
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
            model: Workspace::new(&p.model),
            tau: z(n),
            t_term: z(n),
        }
    }
}

/// The closed loop of one problem: controller, resolver inputs and the right-hand side.
pub struct ClosedLoop<'a> {
    /// The problem.
    pub problem: &'a Problem,
    /// Tension-window look-ahead (s).
    pub lookahead_s: f64,
}

impl<'a> ClosedLoop<'a> {
    /// Closed loop with look-ahead from the limits (default: the step `dt_s`).
    pub fn new(problem: &'a Problem, dt_s: f64) -> Self {
        let lookahead_s = problem.resolver.limits.lookahead_s.unwrap_or(dt_s);
        ClosedLoop { problem, lookahead_s }
    }

    /// Split `x` into `(q, q̇, S)`.
    pub fn split<'x>(&self, x: &'x DVec) -> (&'x [f64], &'x [f64], &'x [f64]) {
        let n = self.problem.model.dof();
        let s = x.as_slice();
        (&s[..n], &s[n..2 * n], &s[2 * n..])
    }

    /// Evaluate the closed loop at `(t, x)` (allocating form of [`ClosedLoop::evaluate_into`]).
    pub fn evaluate(&self, resolver: &mut dyn Resolver, t: f64, x: &DVec) -> Evaluation {
        let mut ev = Evaluation::new(self.problem);
        self.evaluate_into(resolver, t, x, &mut ev);
        ev
    }

    /// Evaluate the closed loop at `(t, x)` into `ev`: the hot path, free of heap allocation
    /// for the pseudoinverse and active-set resolvers.
    pub fn evaluate_into(&self, resolver: &mut dyn Resolver, t: f64, x: &DVec, ev: &mut Evaluation) {
        let p = self.problem;
        let model = &p.model;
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
        p.reference.sample_into(t, &mut ev.reference);
        p.controller.evaluate_into(model, &mut ev.model, q, qd, &ev.tau, &ev.reference, &mut ev.control);
        // b = ζ̇_req − ṘᵀΦ − B_S dL/dt
        ev.b.copy_from(&ev.control.zeta_rate_req);
        ev.b -= &ev.t_term;
        ev.b.gemv(-1.0, &ev.b_s, &ev.muscles.length_rate, 1.0);
        let inner = InnerProblem {
            model,
            b_s: &ev.b_s,
            b: &ev.b,
            muscles: &ev.muscles,
            weights: &p.weights,
            recruitment: &p.recruitment,
            limits: &p.limits,
            lookahead_s: self.lookahead_s,
        };
        let clock = Instant::now();
        resolver.resolve_into(&inner, &mut ev.resolution);
        ev.solve_us = clock.elapsed().as_secs_f64() * 1e6;
        // Ṡ = dL/dt + u (stored in xdot), ζ̇ = ṘᵀΦ + B_S Ṡ.
        ev.xdot.rows_mut(0, n).copy_from_slice(qd);
        ev.xdot.rows_mut(n, n).copy_from(&ev.control.qdd);
        for i in 0..m {
            ev.xdot[2 * n + i] = ev.muscles.length_rate[i] + ev.resolution.u[i];
        }
        ev.zeta_rate.copy_from(&ev.t_term);
        ev.zeta_rate.gemv(1.0, &ev.b_s, &ev.xdot.rows(2 * n, m), 1.0);
        ev.v_rate_actual = p.controller.v_rate_actual(&ev.control, &ev.zeta_rate);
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
    /// Record.
    pub trace: Trace,
    /// Wall time of the integration loop (s).
    pub wall_time_s: f64,
}

/// The initial posture for a seed (rad).
pub fn initial_posture(p: &Problem, seed: u64) -> Result<DVec> {
    let n = p.model.dof();
    match &p.initial {
        InitialPosture::Fixed { q_deg } => Ok(DVec::from_iterator(n, q_deg.iter().map(|x| x.to_radians()))),
        InitialPosture::ReferenceStart => Ok(DVec::from_vec(p.reference.sample(0.0).q)),
        InitialPosture::RandomAroundTarget { spread_deg } => {
            let mut rng = SplitMix64::new(seed);
            let target = p.reference.target();
            let spread = spread_deg.to_radians();
            Ok(DVec::from_iterator(n, target.iter().map(|t| t + spread * (2.0 * rng.uniform() - 1.0))))
        }
    }
}

fn record(ev: &Evaluation, t: f64, x: &DVec, n: usize, m: usize) -> StepRecord {
    StepRecord {
        t,
        q: x.rows(0, n).into_owned(),
        qd: x.rows(n, n).into_owned(),
        q_ref: DVec::from_column_slice(&ev.reference.q),
        s: x.rows(2 * n, m).into_owned(),
        phi: ev.muscles.phi.clone(),
        u: ev.resolution.u.clone(),
        activation: ev.activation.clone(),
        v: ev.control.v,
        v_rate_design: ev.control.v_rate_design,
        v_rate_actual: ev.v_rate_actual,
        zeta_rate_error: (&ev.zeta_rate - &ev.control.zeta_rate_req).norm(),
        status: ev.resolution.status.clone(),
        residual: ev.resolution.residual,
        solve_us: ev.solve_us,
    }
}

/// Fixed-step integration state: the closed loop, its resolver and reused buffers.
struct Stepper<'a> {
    cl: ClosedLoop<'a>,
    resolver: Box<dyn Resolver>,
    ev: Evaluation,
    k: [DVec; 4],
}

impl Stepper<'_> {
    /// Evaluate at `(t, x)`, account it, and keep `ẋ` in slot `slot`. Fails when the state
    /// reaches a singular configuration of the joint chain or stops being finite.
    fn eval(&mut self, t: f64, x: &DVec, stats: &mut EvalStats, slot: usize) -> Result<()> {
        self.cl.evaluate_into(self.resolver.as_mut(), t, x, &mut self.ev);
        stats.add(&self.ev.resolution.status, self.ev.solve_us, self.ev.resolution.iterations);
        if self.ev.control.singular || !self.ev.xdot.iter().all(|v| v.is_finite()) {
            let p = self.cl.problem;
            let n = p.model.dof();
            let q: Vec<f64> = x.rows(0, n).iter().map(|v| (v.to_degrees() * 100.0).round() / 100.0).collect();
            return Err(SinewError::Infeasible {
                context: format!("{}: simulation at t = {t:.4} s", p.name),
                reason: if self.ev.control.singular {
                    format!("M(q) is singular at q = {q:?} deg (a singular configuration of the joint chain, e.g. gimbal lock of three revolutes in series)")
                } else {
                    format!("the state stopped being finite at q = {q:?} deg")
                },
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

/// Most steps one run may take (SHIM, lead replaces): the trace keeps every step.
pub const MAX_STEPS: usize = 10_000_000;

/// Simulate `p` with options `o`.
pub fn simulate(p: &Problem, o: &SimOptions) -> Result<Simulation> {
    if !(o.dt_s.is_finite() && o.dt_s > 0.0 && o.t_end_s.is_finite() && o.t_end_s >= o.dt_s) {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "simulation".into(),
            reason: format!("need 0 < dt_s ≤ t_end_s, got dt_s = {}, t_end_s = {}", o.dt_s, o.t_end_s),
        });
    }
    // SHIM (lead replaces): a cap on the number of steps, checked before anything is allocated.
    let steps_f = (o.t_end_s / o.dt_s).round();
    if steps_f > MAX_STEPS as f64 {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "simulation".into(),
            reason: format!(
                "t_end_s / dt_s = {steps_f:e} steps is more than the limit of {MAX_STEPS} (the trace keeps every step)"
            ),
        });
    }
    let q0 = initial_posture(p, o.seed)?;
    let initial = InitialState::at_rest(&p.model, q0, &p.limits, &p.name)?;
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let mut x = DVec::zeros(2 * n + m);
    x.rows_mut(0, n).copy_from(&initial.q);
    x.rows_mut(2 * n, m).copy_from(&initial.s);
    let steps = (o.t_end_s / o.dt_s).round() as usize;
    let mut trace = Trace {
        joint_names: p.model.chain.joints.iter().map(|j| j.name.clone()).collect(),
        muscle_names: p.model.muscles.iter().map(|mu| mu.name.clone()).collect(),
        steps: Vec::with_capacity(steps + 1),
        stats: EvalStats::default(),
    };
    let dim = 2 * n + m;
    let mut st = Stepper {
        cl: ClosedLoop::new(p, o.dt_s),
        resolver: make_resolver(o.resolver, &p.resolver),
        ev: Evaluation::new(p),
        k: [DVec::zeros(dim), DVec::zeros(dim), DVec::zeros(dim), DVec::zeros(dim)],
    };
    let mut tmp = DVec::zeros(dim);
    let mut progress = Progress::new(o.progress, &format!("{} [{}]", p.name, o.resolver), steps);
    let clock = Instant::now();
    let h = o.dt_s;
    for k in 0..steps {
        let t = k as f64 * h;
        st.eval(t, &x, &mut trace.stats, 0)?;
        trace.steps.push(record(&st.ev, t, &x, n, m));
        st.finish_step(o.integrator, t, h, &mut x, &mut tmp, &mut trace.stats)?;
        progress.tick(k + 1);
    }
    let t_end = steps as f64 * h;
    st.eval(t_end, &x, &mut trace.stats, 0)?;
    trace.steps.push(record(&st.ev, t_end, &x, n, m));
    progress.finish();
    Ok(Simulation { options: o.clone(), initial, trace, wall_time_s: clock.elapsed().as_secs_f64() })
}
