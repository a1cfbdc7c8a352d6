//! Agreement tests between the active-set and Clarabel back ends.

use nalgebra::{DMatrix, DVector};
use sinew::qp::{
    elastic_kkt_violation, kkt_violation, ActiveSetQp, BoxEqQp, BoxEqQpSolver, ClarabelQp, QpSettings, QpSolution,
    QpStatus,
};

/// SplitMix64: tiny deterministic PRNG.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unif(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unif()
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unif() < p
    }
    fn normal(&mut self) -> f64 {
        let u1 = self.unif().max(1e-300);
        let u2 = self.unif();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
    fn below(&mut self, k: usize) -> usize {
        (self.next_u64() % k as u64) as usize
    }
}

struct Inst {
    w: Vec<f64>,
    c: Vec<f64>,
    bm: DMatrix<f64>,
    b: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    u_star: Vec<f64>,
    feasible_by_construction: bool,
}

impl Inst {
    fn qp(&self) -> BoxEqQp<'_> {
        BoxEqQp { w: &self.w, c: &self.c, b_mat: &self.bm, b: &self.b, lo: &self.lo, hi: &self.hi }
    }
}

/// Random instance with active bounds, fixed variables, zero columns,
/// rank-deficient B and (with probability `p_inf`) perturbed, usually
/// infeasible right-hand sides.
fn make_instance(rng: &mut Rng, n: usize, m: usize, p_inf: f64) -> Inst {
    let inf = f64::INFINITY;
    let w: Vec<f64> = (0..m).map(|_| 10f64.powf(rng.range(-1.0, 1.0))).collect();
    let c: Vec<f64> =
        (0..m).map(|_| if rng.chance(0.1) { rng.range(-1.0, 1.0) } else { rng.range(0.0, 2.0) }).collect();
    let mut bm = DMatrix::from_fn(n, m, |_, _| rng.normal());
    if rng.chance(0.3) {
        let k = 1 + rng.below(2);
        for _ in 0..k {
            let j = rng.below(m);
            bm.column_mut(j).fill(0.0);
        }
    }
    let rank_def = rng.chance(0.15);
    if rank_def {
        let a = rng.range(-2.0, 2.0);
        let r0 = bm.row(0).clone_owned();
        bm.row_mut(n - 1).copy_from(&(r0 * a));
    }
    let mut lo = vec![0.0; m];
    let mut hi = vec![1.0; m];
    for i in 0..m {
        let r = rng.unif();
        if r < 0.55 {
            // muscle activation [0, 1]
        } else if r < 0.65 {
            lo[i] = -inf;
            hi[i] = inf;
        } else if r < 0.75 {
            lo[i] = rng.range(-1.0, 0.0);
            hi[i] = inf;
        } else if r < 0.85 {
            let v = rng.range(0.0, 1.0);
            lo[i] = v;
            hi[i] = v;
        } else {
            lo[i] = rng.range(-1.0, 1.0);
            hi[i] = lo[i] + rng.range(0.1, 2.0);
        }
    }
    let u_star: Vec<f64> = (0..m)
        .map(|i| match (lo[i].is_finite(), hi[i].is_finite()) {
            (true, true) => lo[i] + (hi[i] - lo[i]) * rng.range(0.05, 0.95),
            (true, false) => lo[i] + rng.range(0.0, 1.0),
            _ => rng.normal(),
        })
        .collect();
    let mut b: Vec<f64> = (bm.clone() * DVector::from_column_slice(&u_star)).iter().copied().collect();
    let mut feasible = true;
    if rng.chance(p_inf) {
        feasible = false;
        if rank_def {
            // component outside range(B): left singular vector of the zero singular value
            let svd = bm.clone().svd(true, false);
            let uu = svd.u.unwrap();
            let (kmin, _) =
                svd.singular_values
                    .iter()
                    .enumerate()
                    .fold((0, f64::INFINITY), |a, (k, &s)| if s < a.1 { (k, s) } else { a });
            let t = rng.range(0.5, 2.0);
            for r in 0..n {
                b[r] += t * uu[(r, kmin)];
            }
        } else {
            for br in b.iter_mut() {
                *br += 8.0 * rng.normal();
            }
        }
    }
    Inst { w, c, bm, b, lo, hi, u_star, feasible_by_construction: feasible }
}

