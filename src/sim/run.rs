//! The loop (method.md §5): fixed-step RK4 / Euler, and the error-controlled Dormand–Prince
//! 5(4) pair (`dopri`) whose records stay on the `dt_s` grid through its dense
//! output; every record goes to the observers ([`super::Observer`]).

use super::closed_loop::{ClosedLoop, Evaluation};
use super::observer::{Observer, RunInfo};
use super::trace::{EvalStats, StepRecord};
use super::{dopri, AdaptiveSettings, Integrator, RecordOutputs};
use crate::control::ReferenceSample;
use crate::error::{Result, SinewError};
use crate::math::{all_finite, DVec};
use crate::model::{Loads, Model};
use crate::resolver::{ResolveStatus, Resolver};
use std::time::Instant;

/// Fill `rec` (a reused record) from the evaluation at `(t, x)` of `model`.
fn record_into(rec: &mut StepRecord, ev: &Evaluation, t: f64, x: &DVec, model: &Model) {
    let (n, m) = (model.dof(), model.n_muscles());
    rec.evaluated = true;
    rec.t = t;
    rec.q.copy_from(&x.rows(0, n));
    rec.qd.copy_from(&x.rows(n, n));
    rec.q_ref.copy_from_slice(&ev.reference.q);
    rec.s.copy_from(&x.rows(2 * n, m));
    rec.phi.copy_from(&ev.muscles.phi);
    rec.u.copy_from(&ev.resolution.u);
    let k = x.len() - 2 * n - m;
    if k > 0 {
        rec.actuator_force.copy_from(&x.rows(2 * n + m, k));
        rec.actuator_rate.copy_from(&ev.resolution.f_rate);
        rec.muscle_torque.copy_from(&ev.tau);
        rec.muscle_torque.gemv(-1.0, &ev.actuators.map.d, &rec.actuator_force, 1.0);
    }
    ev.activations_into(model, &mut rec.activation);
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
        loads.write_values(&ev.plant.loads, &mut rec.loads);
    }
}

/// The first non-finite quantity of a record, named for an error message.
fn first_non_finite(rec: &StepRecord, joints: &[String], muscles: &[String]) -> Option<String> {
    // Fast path (every record of a healthy run): one branch-free pass over the values the
    // search below would look at.
    if all_finite(rec.q.as_slice())
        & all_finite(rec.qd.as_slice())
        & all_finite(rec.q_ref.as_slice())
        & all_finite(rec.s.as_slice())
        & all_finite(rec.phi.as_slice())
        & all_finite(rec.u.as_slice())
        & all_finite(rec.activation.as_slice())
        & all_finite(rec.actuator_force.as_slice())
        & all_finite(rec.actuator_rate.as_slice())
        & all_finite(&[rec.v, rec.v_rate_design, rec.v_rate_actual])
    {
        return None;
    }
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
    for (what, v) in [("actuation", &rec.actuator_force), ("actuation rate", &rec.actuator_rate)] {
        if let Some(j) = v.iter().position(|x| !x.is_finite()) {
            return Some(format!("{what} of actuator {j} = {}", v[j]));
        }
    }
    for (what, x) in [("V", rec.v), ("design V̇", rec.v_rate_design), ("actual V̇", rec.v_rate_actual)] {
        if !x.is_finite() {
            return Some(format!("{what} = {x}"));
        }
    }
    None
}

/// Integration state: the closed loop, its resolver and reused buffers.
struct Stepper<'a, 'r> {
    cl: ClosedLoop<'a>,
    resolver: &'r mut dyn Resolver,
    ev: Evaluation,
    /// Stage slopes (RK4 uses the first 4, Dormand–Prince all 7).
    k: [DVec; 7],
    problem_name: &'a str,
}

