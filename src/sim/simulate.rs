//! Closed-loop right-hand side and fixed-step integration (method.md §5).
//!
//! State `x = (q, q̇, S)` (size `2n + m`). At every right-hand-side evaluation (continuous
//! feedback, as in the paper): muscle forces `Φ(S)`, torque `τ = RᵀΦ`, actual acceleration
//! `q̈ = M⁻¹(τ − c − g)`, the backstepping law gives `ζ̇_req`, the resolver gives `u`, and
//! `Ṡ = dL/dt + u`.

use super::initial::{InitialPosture, InitialState, SplitMix64};
use super::trace::{EvalStats, StepRecord, Trace};
use super::Integrator;
use crate::control::ControlOutput;
use crate::error::{Result, SinewError};
use crate::math::{DMat, DVec};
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

/// Everything computed at one right-hand-side evaluation.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// `ẋ = (q̇, q̈, Ṡ)`.
    pub xdot: DVec,
    /// Outer-loop quantities.
    pub control: ControlOutput,
    /// Reference angles (rad).
    pub q_ref: DVec,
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

    /// The muscle state, `B_S` and the outer loop at `(t, x)`, without resolving.
    pub fn evaluate(&self, resolver: &mut dyn Resolver, t: f64, x: &DVec) -> Evaluation {
        let p = self.problem;
        let model = &p.model;
        let (n, m) = (model.dof(), model.n_muscles());
        let (q, qd, s) = self.split(x);
        let dynm = model.dynamics(q, qd);
        let kin = model.muscle_kinematics(q, qd);
        let mut ms = MuscleState {
            s: DVec::from_column_slice(s),
            phi: DVec::zeros(m),
            phi_slope: DVec::zeros(m),
            l_ce: DVec::zeros(m),
            length_rate: kin.length_rate.clone(),
        };
        for (i, mu) in model.muscles.iter().enumerate() {
            ms.phi[i] = mu.hill.force(s[i]);
            ms.phi_slope[i] = mu.hill.force_slope(s[i]);
            ms.l_ce[i] = kin.length[i] - s[i];
        }
        let rt = kin.moment_arms.transpose();
        let tau = &rt * &ms.phi;
        let r = p.reference.sample(t);
        let control = p.controller.evaluate(model, q, qd, &tau, &dynm, &r);
        let t_term = kin.moment_arm_rate.transpose() * &ms.phi;
        let mut b_s = rt;
        for j in 0..m {
            b_s.column_mut(j).scale_mut(ms.phi_slope[j]);
        }
        let b = &control.zeta_rate_req - &t_term - &b_s * &ms.length_rate;
        let inner = InnerProblem {
            model,
            b_s: &b_s,
            b: &b,
            muscles: &ms,
            weights: &p.weights,
            recruitment: &p.recruitment,
            limits: &p.limits,
            lookahead_s: self.lookahead_s,
        };
        let clock = Instant::now();
        let resolution = resolver.resolve(&inner);
        let solve_us = clock.elapsed().as_secs_f64() * 1e6;
        let s_dot = &ms.length_rate + &resolution.u;
        let zeta_rate = &t_term + &b_s * &s_dot;
        let v_rate_actual = p.controller.v_rate_actual(&control, &zeta_rate);
        let activation = DVec::from_iterator(
            m,
            model.muscles.iter().enumerate().map(|(i, mu)| mu.hill.activation(ms.phi[i], ms.l_ce[i], resolution.u[i])),
        );
        let mut xdot = DVec::zeros(2 * n + m);
        xdot.rows_mut(0, n).copy_from_slice(qd);
        xdot.rows_mut(n, n).copy_from(&control.qdd);
        xdot.rows_mut(2 * n, m).copy_from(&s_dot);
        Evaluation {
            xdot,
            control,
            q_ref: DVec::from_vec(r.q),
            muscles: ms,
            b_s,
            b,
            resolution,
            zeta_rate,
            v_rate_actual,
            activation,
            solve_us,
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
        q_ref: ev.q_ref.clone(),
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

/// Simulate `p` with options `o`.
pub fn simulate(p: &Problem, o: &SimOptions) -> Result<Simulation> {
    if !(o.dt_s.is_finite() && o.dt_s > 0.0 && o.t_end_s.is_finite() && o.t_end_s >= o.dt_s) {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "simulation".into(),
            reason: format!("need 0 < dt_s ≤ t_end_s, got dt_s = {}, t_end_s = {}", o.dt_s, o.t_end_s),
        });
    }
    let q0 = initial_posture(p, o.seed)?;
    let initial = InitialState::at_rest(&p.model, q0, &p.limits, &p.name)?;
    let mut resolver = make_resolver(o.resolver, &p.resolver);
    let cl = ClosedLoop::new(p, o.dt_s);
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
    let mut progress = Progress::new(o.progress, &format!("{} [{}]", p.name, o.resolver), steps);
    let clock = Instant::now();
    let h = o.dt_s;
    let mut eval = |t: f64, x: &DVec, stats: &mut EvalStats| {
        let ev = cl.evaluate(resolver.as_mut(), t, x);
        stats.add(&ev.resolution.status, ev.solve_us, ev.resolution.iterations);
        ev
    };
    for k in 0..steps {
        let t = k as f64 * h;
        let e1 = eval(t, &x, &mut trace.stats);
        trace.steps.push(record(&e1, t, &x, n, m));
        x = match o.integrator {
            Integrator::Euler => &x + &e1.xdot * h,
            Integrator::Rk4 => {
                let k1 = e1.xdot;
                let k2 = eval(t + 0.5 * h, &(&x + &k1 * (0.5 * h)), &mut trace.stats).xdot;
                let k3 = eval(t + 0.5 * h, &(&x + &k2 * (0.5 * h)), &mut trace.stats).xdot;
                let k4 = eval(t + h, &(&x + &k3 * h), &mut trace.stats).xdot;
                &x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
            }
        };
        progress.tick(k + 1);
    }
    let t_end = steps as f64 * h;
    let ef = eval(t_end, &x, &mut trace.stats);
    trace.steps.push(record(&ef, t_end, &x, n, m));
    progress.finish();
    Ok(Simulation { options: o.clone(), initial, trace, wall_time_s: clock.elapsed().as_secs_f64() })
}