fn inf_norm(v: &DVector<f64>) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

fn status_name(s: &QpStatus) -> &'static str {
    match s {
        QpStatus::Solved => "Solved",
        QpStatus::Saturated => "Saturated",
        QpStatus::Failed { .. } => "Failed",
    }
}

/// Checks `sol` (assumed from a reliable back end) via the independent KKT checkers.
fn kkt_of(p: &BoxEqQp, s: &QpSettings, sol: &QpSolution) -> f64 {
    match sol.status {
        QpStatus::Solved => kkt_violation(p, &sol.u),
        QpStatus::Saturated => elastic_kkt_violation(p, &sol.u, s.penalty_for(p)),
        QpStatus::Failed { .. } => f64::INFINITY,
    }
}

#[test]
fn unconstrained_matches_pseudoinverse_and_weighted_formula() {
    let mut rng = Rng(42);
    let s = QpSettings::default();
    let mut asq = ActiveSetQp::new();
    let mut clq = ClarabelQp::new();
    let mut worst = 0.0f64;
    for case in 0..200 {
        let (n, m) = if case % 2 == 0 { (3, 8) } else { (2, 6) };
        let bm = DMatrix::from_fn(n, m, |_, _| rng.normal());
        let bv = DVector::from_fn(n, |_, _| rng.normal());
        let lo = vec![f64::NEG_INFINITY; m];
        let hi = vec![f64::INFINITY; m];
        let c = vec![0.0; m];
        let b: Vec<f64> = bv.iter().copied().collect();
        // W = I: pseudoinverse solution.
        let w = vec![1.0; m];
        let expect = bm.clone().svd(true, true).solve(&bv, 1e-14).unwrap();
        // W != I: W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹b.
        let w2: Vec<f64> = (0..m).map(|_| 10f64.powf(rng.range(-1.0, 1.0))).collect();
        let winv = DMatrix::from_diagonal(&DVector::from_fn(m, |i, _| 1.0 / w2[i]));
        let k = &bm * &winv * bm.transpose();
        let expect2 = &winv * bm.transpose() * k.lu().solve(&bv).unwrap();
        for (wv, ex) in [(&w, &expect), (&w2, &expect2)] {
            let p = BoxEqQp { w: wv, c: &c, b_mat: &bm, b: &b, lo: &lo, hi: &hi };
            for sol in [asq.solve(&p, &s), clq.solve(&p, &s)] {
                assert_eq!(sol.status, QpStatus::Solved, "case {case}");
                let err = inf_norm(&(&sol.u - ex)) / inf_norm(ex).max(1e-300);
                worst = worst.max(err);
                assert!(err <= 1e-8, "case {case}: relative error {err:e}");
            }
        }
    }
    println!("unconstrained: worst relative error {worst:e}");
}