impl Stepper<'_, '_> {
    /// Evaluate at `(t, x)`, account it, and keep `ẋ` in slot `slot`. Fails when the state
    /// reaches a singular configuration of the joint tree or stops being finite.
    fn eval(&mut self, t: f64, x: &DVec, stats: &mut EvalStats, slot: usize) -> Result<()> {
        self.cl.evaluate_into(self.resolver, t, x, &mut self.ev);
        stats.add(&self.ev.resolution.status, self.ev.solve_us, self.ev.resolution.iterations);
        if self.ev.plant.singular || !self.ev.xdot.iter().all(|v| v.is_finite()) {
            let n = self.cl.model.dof();
            let q = self.cl.model.posture_text(x.rows(0, n).as_slice(), 2);
            let reason = if self.ev.plant.singular {
                format!("M(q) is singular at q = {q} (a singular configuration of the joint tree, e.g. gimbal lock of three revolutes in series)")
            } else {
                let names = self.cl.model.tree.coordinate_names();
                let what = (0..x.len())
                    .find(|&i| !self.ev.xdot[i].is_finite())
                    .map(|i| {
                        if i < n {
                            format!("the velocity of {}", names[i])
                        } else if i < 2 * n {
                            format!("the acceleration of {}", names[i - n])
                        } else if i < 2 * n + self.cl.model.n_muscles() {
                            format!("the tendon-length rate of {}", self.cl.model.muscles[i - 2 * n].name)
                        } else {
                            let j = i - 2 * n - self.cl.model.n_muscles();
                            format!("the actuation rate of {}", self.cl.actuators.items[j].name)
                        }
                    })
                    .unwrap_or_default();
                format!("the state stopped being finite ({what}) at q = {q}")
            };
            return Err(SinewError::Infeasible {
                context: format!("{}: simulation at t = {t:.4} s", self.problem_name),
                reason,
            });
        }
        self.k[slot].copy_from(&self.ev.xdot);
        Ok(())
    }

    /// Finish the fixed step of `h` from `t` whose first evaluation ([`Stepper::eval`] into
    /// slot 0) is done; `tmp` is a buffer of the state's size.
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
            // (`dopri5` runs its own loop, `adaptive_loop`, and never comes here.)
            Integrator::Rk4 | Integrator::Dopri5 => {
                for (slot, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
                    tmp.copy_from(x);
                    tmp.axpy(c * h, &self.k[slot - 1], 1.0);
                    self.eval(t + c * h, tmp, stats, slot)?;
                }
                let [k1, k2, k3, k4, ..] = &self.k;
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
    /// Step (s): the fixed step of `rk4` and `euler`, the record step of every integrator.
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
    /// Of `wall_time_s`, the time spent on the observers' behalf (s).
    pub recording_wall_time_s: f64,
}

/// What every record passes through before the observers see it: its number and the
/// finiteness check.
struct Emitter<'a> {
    name: &'a str,
    joint_names: Vec<String>,
    muscle_names: Vec<String>,
    /// Wall time spent on the observers' behalf (their `record`).
    observer_time: std::time::Duration,
}

impl Emitter<'_> {
    /// Report record number `index`.
    fn emit(&mut self, rec: &mut StepRecord, index: usize, obs: &mut dyn Observer) -> Result<()> {
        let clock = Instant::now();
        let out = self.emit_timed(rec, index, obs);
        self.observer_time += clock.elapsed();
        out
    }

    fn emit_timed(&mut self, rec: &mut StepRecord, index: usize, obs: &mut dyn Observer) -> Result<()> {
        rec.index = index;
        rec.so_distance = f64::NAN;
        if let Some(what) = first_non_finite(rec, &self.joint_names, &self.muscle_names) {
            return Err(SinewError::Infeasible {
                context: format!("{}: simulation at t = {:.4} s", self.name, rec.t),
                reason: format!("the run stopped being finite: {what}"),
            });
        }
        obs.record(rec)
    }
}

/// The worse of two resolver outcomes (failed over saturated over solved).
fn worse<'s>(a: &'s ResolveStatus, b: &'s ResolveStatus) -> &'s ResolveStatus {
    let rank = |s: &ResolveStatus| match s {
        ResolveStatus::Solved => 0,
        ResolveStatus::Saturated => 1,
        ResolveStatus::Failed(_) => 2,
    };
    if rank(b) > rank(a) {
        b
    } else {
        a
    }
}

