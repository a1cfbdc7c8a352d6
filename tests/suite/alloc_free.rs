//! The hot path (one controller + resolver evaluation) performs no heap allocation for the
//! shoulder, with the pseudoinverse and with the active-set QP back end, with and without
//! reserve actuators. A counting global
//! allocator (per thread, so parallel tests do not interfere) checks it.

use crate::common::*;
use sinew::math::DVec;
use sinew::qp::QpBackend;
use sinew::resolver::{make_resolver, ResolverKind};
use sinew::run::simulate::simulate;
use sinew::sim::{Evaluation, SimOptions};

#[test]
fn one_evaluation_allocates_nothing() {
    let src = crate::common::source("shoulder.json");
    let base = src.validate().unwrap();
    let mut file = src.file.clone();
    file.resolver.qp.backend = QpBackend::ActiveSet;
    let fast = sinew::Problem::from_parsed(&file, &problem_path("shoulder.json")).unwrap();
    // With a reserve on every joint (issue 32): the unknowns are (u, ḟ), the state carries f.
    let reserves = sinew::io::problem::ActuatorPatch::read(&[], false, Some(2.0), None).unwrap();
    let helped = sinew::io::problem::ProblemSource { file, path: problem_path("shoulder.json") }
        .with_actuators(&reserves)
        .unwrap()
        .validate()
        .unwrap();
    for (p, kind) in [
        (&base, ResolverKind::Pinv),
        (&fast, ResolverKind::Qp),
        (&fast, ResolverKind::Effort),
        (&helped, ResolverKind::Pinv),
        (&helped, ResolverKind::Qp),
        (&helped, ResolverKind::Effort),
    ] {
        // States along a real run, so that bounds activate and the working set changes.
        let run = simulate(p, &SimOptions { t_end_s: 1.0, resolver: kind, ..p.sim_options() }).unwrap();
        let (n, m, k) = (p.model.dof(), p.model.n_muscles(), p.actuators.len());
        let states: Vec<(f64, DVec)> = run
            .trace
            .steps
            .iter()
            .step_by(10)
            .map(|r| {
                let mut x = DVec::zeros(2 * n + m + k);
                x.rows_mut(0, n).copy_from(&r.q);
                x.rows_mut(n, n).copy_from(&r.qd);
                x.rows_mut(2 * n, m).copy_from(&r.s);
                x.rows_mut(2 * n + m, k).copy_from(&r.actuator_force);
                (r.t, x)
            })
            .collect();
        let cl = p.closed_loop();
        let mut resolver = make_resolver(kind, &p.resolver);
        let mut ev = Evaluation::for_loop(&cl);
        cl.evaluate_into(resolver.as_mut(), states[0].0, &states[0].1, &mut ev); // size the buffers
        let before = allocations();
        for (t, x) in &states {
            cl.evaluate_into(resolver.as_mut(), *t, x, &mut ev);
        }
        let used = allocations() - before;
        assert_eq!(used, 0, "{kind} ({k} actuators): {used} heap allocations in {} evaluations", states.len());
        assert!(ev.v_rate_actual < 0.0, "the evaluations did real work");
    }
}