#[test]
fn random_agreement_active_set_vs_clarabel() {
    let cases = 10_000;
    let s = QpSettings::default();
    let mut rng = Rng(0x5EED);
    let mut asq = ActiveSetQp::new();
    let mut clq = ClarabelQp::new();
    let (mut solved, mut saturated, mut as_failed, mut cl_failed) = (0, 0, 0, 0);
    let (mut feas_constr_solved, mut feas_constr) = (0, 0);
    let mut max_du = 0.0f64;
    let mut max_df = 0.0f64;
    let mut max_kkt_as = 0.0f64;
    let mut mismatches = Vec::new();
    let mut fallback_worst = 0.0f64;
    let mut iters_as = 0usize;
    for case in 0..cases {
        let (n, m) = if case % 2 == 0 { (3, 8) } else { (2, 6) };
        let inst = make_instance(&mut rng, n, m, 0.25);
        let p = inst.qp();
        // Alternate warm-started and cold active-set solves.
        if case % 3 == 0 {
            asq.reset();
        }
        let a = asq.solve(&p, &s);
        let c = clq.solve(&p, &s);
        iters_as += a.iterations;
        if inst.feasible_by_construction {
            feas_constr += 1;
            if a.status == QpStatus::Solved {
                feas_constr_solved += 1;
            }
        }
        if matches!(c.status, QpStatus::Failed { .. }) {
            cl_failed += 1;
            // Clarabel failed: the active-set answer must then be KKT-valid on its own.
            let k = kkt_of(&p, &s, &a);
            assert!(k < 1e-6, "case {case}: clarabel failed ({:?}) and active set kkt {k:e}", c.status);
            continue;
        }
        if matches!(a.status, QpStatus::Failed { .. }) {
            as_failed += 1;
            // Fallback to clarabel: must be a valid KKT point.
            let k = kkt_of(&p, &s, &c);
            fallback_worst = fallback_worst.max(k);
            assert!(k < 1e-6, "case {case}: fallback clarabel kkt {k:e}");
            continue;
        }
        match a.status {
            QpStatus::Solved => solved += 1,
            _ => saturated += 1,
        }
        if a.status == QpStatus::Solved {
            max_kkt_as = max_kkt_as.max(kkt_violation(&p, &a.u));
        }
        let scale = inf_norm(&a.u).max(1.0);
        let du = inf_norm(&(&a.u - &c.u)) / scale;
        let df = (a.objective - c.objective).abs() / a.objective.abs().max(1.0);
        if std::env::var("QP_DEBUG").is_ok()
            && (du > 1e-6 || (a.status == QpStatus::Solved && kkt_violation(&p, &a.u) > 1e-8))
        {
            let rho = s.penalty_for(&p);
            eprintln!(
                "case {case} {} du={du:e} elobjAS-CL={:e} ekktAS={:e} ekktCL={:e} kktAS={:e} kktCL={:e}\n uA={:?}\n uC={:?}\n lo={:?}\n hi={:?}",
                status_name(&a.status),
                p.elastic_objective(a.u.as_slice(), rho) - p.elastic_objective(c.u.as_slice(), rho),
                elastic_kkt_violation(&p, &a.u, rho),
                elastic_kkt_violation(&p, &c.u, rho),
                kkt_violation(&p, &a.u),
                kkt_violation(&p, &c.u),
                a.u.as_slice(),
                c.u.as_slice(),
                inst.lo,
                inst.hi
            );
        }
        if a.status != c.status || du > 1e-6 || df > 1e-6 {
            mismatches.push(format!(
                "case {case} (n={n},m={m}): AS {} vs CL {} du={du:e} df={df:e} resAS={:e} resCL={:e} objAS={:e} objCL={:e} kktAS={:e} kktCL={:e}",
                status_name(&a.status),
                status_name(&c.status),
                a.residual,
                c.residual, a.objective, c.objective, kkt_violation(&p, &a.u), kkt_violation(&p, &c.u)
            ));
        } else {
            max_du = max_du.max(du);
            max_df = max_df.max(df);
        }
    }
    println!(
        "random agreement over {cases}: Solved {solved}, Saturated {saturated}, \
         active-set Failed {as_failed}, clarabel Failed {cl_failed}"
    );
    println!(
        "  feasible-by-construction {feas_constr} (active set Solved {feas_constr_solved}); \
         max |du|/max(1,|u|) {max_du:e}, max rel objective diff {max_df:e}, \
         max active-set KKT {max_kkt_as:e}, worst fallback KKT {fallback_worst:e}, \
         mean active-set iterations {:.2}",
        iters_as as f64 / cases as f64
    );
    for msg in mismatches.iter().take(20) {
        println!("  MISMATCH {msg}");
    }
    assert!(mismatches.is_empty(), "{} mismatches", mismatches.len());
    assert_eq!(feas_constr, feas_constr_solved, "feasible instances not all Solved");
    assert!(as_failed * 1000 <= cases, "too many active-set failures: {as_failed}");
    assert!(cl_failed * 1000 <= cases, "too many clarabel failures: {cl_failed}");
    assert!(saturated > cases / 10, "generator produced too few infeasible cases");
    assert!(max_kkt_as < 1e-8, "active-set KKT violation {max_kkt_as:e}");
}