/// The record at the fraction `theta` of an accepted adaptive step from record `a` to record
/// `b`, with the state `x` (from the dense output) and the reference at `t` (buffer `r`):
/// `q`, `q̇`, `S`, `q_ref` and the forces `Φ(S)` are those of the state; the outputs that
/// need the resolver (`u`, activations, `V̇`, ζ̇ error, residual) and the external-load
/// columns are interpolated linearly between the two ends; `V` by the cubic Hermite
/// polynomial through the ends' `V` and actual `V̇` (step `h`, `θ' = 1 − θ`):
/// `V(θ) = (1 + 2θ)θ'² V_a + θ²(3 − 2θ) V_b + h θ θ'² V̇_a − h θ² θ' V̇_b`, fourth-order
/// accurate like the dense output of the state; the status is the worse of the two ends',
/// the solve time the nearer end's.
#[allow(clippy::too_many_arguments)]
fn interpolate_record(
    out: &mut StepRecord,
    a: &StepRecord,
    b: &StepRecord,
    theta: f64,
    h: f64,
    t: f64,
    x: &DVec,
    cl: ClosedLoop,
    r: &mut ReferenceSample,
) {
    let (n, m) = (cl.model.dof(), cl.model.n_muscles());
    let lerp = |p: f64, q: f64| p + theta * (q - p);
    out.evaluated = false;
    out.t = t;
    out.q.copy_from(&x.rows(0, n));
    out.qd.copy_from(&x.rows(n, n));
    out.s.copy_from(&x.rows(2 * n, m));
    let k = cl.actuators.len();
    if k > 0 {
        out.actuator_force.copy_from(&x.rows(2 * n + m, k));
        for j in 0..k {
            out.actuator_rate[j] = lerp(a.actuator_rate[j], b.actuator_rate[j]);
        }
        for c in 0..n {
            out.muscle_torque[c] = lerp(a.muscle_torque[c], b.muscle_torque[c]);
        }
    }
    cl.reference.sample_into(t, r);
    out.q_ref.copy_from_slice(&r.q);
    for (i, mu) in cl.model.muscles.iter().enumerate() {
        out.phi[i] = mu.hill.force(out.s[i]);
        out.u[i] = lerp(a.u[i], b.u[i]);
        out.activation[i] = lerp(a.activation[i], b.activation[i]);
    }
    let t1 = 1.0 - theta;
    out.v = (1.0 + 2.0 * theta) * t1 * t1 * a.v
        + theta * theta * (3.0 - 2.0 * theta) * b.v
        + h * theta * t1 * t1 * a.v_rate_actual
        - h * theta * theta * t1 * b.v_rate_actual;
    out.v_rate_design = lerp(a.v_rate_design, b.v_rate_design);
    out.v_rate_actual = lerp(a.v_rate_actual, b.v_rate_actual);
    out.zeta_rate_error = lerp(a.zeta_rate_error, b.zeta_rate_error);
    out.residual = lerp(a.residual, b.residual);
    out.loads.resize(a.loads.len(), 0.0);
    for (o, (p, q)) in out.loads.iter_mut().zip(a.loads.iter().zip(&b.loads)) {
        *o = lerp(*p, *q);
    }
    let status = worse(&a.status, &b.status);
    if out.status != *status {
        out.status.clone_from(status);
    }
    out.solve_us = if theta < 0.5 { a.solve_us } else { b.solve_us };
}

/// The loop: integrate the closed loop `cl` with `resolver` from `x0` (`(q, q̇, S, f)`) under
/// `settings`, reporting every record to `obs` (the first and the last alone when it does
/// not [want them](Observer::wants_records)). Takes only what it uses; `name` labels
/// errors. Refuses runs longer than [`super::MAX_STEPS`] before starting; a state or output
/// that stops being finite ends the run with an error naming the first such quantity and
/// the time (the observers have seen every record before it). `dopri5` runs with the
/// default [`AdaptiveSettings`]; `run_loop_adaptive` takes them.
pub fn run_loop(
    cl: ClosedLoop,
    resolver: &mut dyn Resolver,
    x0: &DVec,
    settings: &LoopSettings,
    name: &str,
    obs: &mut dyn Observer,
) -> Result<LoopOutcome> {
    run_loop_adaptive(cl, resolver, x0, settings, &AdaptiveSettings::default(), name, obs)
}

