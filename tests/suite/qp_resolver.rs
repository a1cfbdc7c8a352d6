//! The QP resolver (method.md §3): agreement with the (weighted) pseudoinverse when nothing
//! constrains it, every bound respected and the torque-rate equation met whenever that is
//! feasible (feasibility decided independently by a phase-1 LP), and the paper experiment.

use crate::common::*;
use clarabel::algebra::CscMatrix;
use clarabel::solver::*;
use sinew::math::SplitMix64;
use sinew::math::{DMat, DVec};
use sinew::model::MuscleLimits;
use sinew::qp::QpBackend;
use sinew::resolver::{
    rate_bounds, InnerProblem, Pinv, PinvSettings, QpResolver, QpSettings, ResolveStatus, Resolver, ResolverKind,
};
use sinew::run::simulate::simulate;
use sinew::sim::Integrator;
use sinew::Problem;

fn boxes(p: &Problem, ip: &InnerProblem) -> (Vec<f64>, Vec<f64>) {
    let st = ip.muscles;
    p.model
        .muscles
        .iter()
        .enumerate()
        .map(|(i, mu)| {
            let b =
                rate_bounds(&mu.hill, &ip.limits[i], st.s[i], st.phi[i], st.l_ce[i], st.length_rate[i], ip.lookahead_s);
            (b.lo, b.hi)
        })
        .unzip()
}

fn rel(a: &DVec, b: &DVec) -> f64 {
    (a - b).amax() / b.amax().max(1e-300)
}

#[test]
fn qp_equals_pseudoinverse_when_no_bound_is_active() {
    for name in ["shoulder.json", "planar_arm.json"] {
        let p = load(name);
        let m = p.model.n_muscles();
        let mut rng = SplitMix64::new(11);
        let limits = wide_limits(m);
        let (mut compared, mut weighted) = (0, 0);
        for trial in 0..300 {
            let ev = random_evaluation(&p, &mut rng);
            let unit = DVec::from_element(m, 1.0);
            let w = if trial % 2 == 0 { unit.clone() } else { DVec::from_fn(m, |_, _| 0.2 + 4.8 * rng.uniform()) };
            let zero = DVec::zeros(m);
            let ip = inner(&p, &ev, &w, &zero, &limits, 1e-3);
            let u_pinv = Pinv::new(PinvSettings::default()).resolve(&ip);
            if u_pinv.status != ResolveStatus::Solved {
                continue;
            }
            // Weighted least norm, written out independently: W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹b.
            let winv = DMat::from_diagonal(&w.map(|x| 1.0 / x));
            let bwb = &ev.b_s * &winv * ev.b_s.transpose();
            let u_wln = &winv * ev.b_s.transpose() * bwb.lu().solve(&ev.b).unwrap();
            assert!(rel(&u_pinv.u, &u_wln) < 1e-8, "{name}: pinv ≠ weighted least norm");
            let (lo, hi) = boxes(&p, &ip);
            let margin = 1e-6 * u_pinv.u.amax();
            if (0..m).any(|i| u_pinv.u[i] <= lo[i] + margin || u_pinv.u[i] >= hi[i] - margin) {
                continue; // a bound would be active: not this test's case
            }
            for backend in [QpBackend::Clarabel, QpBackend::ActiveSet] {
                let u_qp = QpResolver::new(QpSettings { backend, ..Default::default() }).resolve(&ip);
                assert_eq!(u_qp.status, ResolveStatus::Solved, "{name} {backend:?}");
                let e = rel(&u_qp.u, &u_pinv.u);
                assert!(e < 1e-6, "{name} {backend:?} trial {trial}: QP vs pinv relative difference {e}");
            }
            let u_qp = QpResolver::new(QpSettings::default()).resolve(&ip);
            let e = rel(&u_qp.u, &u_pinv.u);
            assert!(e < 1e-6, "{name} trial {trial}: QP vs pinv relative difference {e}\nqp {:?}\npinv {:?}\nlo {lo:?}\nhi {hi:?}\nres {} {}", u_qp.u.as_slice(), u_pinv.u.as_slice(), u_qp.residual, u_pinv.residual);
            compared += 1;
            weighted += (trial % 2) as usize;
        }
        assert!(compared > 150 && weighted > 60, "{name}: only {compared} states compared ({weighted} weighted)");
    }
}