#[test]
fn feasible_instances_satisfy_constraints() {
    let s = QpSettings::default();
    let mut rng = Rng(7);
    let mut asq = ActiveSetQp::new();
    let mut clq = ClarabelQp::new();
    for case in 0..2000 {
        let (n, m) = if case % 2 == 0 { (3, 8) } else { (2, 6) };
        let inst = make_instance(&mut rng, n, m, 0.0);
        assert!(inst.feasible_by_construction);
        let p = inst.qp();
        // The constructed point is feasible (sanity of the construction itself).
        assert!(p.residual(&inst.u_star) <= 1e-12 * (1.0 + p.b.iter().map(|x| x.abs()).sum::<f64>()));
        let solvers: [&mut dyn BoxEqQpSolver; 2] = [&mut asq, &mut clq];
        for (k, solver) in solvers.into_iter().enumerate() {
            let sol = solver.solve(&p, &s);
            assert_eq!(sol.status, QpStatus::Solved, "case {case} solver {k}");
            // Independent residual computation with nalgebra.
            let r = &inst.bm * &sol.u - DVector::from_column_slice(&inst.b);
            assert!(r.norm() <= 1e-8, "case {case} solver {k}: residual {:e}", r.norm());
            for i in 0..m {
                assert!(inst.lo[i] <= sol.u[i] && sol.u[i] <= inst.hi[i], "case {case} solver {k}: bound {i} violated");
            }
            // Optimality: no feasible point along u* − u improves the objective.
            let f = p.objective(sol.u.as_slice());
            for t in [1e-3, 1e-2, 0.1, 0.5, 1.0] {
                let v: Vec<f64> = (0..m).map(|i| sol.u[i] + t * (inst.u_star[i] - sol.u[i])).collect();
                assert!(p.objective(&v) >= f - 1e-9 * f.abs().max(1.0), "case {case} solver {k}");
            }
        }
    }
}

#[test]
fn rank_deficient_inconsistent_gives_elastic_solution() {
    // B = [[1,1],[1,1]], b = [0,1]: infeasible. Elastic: min ½|u|² + ½ρ(s² + (s−1)²), s = u₁+u₂
    // ⇒ u₁ = u₂ = t with 2t·(1/ρ... ) ≈ s/2, s = 2ρ/(1+4ρ)·... → s → ½ as ρ → ∞.
    let bm = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    let (w, c, b) = ([1.0, 1.0], [0.0, 0.0], [0.0, 1.0]);
    let (lo, hi) = ([f64::NEG_INFINITY; 2], [f64::INFINITY; 2]);
    let p = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: &b, lo: &lo, hi: &hi };
    let s = QpSettings::default();
    let rho = s.penalty_for(&p);
    // Exact: u = t(1,1), stationarity t + ρ(2·2t − 1) = 0 ⇒ t = ρ/(1 + 4ρ).
    let t = rho / (1.0 + 4.0 * rho);
    for sol in [ActiveSetQp::new().solve(&p, &s), ClarabelQp::new().solve(&p, &s)] {
        assert_eq!(sol.status, QpStatus::Saturated);
        assert!((sol.u[0] - t).abs() < 1e-8 && (sol.u[1] - t).abs() < 1e-8, "{:?}", sol.u);
        assert!((sol.residual - 0.5f64.sqrt()).abs() < 1e-5);
    }
}

#[test]
fn invalid_input_fails_without_panic_and_warm_start_reuses_set() {
    let bm = DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
    let (w, c, b) = ([1.0, 2.0, 3.0], [1.0, 1.0, 1.0], [0.5, 0.7]);
    let (lo, hi) = ([0.0; 3], [1.0, 0.2, 1.0]);
    let bad_lo = [0.0, 0.3, 0.0];
    let s = QpSettings::default();
    let bad = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: &b, lo: &bad_lo, hi: &hi };
    let mut asq = ActiveSetQp::new();
    let mut clq = ClarabelQp::new();
    for sol in [asq.solve(&bad, &s), clq.solve(&bad, &s)] {
        assert!(matches!(sol.status, QpStatus::Failed { .. }));
        assert_eq!(sol.u, DVector::zeros(3));
    }
    let p = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: &b, lo: &lo, hi: &hi };
    let first = asq.solve(&p, &s);
    let second = asq.solve(&p, &s);
    let reference = clq.solve(&p, &s);
    assert_eq!(first.status, QpStatus::Solved);
    assert_eq!(second.status, QpStatus::Solved);
    assert_eq!(second.iterations, 1, "warm start should need one polish");
    assert!(inf_norm(&(&first.u - &second.u)) < 1e-14);
    assert!(inf_norm(&(&first.u - &reference.u)) < 1e-7);
    asq.reset();
    let third = asq.solve(&p, &s);
    assert!(third.iterations > 1);
    assert!(inf_norm(&(&first.u - &third.u)) < 1e-14);
}