/// [`run_loop`] with the error control `adaptive` of `dopri5` (unused by the fixed-step
/// integrators).
pub(crate) fn run_loop_adaptive(
    cl: ClosedLoop,
    resolver: &mut dyn Resolver,
    x0: &DVec,
    settings: &LoopSettings,
    adaptive: &AdaptiveSettings,
    name: &str,
    obs: &mut dyn Observer,
) -> Result<LoopOutcome> {
    super::check_run(settings.t_end_s, settings.dt_s, adaptive)
        .map_err(|e| e.within("simulation").in_file(std::path::Path::new(name)))?;
    let (n, m, na) = (cl.model.dof(), cl.model.n_muscles(), cl.actuators.len());
    let steps = (settings.t_end_s / settings.dt_s).round() as usize;
    let dim = cl.state_len();
    if x0.len() != dim {
        return Err(SinewError::Infeasible {
            context: format!("{name}: simulation"),
            reason: format!("the initial state has {} values, the closed loop {dim} (q, q̇, S, f)", x0.len()),
        });
    }
    let mut x = x0.clone();
    let mut st = Stepper {
        cl,
        resolver,
        ev: Evaluation::for_loop(&cl),
        k: std::array::from_fn(|_| DVec::zeros(dim)),
        problem_name: name,
    };
    let mut em = Emitter {
        name,
        joint_names: cl.model.tree.coordinate_names(),
        muscle_names: cl.model.muscles.iter().map(|mu| mu.name.clone()).collect(),
        observer_time: std::time::Duration::ZERO,
    };
    let mut rec = StepRecord::sized(n, m, na);
    let mut tmp = DVec::zeros(dim);
    let mut stats = EvalStats::default();
    obs.start(&RunInfo {
        problem: name.to_string(),
        resolver: st.resolver.kind(),
        records: steps + 1,
        joint_names: em.joint_names.clone(),
        joint_motion_types: cl.model.tree.motion_types().to_vec(),
        muscle_names: em.muscle_names.clone(),
        dt_s: settings.dt_s,
        load_columns: cl.loads.column_names(&em.joint_names),
        actuator_names: cl.actuators.names(),
        actuator_optimal_force: cl.actuators.items.iter().map(|a| a.optimal_force).collect(),
        actuator_columns: cl.actuators.column_names(&cl.model.tree),
    });
    let clock = Instant::now();
    let h = settings.dt_s;
    let result = (|| -> Result<()> {
        if settings.integrator == Integrator::Dopri5 {
            return adaptive_loop(&mut st, &mut em, &mut x, steps, h, adaptive, &mut rec, &mut stats, obs);
        }
        let wants = obs.wants_records();
        for k in 0..=steps {
            let t = k as f64 * h;
            st.eval(t, &x, &mut stats, 0)?;
            if wants || k == 0 || k == steps {
                record_into(&mut rec, &st.ev, t, &x, cl.model);
                record_loads_into(&mut rec, &st.ev, cl.loads);
                em.emit(&mut rec, k, obs)?;
            }
            if k < steps {
                st.finish_step(settings.integrator, t, h, &mut x, &mut tmp, &mut stats)?;
                stats.steps += 1;
            }
        }
        Ok(())
    })();
    let finish = Instant::now();
    obs.finish();
    em.observer_time += finish.elapsed();
    stats.infeasible_targets = st.resolver.infeasible_targets();
    result?;
    Ok(LoopOutcome {
        stats,
        last: rec,
        wall_time_s: clock.elapsed().as_secs_f64(),
        recording_wall_time_s: em.observer_time.as_secs_f64(),
    })
}

