//! One closed-loop simulation of a problem (method.md §5): the initial posture and state
//! (static optimisation at the initial posture), then the loop ([`crate::sim::run_loop`])
//! with the problem's closed loop ([`Problem::closed_loop`]).

use crate::error::{Result, SinewError};
use crate::math::{DVec, SplitMix64};
use crate::model::{BodyPoint, MotionType};
use crate::problem::Problem;
use crate::report::so_distance::SoDistance;
use crate::resolver::make_resolver;
use crate::sim::beside::observe_beside;
use crate::sim::{
    run_loop_adaptive, InitialPosture, InitialState, LoopSettings, Observer, SimOptions, Simulation, StepRecord, Trace,
    TraceRecorder,
};
use nalgebra::Vector3;

/// The initial posture for a seed (rad, or m for a translational coordinate).
pub fn initial_posture(p: &Problem, seed: u64) -> Result<DVec> {
    let n = p.model.dof();
    let types = p.model.tree.motion_types();
    match &p.initial {
        InitialPosture::Fixed { q_deg } => {
            Ok(DVec::from_iterator(n, q_deg.iter().zip(types).map(|(x, t)| t.from_display(*x))))
        }
        InitialPosture::ReferenceStart {} | InitialPosture::OnReference {} => {
            Ok(DVec::from_vec(p.reference.sample(0.0).q))
        }
        InitialPosture::RandomAroundTarget { spread_deg, spread_m } => {
            let mut rng = SplitMix64::new(seed);
            let target = p.reference.target();
            // Rotations (and coupled coordinates, angle-like) by `spread_deg`, translations
            // by `spread_m`.
            let spread =
                |t: &MotionType| if *t == MotionType::Translational { *spread_m } else { spread_deg.to_radians() };
            Ok(DVec::from_iterator(
                n,
                target.iter().zip(types).map(|(x, t)| x + spread(t) * (2.0 * rng.uniform() - 1.0)),
            ))
        }
    }
}

/// Simulate `p` with options `o`, reporting every record to `obs` (nothing is kept in
/// memory but the last record): the initial state by static optimisation at the initial
/// posture, then [`crate::sim::run_loop`], with `obs` on a thread beside the loop
/// ([`crate::sim::beside`]: every record in order; its first error ends the run).
pub fn simulate_with(p: &Problem, o: &SimOptions, obs: &mut (dyn Observer + Send)) -> Result<Simulation> {
    if let Some(m) = p.reference.motion() {
        // The run lasts the motion: a motion shorter than one step is the motion's fault.
        let lasts = m.duration();
        if o.t_end_s == lasts && o.dt_s.is_finite() && o.dt_s > lasts {
            return Err(SinewError::Invalid {
                path: m.path.clone(),
                field: "time".into(),
                reason: format!(
                    "the motion lasts {lasts} s, less than one step of the run ({} s; a run follows its motion to the end): give a longer motion or a smaller step (`--dt`, or `simulation.dt_s` in {})",
                    o.dt_s,
                    p.path.display()
                ),
            });
        }
    }
    o.validate().map_err(|e| e.within("simulation").in_file(&p.path))?;
    if p.model.n_muscles() == 0 && p.actuators.is_empty() {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "muscles".into(),
            reason: "the model has no muscles and no actuators: there is nothing to resolve (inspect and validate still work)"
                .into(),
        });
    }
    crate::run::actuation::check_actuated(p)?;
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
    let mut initial = InitialState::at_rest_with_loads(&p.model, &p.actuators, q0, &p.loads, &p.limits, &p.name)?;
    let cl = p.closed_loop();
    let (n, m, k) = (p.model.dof(), p.model.n_muscles(), p.actuators.len());
    let mut x = cl.state(initial.q.as_slice(), &vec![0.0; n], initial.s.as_slice(), initial.actuator_force.as_slice());
    let mut resolver = make_resolver(o.resolver, &p.resolver);
    if let InitialPosture::OnReference {} = p.initial {
        // Moving with the reference, with the forces for the torque the law asks for, Ψ(0).
        let qd0 = DVec::from_vec(p.reference.sample(0.0).qd);
        x.rows_mut(n, n).copy_from(&qd0);
        let psi = cl.evaluate(resolver.as_mut(), 0.0, &x).control.psi;
        initial = InitialState::with_torque(
            &p.model,
            &p.actuators,
            initial.q.clone(),
            Some(qd0),
            Some(psi.as_slice()),
            &p.limits,
            &p.name,
        )?;
        x.rows_mut(2 * n, m).copy_from(&initial.s);
        x.rows_mut(2 * n + m, k).copy_from(&initial.actuator_force);
        resolver = make_resolver(o.resolver, &p.resolver);
    }
    let settings = LoopSettings { t_end_s: o.t_end_s, dt_s: o.dt_s, integrator: o.integrator };
    // The observers on a thread beside the loop, with the `so_distance` they ask for computed
    // in front of them there.
    let wants_records = obs.wants_records();
    let (model, limits, cost, actuators) = (&p.model, &p.limits[..], p.static_opt.cost, &p.actuators);
    let make = move || SoDistance::new(model, limits, cost, obs).with_actuators(actuators);
    let (out, waited) = observe_beside(wants_records, make, |front| {
        run_loop_adaptive(cl, resolver.as_mut(), &x, &settings, &o.adaptive, &p.name, front)
    })?;
    let waited_s = waited.as_secs_f64();
    Ok(Simulation {
        options: o.clone(),
        initial,
        trace: Trace { stats: out.stats.clone(), ..Trace::default() },
        stats: out.stats,
        last: out.last,
        wall_time_s: out.wall_time_s + waited_s,
        recording_wall_time_s: out.recording_wall_time_s + waited_s,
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

/// Records the world positions of body points from each record's `q`.
struct PointPaths<'a> {
    problem: &'a Problem,
    points: Vec<Option<BodyPoint>>,
    paths: Vec<Option<Vec<Vector3<f64>>>>,
}

impl Observer for PointPaths<'_> {
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        let tree = &self.problem.model.tree;
        let f = tree.frames(rec.q.as_slice());
        for (p, path) in self.points.iter().zip(self.paths.iter_mut()) {
            if let (Some(p), Some(path)) = (p, path.as_mut()) {
                path.push(tree.point_position(&f, p));
            }
        }
        Ok(())
    }
}

/// For a problem with unknown point loads: the run without its unknown loads (same options),
/// and in it the path of every unknown load's point, one position per record (`None` for
/// the other loads). Empty when there is no unknown point load (no run is made).
pub fn nominal_point_paths(p: &Problem, o: &SimOptions) -> Result<Vec<Option<Vec<Vector3<f64>>>>> {
    let wanted: Vec<Option<BodyPoint>> =
        p.loads.items.iter().map(|l| if l.known { None } else { l.point().copied() }).collect();
    if wanted.iter().all(Option::is_none) {
        return Ok(Vec::new());
    }
    let mut nominal = p.clone();
    nominal.loads = p.loads.only(true);
    let mut obs =
        PointPaths { problem: p, paths: wanted.iter().map(|w| w.map(|_| Vec::new())).collect(), points: wanted };
    simulate_with(&nominal, o, &mut obs)?;
    Ok(obs.paths)
}