/// Phase-1 LP, independent of the QP code: min Σ(s⁺ + s⁻) s.t. B u + s⁺ − s⁻ = b,
/// lo ≤ u ≤ hi, s ≥ 0. Returns the optimal total violation.
fn lp_violation(b_mat: &DMat, b: &DVec, lo: &[f64], hi: &[f64]) -> f64 {
    let (n, m) = b_mat.shape();
    let nv = m + 2 * n;
    let mut q = vec![0.0; nv];
    for v in q.iter_mut().skip(m) {
        *v = 1.0;
    }
    let p = CscMatrix::new(nv, nv, vec![0; nv + 1], vec![], vec![]);
    let mut dense = DMat::zeros(n + 2 * m + 2 * n, nv);
    let mut rhs = Vec::new();
    for i in 0..n {
        for j in 0..m {
            dense[(i, j)] = b_mat[(i, j)];
        }
        dense[(i, m + i)] = 1.0;
        dense[(i, m + n + i)] = -1.0;
        rhs.push(b[i]);
    }
    let mut r = n;
    for j in 0..m {
        dense[(r, j)] = 1.0;
        rhs.push(hi[j]);
        dense[(r + 1, j)] = -1.0;
        rhs.push(-lo[j]);
        r += 2;
    }
    for k in 0..2 * n {
        dense[(r, m + k)] = -1.0;
        rhs.push(0.0);
        r += 1;
    }
    let (mut colptr, mut rowval, mut nzval) = (vec![0], vec![], vec![]);
    for j in 0..nv {
        for i in 0..dense.nrows() {
            if dense[(i, j)] != 0.0 {
                rowval.push(i);
                nzval.push(dense[(i, j)]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(dense.nrows(), nv, colptr, rowval, nzval);
    let cones = [ZeroConeT(n), NonnegativeConeT(2 * m + 2 * n)];
    let settings = DefaultSettingsBuilder::default().verbose(false).build().unwrap();
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings).unwrap();
    solver.solve();
    assert!(matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved));
    solver.solution.obj_val
}

#[test]
fn qp_respects_every_bound_and_meets_the_equation_whenever_feasible() {
    for name in ["shoulder.json", "planar_arm.json"] {
        let p = load(name);
        let m = p.model.n_muscles();
        let mut rng = SplitMix64::new(12);
        let (mut feasible, mut infeasible) = (0, 0);
        for trial in 0..300 {
            let ev = random_evaluation(&p, &mut rng);
            // Tight limits so that bounds bind: a ≤ 0.3..1, a long look-ahead, a minimum activation.
            let lim = MuscleLimits {
                a_min: 0.01 * rng.uniform(),
                a_max: 0.3 + 0.7 * rng.uniform(),
                force_min_frac: 0.01,
                force_max_frac: 0.6,
                lengthening_max_per_l_opt: 2.0,
                lookahead_s: None,
                window_margin: 0.0,
            };
            let limits = vec![lim; m];
            let w = DVec::from_fn(m, |_, _| 0.5 + rng.uniform());
            let c = DVec::from_fn(m, |i, _| if i == trial % m { 0.01 } else { 0.0 });
            let h = 0.002 + 0.05 * rng.uniform();
            let ip = inner(&p, &ev, &w, &c, &limits, h);
            let (lo, hi) = boxes(&p, &ip);
            let sol = QpResolver::new(QpSettings::default()).resolve(&ip);
            let scale = sol.u.amax().max(1e-3);
            for i in 0..m {
                assert!(
                    sol.u[i] >= lo[i] - 1e-8 * scale && sol.u[i] <= hi[i] + 1e-8 * scale,
                    "{name}: bound {i} violated"
                );
            }
            let viol = lp_violation(&ev.b_s, &ev.b, &lo, &hi);
            let bnorm = ev.b.norm().max(1.0);
            if viol < 1e-9 * bnorm {
                feasible += 1;
                assert_eq!(sol.status, ResolveStatus::Solved, "{name} trial {trial}: feasible but {:?}", sol.status);
                assert!(sol.residual < 1e-6 * bnorm, "{name}: residual {}", sol.residual);
            } else if viol > 1e-5 * bnorm {
                infeasible += 1;
                assert_eq!(sol.status, ResolveStatus::Saturated, "{name} trial {trial}");
                // The best achievable u: its residual is no worse than the LP's L1 optimum allows.
                assert!(sol.residual <= viol * (1.0 + 1e-6), "{name}: residual {} vs LP {viol}", sol.residual);
            }
        }
        assert!(feasible > 30 && infeasible > 30, "{name}: {feasible} feasible, {infeasible} infeasible cases");
    }
}

#[test]
fn paper_experiment_with_the_qp_tracks_and_stays_physiological() {
    let p = load("shoulder.json");
    let target = p.reference.target();
    // The paper's experiment (fixed-step RK4 at 1 ms, every record an evaluation), and the
    // default error-controlled dopri5 whose records come from its dense output.
    for (seed, integrator) in (0..10).flat_map(|s| [(s, Integrator::Rk4), (s, Integrator::Dopri5)]) {
        let mut o = p.sim_options();
        o.seed = seed;
        o.resolver = ResolverKind::Qp;
        o.integrator = integrator;
        let sim = simulate(&p, &o).unwrap();
        let steps = &sim.trace.steps;
        let err =
            |r: &sinew::sim::StepRecord| (0..3).map(|j| (r.q[j] - target[j]).to_degrees().abs()).fold(0.0, f64::max);
        assert!(steps.iter().filter(|r| r.t >= 4.0).all(|r| err(r) < 1.0), "seed {seed}: not within 1° after 4 s");
        assert!(err(steps.last().unwrap()) < 0.05, "seed {seed}: final error {}°", err(steps.last().unwrap()));
        for r in steps {
            if r.status != ResolveStatus::Solved {
                continue;
            }
            assert!(r.v_rate_actual < 0.0, "seed {seed} t = {}: V̇ = {}", r.t, r.v_rate_actual);
            for (i, mu) in p.model.muscles.iter().enumerate() {
                let lim = &p.limits[i];
                assert!(
                    r.activation[i] <= lim.a_max + 1e-6 && r.activation[i] >= lim.a_min - 1e-6,
                    "seed {seed} t = {}: a[{}] = {}",
                    r.t,
                    mu.name,
                    r.activation[i]
                );
                let f = mu.hill.f_max;
                // RK4 lands on the window to round-off; dopri5 holds it to its error control,
                // which keeps a tendon length to ≈ atol + rtol·S (≈ 3e-9 m here), i.e. a force
                // error of up to ~1e-3 N on the shoulder's stiff tendons (measured worst
                // overshoot: 1.7e-4 N = 1.2e-6 F_max, TMAJ, seed 1).
                let tol = match integrator {
                    Integrator::Rk4 => 1e-6 * f,
                    _ => 1e-5 * f,
                };
                assert!(
                    r.phi[i] >= lim.force_min(&mu.hill) - tol && r.phi[i] <= lim.force_max(&mu.hill) + tol,
                    "seed {seed} ({integrator:?}) t = {}: force of {} = {} N",
                    r.t,
                    mu.name,
                    r.phi[i]
                );
            }
        }
        let solved = steps.iter().filter(|r| r.status == ResolveStatus::Solved).count();
        assert!(solved * 10 > steps.len() * 9, "seed {seed}: only {solved} of {} steps solved", steps.len());
    }
}

#[test]
fn active_set_back_end_agrees_with_clarabel_on_model_states() {
    // Real B_S, b and physiological boxes (tight limits so bounds bind and some states are
    // infeasible), as opposed to the random matrices of tests/qp_agreement.rs.
    for name in ["shoulder.json", "planar_arm.json"] {
        let p = load(name);
        let m = p.model.n_muscles();
        let mut rng = SplitMix64::new(21);
        let (mut solved, mut saturated) = (0, 0);
        let mut worst_saturated: f64 = 0.0;
        let mut clarabel_inexact = 0;
        let mut fast = QpResolver::new(QpSettings { backend: QpBackend::ActiveSet, ..Default::default() });
        for trial in 0..1000 {
            let ev = random_evaluation(&p, &mut rng);
            let lim = MuscleLimits {
                a_min: 0.0,
                a_max: 0.3 + 0.7 * rng.uniform(),
                force_min_frac: 0.01,
                force_max_frac: 0.6,
                lengthening_max_per_l_opt: 2.0,
                lookahead_s: None,
                window_margin: 0.0,
            };
            let limits = vec![lim; m];
            let w = DVec::from_fn(m, |_, _| 0.5 + rng.uniform());
            let c = DVec::zeros(m);
            let ip = inner(&p, &ev, &w, &c, &limits, 0.002 + 0.05 * rng.uniform());
            let a = fast.resolve(&ip);
            let b = QpResolver::new(QpSettings::default()).resolve(&ip);
            assert_eq!(a.status, b.status, "{name} trial {trial}");
            let scale = b.u.amax().max(1e-6);
            let du = (&a.u - &b.u).amax() / scale;
            let obj = |u: &DVec| (0..m).map(|i| 0.5 * w[i] * u[i] * u[i]).sum::<f64>();
            let dobj = (obj(&a.u) - obj(&b.u)).abs() / obj(&b.u).max(1e-12);
            if a.status == ResolveStatus::Solved {
                if du >= 1e-6 || dobj >= 1e-6 {
                    // Only allowed where clarabel's interior-point answer is the inexact one.
                    let (lo, hi) = boxes(&p, &ip);
                    let qp = sinew::qp::BoxEqQp {
                        w: w.as_slice(),
                        c: c.as_slice(),
                        b_mat: &ev.b_s,
                        b: ev.b.as_slice(),
                        lo: &lo,
                        hi: &hi,
                    };
                    let (ka, kb) = (sinew::qp::kkt_violation(&qp, &a.u), sinew::qp::kkt_violation(&qp, &b.u));
                    assert!(
                        ka < 1e-10 && ka < kb && obj(&a.u) <= obj(&b.u) * (1.0 + 1e-12),
                        "{name} trial {trial}: Δu/|u| = {du:e}, KKT active set {ka:e}, clarabel {kb:e}"
                    );
                    clarabel_inexact += 1;
                }
            } else {
                // Infeasible: both return the best achievable u; the residuals must agree.
                let dr = (a.residual - b.residual).abs() / b.residual.max(1e-12);
                worst_saturated = worst_saturated.max(du);
                assert!(dr < 1e-6, "{name} trial {trial}: residuals {} vs {}", a.residual, b.residual);
            }
            match a.status {
                ResolveStatus::Solved => solved += 1,
                ResolveStatus::Saturated => saturated += 1,
                ResolveStatus::Failed(ref r) => panic!("{name}: failed: {r}"),
            }
        }
        println!("{name}: {solved} solved ({clarabel_inexact} where clarabel is the less exact), {saturated} saturated; worst Δu/|u| among saturated {worst_saturated:e}");
        assert!(clarabel_inexact * 50 <= solved, "{name}: {clarabel_inexact} disagreements");
        assert!(solved > 100 && saturated > 100, "{name}: {solved} solved, {saturated} saturated");
        assert_eq!(fast.fallbacks(), 0, "{name}: the active-set back end needed clarabel");
    }
}