/// The Dormand–Prince 5(4) loop ([`super::dopri`]): steps chosen by the error estimate
/// within `[min_step_s, max_step_s]`, records `0..=steps` at `k·dt` from the dense output
/// ([`interpolate_record`], or a full evaluation at the record's state with
/// [`RecordOutputs::Evaluated`]), the last one at `steps·dt` exactly. A step that fails the
/// error test is repeated with a smaller step; at the floor `min_step_s` it is accepted and
/// counted (`floor_steps`), and a stage that is not finite (a trial step too large for the
/// dynamics) rejects the step like a failed error test.
#[allow(clippy::too_many_arguments)]
fn adaptive_loop(
    st: &mut Stepper,
    em: &mut Emitter,
    x: &mut DVec,
    steps: usize,
    dt: f64,
    a: &AdaptiveSettings,
    rec: &mut StepRecord,
    stats: &mut EvalStats,
    obs: &mut dyn Observer,
) -> Result<()> {
    let cl = st.cl;
    let (n, m, na) = (cl.model.dof(), cl.model.n_muscles(), cl.actuators.len());
    let dim = cl.state_len();
    let t_final = steps as f64 * dt;
    let mut x_new = DVec::zeros(dim);
    let mut x_rec = DVec::zeros(dim);
    let mut dense = dopri::DenseStep::new(dim);
    let mut rec_a = StepRecord::sized(n, m, na);
    let mut rec_b = StepRecord::sized(n, m, na);
    let mut reference = st.ev.reference.clone();
    // Absolute tolerance per state component: (q, q̇, S), and `atol` on each actuator's
    // control `f / F_opt` (so `atol · F_opt` on its actuation).
    let atol: Vec<f64> = (0..dim)
        .map(|r| match r {
            r if (n..2 * n).contains(&r) => a.atol_velocity,
            r if r >= 2 * n + m => a.atol * cl.actuators.items[r - 2 * n - m].optimal_force,
            _ => a.atol,
        })
        .collect();
    let wants = obs.wants_records();
    let mut ev_rec = match a.record_outputs {
        RecordOutputs::Evaluated => Some(Evaluation::for_loop(&cl)),
        RecordOutputs::Interpolated => None,
    };
    st.eval(0.0, x, stats, 0)?;
    record_into(&mut rec_a, &st.ev, 0.0, x, cl.model);
    record_loads_into(&mut rec_a, &st.ev, cl.loads);
    rec.clone_from(&rec_a);
    em.emit(rec, 0, obs)?;
    let mut next = 1;
    let mut t = 0.0;
    let mut h = dt.min(a.max_step_s).max(a.min_step_s);
    let mut after_rejection = false;
    let mut err_prev = 1e-4;
    // Grid times within this much of a step's end belong to that step.
    let grid_eps = 1e-9 * dt;
    while next <= steps {
        let last = t + 1.01 * h >= t_final;
        if last {
            h = t_final - t;
        }
        let mut stage_error = None;
        for i in 1..7 {
            dopri::stage_state(x, &st.k, h, i, &mut x_new);
            if let Err(e) = st.eval(t + dopri::C[i] * h, &x_new, stats, i) {
                stage_error = Some(e);
                break;
            }
        }
        let at_floor = h <= a.min_step_s * (1.0 + 1e-12);
        let err = match stage_error {
            Some(e) if at_floor => return Err(e),
            Some(_) => f64::INFINITY,
            None => dopri::error_norm(x, &x_new, &st.k, h, a.rtol, &atol),
        };
        if !(err <= 1.0 || at_floor) {
            stats.rejected_steps += 1;
            h = (h * dopri::step_factor(err, err_prev, true)).max(a.min_step_s);
            after_rejection = true;
            continue;
        }
        if err > 1.0 {
            stats.floor_steps += 1;
        }
        stats.steps += 1;
        let t_new = if last { t_final } else { t + h };
        record_into(&mut rec_b, &st.ev, t_new, &x_new, cl.model);
        record_loads_into(&mut rec_b, &st.ev, cl.loads);
        if wants {
            dense.fill(x, &x_new, &st.k, h);
        }
        while next <= steps {
            let tg = next as f64 * dt;
            if tg > t_new + grid_eps {
                break;
            }
            if !wants && next < steps {
                // Nobody looks at the records in between: only the final one is made.
                next += 1;
                continue;
            }
            if (tg - t_new).abs() <= grid_eps {
                rec.clone_from(&rec_b);
                rec.t = tg;
                em.emit(rec, next, obs)?;
            } else {
                let theta = ((tg - t) / h).clamp(0.0, 1.0);
                dense.at(theta, &mut x_rec);
                match ev_rec.as_mut() {
                    Some(ev) => {
                        cl.evaluate_into(st.resolver, tg, &x_rec, ev);
                        stats.record_evaluations += 1;
                        record_into(rec, ev, tg, &x_rec, cl.model);
                        record_loads_into(rec, ev, cl.loads);
                        em.emit(rec, next, obs)?;
                    }
                    None => {
                        interpolate_record(rec, &rec_a, &rec_b, theta, h, tg, &x_rec, cl, &mut reference);
                        em.emit(rec, next, obs)?;
                    }
                }
            }
            next += 1;
        }
        t = t_new;
        x.copy_from(&x_new);
        let [k0, .., k6] = &mut st.k;
        k0.copy_from(k6);
        std::mem::swap(&mut rec_a, &mut rec_b);
        h = (h * dopri::step_factor(err, err_prev, after_rejection)).clamp(a.min_step_s, a.max_step_s);
        after_rejection = false;
        err_prev = err.max(1e-4);
    }
    Ok(())
}
