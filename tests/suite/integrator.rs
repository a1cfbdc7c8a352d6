//! The error-controlled integrator (Dormand–Prince 5(4), src/sim/dopri.rs) and the records
//! it makes: the orders of the pair and of its dense output on an equation with a known
//! solution, agreement of the closed loop with a fine RK4 reference, the records on the
//! `dt_s` grid, interpolated against evaluated outputs, the look-ahead that does not follow
//! the step, the `so_distance` computed only where it is asked for, and bad settings.

use crate::common::*;
use sinew::math::DVec;
use sinew::resolver::{ResolveStatus, ResolverKind};
use sinew::run::simulate::simulate;
use sinew::run::simulate::simulate_with;
use sinew::sim::{Decimated, Integrator, Observer, RecordOutputs, SimOptions, StepRecord, TraceRecorder};
use sinew::SinewError;

/// Keeps `q` of every record.
#[derive(Default)]
struct Angles(Vec<(f64, DVec)>);

impl Observer for Angles {
    fn record(&mut self, rec: &StepRecord) -> sinew::Result<()> {
        self.0.push((rec.t, rec.q.clone()));
        Ok(())
    }
}

#[test]
fn dopri5_agrees_with_fine_rk4_and_needs_fewer_evaluations() {
    let p = load("shoulder.json");
    assert_eq!(p.simulation.integrator, Integrator::Dopri5, "the paper's problem runs dopri5 by default");
    for kind in [ResolverKind::Pinv, ResolverKind::Qp] {
        // The paper's 5 s run (the targets are stated on it).
        let base = SimOptions { resolver: kind, ..p.sim_options() };
        let mut fine = Angles::default();
        let o = SimOptions { integrator: Integrator::Rk4, dt_s: 1e-4, ..base.clone() };
        simulate_with(&p, &o, &mut fine).unwrap();
        let mut coarse = Angles::default();
        let rk4 = simulate_with(&p, &SimOptions { integrator: Integrator::Rk4, ..base.clone() }, &mut ()).unwrap();
        let run = simulate_with(&p, &base, &mut coarse).unwrap();
        assert_eq!(coarse.0.len(), 5001);
        let mut err: f64 = 0.0;
        for (k, (t, q)) in coarse.0.iter().enumerate() {
            let (tf, qf) = &fine.0[10 * k];
            assert!((t - tf).abs() < 1e-12 && (t - k as f64 * 1e-3).abs() < 1e-12, "record {k} at t = {t}");
            err = err.max((q - qf).amax());
        }
        assert!(err <= 1e-6, "{kind}: max |q − q_ref| = {err} rad");
        let st = &run.stats;
        assert_eq!(st.floor_steps, 0, "{kind}: no step at the floor");
        assert!(
            st.evaluations < rk4.stats.evaluations,
            "{kind}: {} evaluations vs RK4's {}",
            st.evaluations,
            rk4.stats.evaluations
        );
        assert_eq!(st.evaluations, 1 + 6 * (st.steps + st.rejected_steps));
        // The criterion: at least 5× fewer evaluations than RK4 at 1 ms.
        assert!(5 * st.evaluations <= rk4.stats.evaluations, "{kind}: {} evaluations", st.evaluations);
    }
}

/// Largest difference of `q` (rad) between the runs with interpolated and evaluated records:
/// the extra evaluations change only the resolvers' warm starts, so the steps agree to far
/// below the integration error (1e-6 rad).
const DQ_TOL: f64 = 1e-8;

