//! The effort-aware resolver (effort.md): the certificate is kept (q(t), V(t) as with the
//! pseudoinverse, actual V̇ = design V̇), the forces converge to static optimisation at least
//! as fast as e^(−t/(2 T_e)), the physiological limits hold, and a very large T_e reduces it
//! to a QP centred on holding the tendons.

use crate::common::*;
use sinew::math::DVec;
use sinew::qp::QpBackend;
use sinew::qp::{BoxEqQp, BoxEqQpSolver, ClarabelQp, QpSettings as SolverSettings, QpStatus};
use sinew::resolver::{rate_bounds, EffortResolver, EffortSettings, QpSettings, ResolveStatus, Resolver, ResolverKind};
use sinew::run::simulate::simulate;
use sinew::sim::{Integrator, SimOptions, Simulation};
use sinew::Problem;

/// The shoulder with the fast QP back end (the resolver's two QPs per evaluation).
fn shoulder() -> Problem {
    let mut p = load("shoulder.json");
    p.resolver.qp.backend = QpBackend::ActiveSet;
    p
}

fn run(p: &Problem, seed: u64, kind: ResolverKind) -> Simulation {
    // The paper's fixed-step RK4: the runs are compared record by record (V to 1e-6 of V(0)).
    simulate(p, &SimOptions { seed, resolver: kind, integrator: Integrator::Rk4, ..p.sim_options() }).expect("runs")
}

#[test]
fn effort_keeps_the_certificate_and_converges_to_static_optimisation() {
    let p = shoulder();
    for seed in 0..10 {
        let e = run(&p, seed, ResolverKind::Effort);
        let s = sinew::report::summarise(&p, &e);
        assert_eq!(s.resolver_stats.saturated, 0, "seed {seed}: no saturated evaluation");
        let pinv = run(&p, seed, ResolverKind::Pinv);
        // Same motion and Lyapunov function as the pseudoinverse (V to 1e-6 of V(0): the two
        // runs differ only by the integration error of different muscle states, e.g. where the
        // pinv lets a muscle go slack and its force has a kink).
        let v0 = pinv.trace.steps[0].v;
        for (a, b) in e.trace.steps.iter().zip(&pinv.trace.steps) {
            assert!((&a.q - &b.q).amax() < 1e-6, "seed {seed}: q differs at t = {}", a.t);
            assert!((a.v - b.v).abs() <= 1e-6 * v0, "seed {seed}: V differs at t = {}: {} vs {}", a.t, a.v, b.v);
            // Actual V̇ equals the design V̇.
            assert!(
                (a.v_rate_actual - a.v_rate_design).abs() <= 1e-6 * a.v_rate_design.abs().max(1e-9),
                "seed {seed}: V̇ {} vs {} at t = {}",
                a.v_rate_actual,
                a.v_rate_design,
                a.t
            );
        }
        // Limits on every solved step.
        for r in &e.trace.steps {
            if r.status != ResolveStatus::Solved {
                continue;
            }
            for (i, mu) in p.model.muscles.iter().enumerate() {
                let (lim, f) = (&p.limits[i], mu.hill.f_max);
                assert!(r.activation[i] <= lim.a_max + 1e-6 && r.activation[i] >= lim.a_min - 1e-6, "seed {seed}: a");
                assert!(
                    r.phi[i] >= lim.force_min(&mu.hill) - 1e-6 * f && r.phi[i] <= lim.force_max(&mu.hill) + 1e-6 * f
                );
            }
        }
        // The distance from static optimisation falls while the arm settles (the target
        // itself moves with the posture; see the decay test below for the law at rest).
        let d = |t: f64| e.trace.steps.iter().find(|r| r.t >= t - 1e-9).unwrap().so_distance;
        assert!(d(4.0) < d(3.0) && d(5.0) < d(4.0), "seed {seed}: {} {} {}", d(3.0), d(4.0), d(5.0));
        let end = s.distribution.force_distance_from_static_opt.expect("static optimisation at the end");
        assert!(end <= 0.02, "seed {seed}: final distance {end}");
        // The rate-level resolvers drift.
        if seed == 0 {
            let sp = sinew::report::summarise(&p, &pinv);
            assert!(sp.distribution.force_distance_from_static_opt.unwrap() > 0.3);
        }
    }
}