#[test]
fn forced_active_set_failure_falls_back_to_clarabel() {
    // max_iter = 1 makes most cold active-set solves report "cycling"; the caller
    // then uses Clarabel, whose result must be a valid KKT point.
    let tight = QpSettings { max_iter: 1, ..QpSettings::default() };
    let s = QpSettings::default();
    let mut rng = Rng(99);
    let mut asq = ActiveSetQp::new();
    let mut clq = ClarabelQp::new();
    let (mut failed, mut worst) = (0, 0.0f64);
    for case in 0..500 {
        let (n, m) = if case % 2 == 0 { (3, 8) } else { (2, 6) };
        let inst = make_instance(&mut rng, n, m, 0.25);
        let p = inst.qp();
        asq.reset();
        let a = asq.solve(&p, &tight);
        let sol = match &a.status {
            QpStatus::Failed { reason } => {
                assert_eq!(reason, "cycling");
                failed += 1;
                // The failed iterate is still box feasible.
                for i in 0..m {
                    assert!(inst.lo[i] <= a.u[i] && a.u[i] <= inst.hi[i]);
                }
                clq.solve(&p, &s)
            }
            _ => a,
        };
        let k = kkt_of(&p, &s, &sol);
        worst = worst.max(k);
        assert!(k < 1e-6, "case {case}: kkt {k:e} status {:?}", sol.status);
    }
    println!("forced failures: {failed}/500 fell back to clarabel, worst KKT {worst:e}");
    assert!(failed > 100, "max_iter = 1 should make many solves fail");
}

#[test]
fn warm_start_along_a_trajectory_matches_cold_solves() {
    let s = QpSettings::default();
    let mut rng = Rng(3);
    let base = make_instance(&mut rng, 3, 8, 0.0);
    let mut warm = ActiveSetQp::new();
    let mut cold = ActiveSetQp::new();
    let mut polish_only = 0;
    for step in 0..2000 {
        let t = step as f64 * 0.01;
        // Slowly varying right-hand side, sometimes beyond reach (Saturated).
        let amp = 1.0 + 1.5 * (0.3 * t).sin().max(0.0);
        let b: Vec<f64> =
            base.b.iter().enumerate().map(|(k, x)| x * amp * (1.0 + 0.3 * (t + k as f64).sin())).collect();
        let p = BoxEqQp { b: &b, ..base.qp() };
        let a = warm.solve(&p, &s);
        cold.reset();
        let c = cold.solve(&p, &s);
        assert_eq!(a.status, c.status, "step {step}");
        assert!(inf_norm(&(&a.u - &c.u)) <= 1e-9 * inf_norm(&c.u).max(1.0), "step {step}");
        if a.iterations == 1 {
            polish_only += 1;
        }
    }
    println!("trajectory: {polish_only}/2000 warm solves needed only the polish step");
    assert!(polish_only > 1000);
}