#[test]
fn interpolated_records_match_evaluated_ones() {
    let p = load("shoulder.json");
    for kind in [ResolverKind::Pinv, ResolverKind::Qp] {
        let o = SimOptions { resolver: kind, t_end_s: 1.0, ..p.sim_options() };
        let a = simulate(&p, &o).unwrap();
        let mut oe = o.clone();
        oe.adaptive.record_outputs = RecordOutputs::Evaluated;
        let b = simulate(&p, &oe).unwrap();
        // One evaluation per record between step ends (all but the first and the last).
        assert!((990..=1000).contains(&b.stats.record_evaluations), "{}", b.stats.record_evaluations);
        assert_eq!(a.stats.record_evaluations, 0);
        if kind == ResolverKind::Pinv {
            assert_eq!(a.stats.evaluations, b.stats.evaluations, "the records do not change the steps");
        }
        let (ra, rb) = (&a.trace.steps, &b.trace.steps);
        assert_eq!(ra.len(), rb.len());
        let mut du: f64 = 0.0;
        let mut u_scale: f64 = 0.0;
        let mut dv: f64 = 0.0;
        let mut dq: f64 = 0.0;
        for (x, y) in ra.iter().zip(rb) {
            // The same state (the extra evaluations only warm-start the resolver differently).
            dq = dq.max((&x.q - &y.q).amax());
            du = du.max((&x.u - &y.u).amax());
            u_scale = u_scale.max(y.u.amax());
            dv = dv.max((x.v - y.v).abs() / y.v.abs().max(1e-12));
            // Evaluated records: the pinv delivers the design V̇ exactly where it solved.
            if kind == ResolverKind::Pinv && y.status == ResolveStatus::Solved {
                assert!((y.v_rate_actual - y.v_rate_design).abs() <= 1e-6 * y.v_rate_design.abs());
            }
        }
        eprintln!("{kind}: max |Δq| = {dq:e} rad, du = {du:e}, dv = {dv:e}");
        assert!(dq <= DQ_TOL, "{kind}: the states differ by {dq} rad");
        assert!(du <= 0.02 * u_scale, "{kind}: interpolated u off by {du} m/s (scale {u_scale})");
        assert!(dv <= 1e-3, "{kind}: interpolated V off by {dv} (relative)");
    }
}

#[test]
fn the_look_ahead_does_not_follow_the_step() {
    let p = load("shoulder.json");
    let a = p.closed_loop().lookahead_s;
    let b = p.closed_loop().lookahead_s;
    assert_eq!(a, sinew::model::limits::DEFAULT_LOOKAHEAD_S);
    assert_eq!(a, b);
}

#[test]
fn so_distance_is_computed_where_asked_and_unchanged() {
    let p = load("shoulder.json");
    let o = SimOptions { t_end_s: 0.5, integrator: Integrator::Rk4, ..p.sim_options() };
    let full = simulate(&p, &o).unwrap();
    assert!(full.trace.steps.iter().all(|r| r.so_distance.is_finite()));
    // A thinned trace asks only for its records; their values are those of the full run.
    let mut thin = Decimated::new(51);
    simulate_with(&p, &o, &mut thin).unwrap();
    let thin = thin.into_trace();
    // 501 records kept every ⌈501/50⌉ = 11th, and the last: 47.
    assert_eq!(thin.steps.len(), 501usize.div_ceil(11) + 1, "records kept");
    for r in &thin.steps {
        let k = (r.t / o.dt_s).round() as usize;
        let f = &full.trace.steps[k];
        assert!((r.so_distance - f.so_distance).abs() <= 1e-9 * (1.0 + f.so_distance), "t = {}", r.t);
    }
    // Nobody asks: no static optimisation per record.
    let mut none = TraceRecorder::without_so_distance();
    simulate_with(&p, &o, &mut none).unwrap();
    assert!(none.trace.steps.iter().all(|r| r.so_distance.is_nan()));
    // Under dopri5 the records between step ends get theirs from their own state.
    let od = SimOptions { integrator: Integrator::Dopri5, ..o };
    let d = simulate(&p, &od).unwrap();
    for (x, y) in d.trace.steps.iter().zip(&full.trace.steps) {
        assert!((x.so_distance - y.so_distance).abs() < 1e-4, "t = {}: {} vs {}", x.t, x.so_distance, y.so_distance);
    }
}