#[test]
fn with_a_very_large_time_constant_effort_is_the_qp_centred_on_holding_the_tendons() {
    // T_e → ∞ leaves u* = −dL/dt: min ½(u + dL/dt)ᵀW(u + dL/dt) − cᵀu over the QP's box and
    // B_S u = b, i.e. the QP resolver's problem with c → c − W dL/dt. Check against clarabel
    // solving that problem directly, on random model states.
    let p = shoulder();
    let mut rng = sinew::math::SplitMix64::new(7);
    let mut effort = EffortResolver::new(
        EffortSettings { time_constant_s: f64::INFINITY },
        QpSettings { backend: QpBackend::ActiveSet, ..QpSettings::default() },
    );
    let mut checked = 0;
    for _ in 0..200 {
        let ev = random_evaluation(&p, &mut rng);
        let ip = sinew::resolver::InnerProblem {
            model: &p.model,
            b_s: &ev.b_s,
            b: &ev.b,
            muscles: &ev.muscles,
            weights: &p.weights,
            recruitment: &p.recruitment,
            limits: &p.limits,
            lookahead_s: 1e-3,
            kinematics: &ev.model.kin,
            torque: &ev.tau,
            static_opt_cost: p.static_opt.cost,
            actuators: None,
        };
        let got = effort.resolve(&ip);
        let m = p.model.n_muscles();
        let st = &ev.muscles;
        let (mut lo, mut hi) = (vec![0.0; m], vec![0.0; m]);
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let b = rate_bounds(&mu.hill, &p.limits[i], st.s[i], st.phi[i], st.l_ce[i], st.length_rate[i], 1e-3);
            (lo[i], hi[i]) = (b.lo, b.hi);
        }
        let c: Vec<f64> = (0..m).map(|i| p.recruitment[i] - p.weights[i] * st.length_rate[i]).collect();
        let qp = BoxEqQp { w: p.weights.as_slice(), c: &c, b_mat: &ev.b_s, b: ev.b.as_slice(), lo: &lo, hi: &hi };
        let reference = ClarabelQp::default().solve(&qp, &SolverSettings::default());
        if reference.status != QpStatus::Solved {
            continue;
        }
        assert_eq!(got.status, ResolveStatus::Solved);
        let scale = reference.u.amax().max(1e-3);
        assert!((&got.u - &reference.u).amax() <= 1e-6 * scale, "{} vs {}", got.u, reference.u);
        checked += 1;
    }
    assert!(checked > 100, "only {checked} feasible states");
    let _ = DVec::zeros(1);
}

#[test]
fn at_rest_the_distance_from_static_optimisation_decays_at_least_like_exp_minus_t_over_2te() {
    // Hold the target posture at rest with forces that produce the right torque but are far
    // from static optimisation: the optimum of another weighting (DELT2 and TMIN avoided).
    // Then w = 0, e = 0, q stays, and only the effort pull acts on the distribution.
    use sinew::sim::{run_loop, LoopSettings, TraceRecorder};
    use sinew::static_opt::{StaticOpt, StaticOptProblem, StaticOptStatus};
    let p = shoulder();
    let te = p.resolver.effort.time_constant_s;
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let q = DVec::from_vec(p.reference.target());
    let kin = p.model.muscle_kinematics(q.as_slice(), &vec![0.0; n]);
    let g = p.model.dynamics(q.as_slice(), &vec![0.0; n]).gravity;
    let mut w = DVec::from_element(m, 1.0);
    w[p.model.muscle_index("DELT2").unwrap()] = 20.0;
    w[p.model.muscle_index("TMIN").unwrap()] = 20.0;
    let other = StaticOptProblem {
        model: &p.model,
        lengths: &kin.length,
        moment_arms: &kin.moment_arms,
        torque: g.as_slice(),
        contractile: None,
        weights: &w,
        limits: &p.limits,
        cost: p.static_opt.cost,
        actuators: None,
    };
    let mut phi0 = DVec::zeros(m);
    assert_eq!(StaticOpt::new(QpBackend::ActiveSet).solve(&other, &mut phi0), StaticOptStatus::Solved);
    let mut x0 = DVec::zeros(2 * n + m);
    x0.rows_mut(0, n).copy_from(&q);
    for (i, mu) in p.model.muscles.iter().enumerate() {
        x0[2 * n + i] = mu.hill.tendon_length(phi0[i]);
    }
    let mut effort = EffortResolver::new(p.resolver.effort.clone(), p.resolver.qp.clone());
    let mut rec =
        sinew::report::so_distance::SoDistance::new(&p.model, &p.limits, p.static_opt.cost, TraceRecorder::default());
    let settings = LoopSettings { t_end_s: 1.0, dt_s: 1e-3, integrator: sinew::sim::Integrator::Rk4 };
    run_loop(p.closed_loop(), &mut effort, &x0, &settings, "decay", &mut rec).unwrap();
    let steps = &rec.inner.trace.steps;
    let d0 = steps[0].so_distance;
    assert!(d0 > 0.05, "the start is far from static optimisation: {d0}");
    for r in steps {
        let bound = d0 * (-r.t / (2.0 * te)).exp();
        assert!(r.so_distance <= bound.max(1e-9), "t = {}: {} > {bound}", r.t, r.so_distance);
        assert!((&r.q - &q).amax() < 1e-9, "the posture is held");
    }
    assert!(steps.last().unwrap().so_distance < 1e-3 * d0);
}