/// The dual Newton back end ([`DualNewtonQp`]) against clarabel on the generator's instances
/// (active bounds, fixed and free variables, zero columns, rank-deficient `B`, infeasible
/// right-hand sides), at the sizes of the resolvers (n = 2, 3; m = 6, 8) and at the sizes it
/// is picked for (n = 3 … 23, m = 40 … 400): the same status, `|Δu| ≤ 1e-6` (or a solution at
/// least as good as clarabel's), the KKT conditions of a solved problem met to 1e-8, warm and
/// cold starts; no failure on a feasible problem.
#[test]
fn random_agreement_dual_newton_vs_clarabel() {
    use sinew::qp::DualNewtonQp;
    let s = QpSettings::default();
    let mut rng = Rng(0xD0A1);
    let mut dual = DualNewtonQp::new();
    let mut clq = ClarabelQp::new();
    let (mut failed, mut saturated, mut cases, mut max_du, mut max_kkt) = (0, 0, 0, 0.0f64, 0.0f64);
    let (mut failed_large, mut failed_infeasible) = (0, 0);
    let mut mismatches = Vec::new();
    for case in 0..4000 {
        let (n, m) = if case < 3000 {
            if case % 2 == 0 {
                (3, 8)
            } else {
                (2, 6)
            }
        } else {
            (3 + rng.below(21), 40 + rng.below(361))
        };
        let inst = make_instance(&mut rng, n, m, 0.25);
        let p = inst.qp();
        if case % 3 == 0 {
            dual.reset();
        }
        cases += 1;
        let d = dual.solve(&p, &s);
        let c = clq.solve(&p, &s);
        if matches!(c.status, QpStatus::Failed { .. }) {
            continue;
        }
        if matches!(d.status, QpStatus::Failed { .. }) {
            failed += 1;
            failed_large += usize::from(m > 32);
            failed_infeasible += usize::from(c.status == QpStatus::Saturated);
            continue;
        }
        saturated += usize::from(d.status == QpStatus::Saturated);
        let du = inf_norm(&(&d.u - &c.u)) / inf_norm(&d.u).max(1.0);
        // (The elastic KKT measure scales with ρ ≈ 1e6: checked for Solved results, as for the
        // active set; a saturated result agrees with clarabel's through du.)
        let kkt = if d.status == QpStatus::Solved { kkt_violation(&p, &d.u) } else { 0.0 };
        // Where clarabel's interior point is the less accurate of the two (hundreds of
        // variables), the dual Newton answer must be at least as good: no larger objective.
        let as_good = d.status == QpStatus::Solved && d.objective <= c.objective + 1e-9 * c.objective.abs().max(1.0);
        if d.status != c.status || (du > 1e-6 && !as_good) || kkt > 1e-8 {
            mismatches.push(format!(
                "case {case} (n={n}, m={m}): dual {} vs clarabel {} du={du:e} kkt={kkt:e} res {:e} / {:e}",
                status_name(&d.status),
                status_name(&c.status),
                d.residual,
                c.residual
            ));
        } else {
            max_du = max_du.max(du);
            max_kkt = max_kkt.max(kkt);
        }
    }
    println!(
        "dual Newton over {cases}: {saturated} saturated, {failed} failed ({failed_large} with m > 32, {failed_infeasible} infeasible); max |du| {max_du:e}, max KKT {max_kkt:e}"
    );
    for msg in mismatches.iter().take(20) {
        println!("  MISMATCH {msg}");
    }
    assert!(mismatches.is_empty(), "{} mismatches", mismatches.len());
    // Every feasible problem is solved; on some infeasible ones (rank-deficient `B` with free
    // variables) the dual Newton method finds no certificate and reports a failure, which
    // hands the solve to clarabel (QpBackends), as the active set's cycling does.
    assert_eq!(failed, failed_infeasible, "a feasible problem failed");
    assert!(failed * 100 <= 3 * cases, "too many dual Newton failures: {failed}");
    assert!(saturated > cases / 10, "the generator made too few infeasible cases");
}

/// The default back end keeps the dense active set up to `ACTIVE_SET_MAX_VARIABLES`
/// variables (bit for bit what it solved before) and takes the dual Newton method above.
#[test]
fn the_default_back_end_picks_its_method_by_size() {
    use sinew::qp::{QpBackend, QpBackends, ACTIVE_SET_MAX_VARIABLES};
    let s = QpSettings::default();
    let mut rng = Rng(11);
    for m in [8, ACTIVE_SET_MAX_VARIABLES, ACTIVE_SET_MAX_VARIABLES + 1, 200] {
        let inst = make_instance(&mut rng, 3, m, 0.0);
        let p = inst.qp();
        let mut auto = QpBackends::new(QpBackend::ActiveSet);
        let mut sol = ActiveSetQp::new().solve(&p, &s);
        auto.solve_into(&p, &s, &mut sol);
        let want = if m <= ACTIVE_SET_MAX_VARIABLES {
            ActiveSetQp::new().solve(&p, &s)
        } else {
            sinew::qp::DualNewtonQp::new().solve(&p, &s)
        };
        assert_eq!(sol.status, QpStatus::Solved, "m = {m}");
        assert_eq!(sol.u.as_slice(), want.u.as_slice(), "m = {m}: the method of its size, bit for bit");
    }
}