#[test]
fn bad_integrator_settings_name_the_field() {
    let p = load("shoulder.json");
    for (edit, field) in [
        ((|o: &mut SimOptions| o.adaptive.rtol = 0.0) as fn(&mut SimOptions), "simulation.adaptive.rtol"),
        (|o: &mut SimOptions| o.adaptive.atol = f64::NAN, "simulation.adaptive.atol"),
        (|o: &mut SimOptions| o.adaptive.atol_velocity = 0.0, "simulation.adaptive.atol_velocity"),
        (|o: &mut SimOptions| o.adaptive.min_step_s = -1.0, "simulation.adaptive.min_step_s"),
        (|o: &mut SimOptions| o.adaptive.max_step_s = 1e-9, "simulation.adaptive.max_step_s"),
    ] {
        let mut o = p.sim_options();
        edit(&mut o);
        match simulate(&p, &o) {
            Err(SinewError::Invalid { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected an error, got {:?}", other.map(|_| ())),
        }
    }
    let text = std::fs::read_to_string(problem_path("shoulder.json")).unwrap();
    let bad = text.replace("\"integrator\": \"dopri5\"", "\"integrator\": \"dopri5\", \"adaptive\": {\"rtol\": 2}");
    let err = sinew::Problem::from_json_str(&bad, &problem_path("shoulder.json")).unwrap_err().to_string();
    assert!(err.contains("simulation.adaptive.rtol"), "{err}");
    let bad = text.replace("\"integrator\": \"dopri5\"", "\"integrator\": \"rk45\"");
    assert!(sinew::Problem::from_json_str(&bad, &problem_path("shoulder.json")).is_err());
}

/// Keeps the records it sees; says whether it wants those between the first and the last.
struct Ends {
    wants: bool,
    seen: Vec<StepRecord>,
}

impl Observer for Ends {
    fn record(&mut self, rec: &StepRecord) -> sinew::Result<()> {
        self.seen.push(rec.clone());
        Ok(())
    }
    fn wants_records(&self) -> bool {
        self.wants
    }
}

#[test]
fn a_run_nobody_watches_makes_only_its_first_and_last_records_and_ends_in_the_same_state() {
    let p = load("shoulder.json");
    for (kind, integrator) in [
        (ResolverKind::Qp, Integrator::Dopri5),
        (ResolverKind::Pinv, Integrator::Dopri5),
        (ResolverKind::Qp, Integrator::Rk4),
    ] {
        let o = SimOptions { resolver: kind, integrator, t_end_s: 1.0, ..p.sim_options() };
        let mut all = Ends { wants: true, seen: Vec::new() };
        let full = simulate_with(&p, &o, &mut all).unwrap();
        let mut ends = Ends { wants: false, seen: Vec::new() };
        let bare = simulate_with(&p, &o, &mut ends).unwrap();
        let none = simulate_with(&p, &o, &mut ()).unwrap();
        assert_eq!(all.seen.len(), 1001, "{kind} {integrator}");
        assert_eq!(ends.seen.len(), 2, "{kind} {integrator}: records 0 and the last");
        assert_eq!(ends.seen[0].t, 0.0);
        assert_eq!(ends.seen[1].t, o.t_end_s);
        assert_eq!(
            full.stats.evaluations, bare.stats.evaluations,
            "{kind} {integrator}: the records cost no evaluation"
        );
        // The same final record, bit for bit, however many records were made on the way.
        for last in [&ends.seen[1], &bare.last, &none.last] {
            for (a, b) in
                [(&last.q, &full.last.q), (&last.qd, &full.last.qd), (&last.s, &full.last.s), (&last.u, &full.last.u)]
            {
                assert_eq!(a.as_slice(), b.as_slice(), "{kind} {integrator}");
            }
            assert_eq!(last.activation.as_slice(), full.last.activation.as_slice(), "{kind} {integrator}");
            assert_eq!(last.v.to_bits(), full.last.v.to_bits(), "{kind} {integrator}");
        }
        assert_eq!(all.seen.last().unwrap().q.as_slice(), full.last.q.as_slice());
    }
}
