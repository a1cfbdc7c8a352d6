//! The active set's reduced solve ("polish"), which runs on a compile-time size for n ≤ 6 and on
//! a run-time size above, at every size from 1 to 9: through unconstrained and boxed QPs against
//! the weighted-pseudoinverse formula and clarabel. (The Cholesky kernels' own test at every
//! size is a unit test in `src/math`.)

use crate::common::*;
use nalgebra::{DMatrix, DVector};
use sinew::math::SplitMix64;
use sinew::qp::{kkt_violation, ActiveSetQp, BoxEqQp, BoxEqQpSolver, ClarabelQp, QpSettings, QpStatus};

#[test]
fn the_active_sets_reduced_solve_is_right_at_every_size() {
    let mut rng = SplitMix64::new(11);
    let s = QpSettings::default();
    for n in 1..=9 {
        let m = 2 * n + 2;
        let mut asq = ActiveSetQp::new();
        let mut clq = ClarabelQp::new();
        let mut binding = 0;
        for case in 0..20 {
            let bm = DMatrix::from_vec(n, m, random_vectors(&mut rng, n * m, 1.0));
            let bv = DVector::from_vec(random_vectors(&mut rng, n, 1.0));
            let b: Vec<f64> = bv.iter().copied().collect();
            let w: Vec<f64> = (0..m).map(|_| 10f64.powf(2.0 * rng.uniform() - 1.0)).collect();
            let c = vec![0.0; m];
            // Unconstrained: u = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹b.
            let (lo, hi) = (vec![f64::NEG_INFINITY; m], vec![f64::INFINITY; m]);
            let winv = DMatrix::from_diagonal(&DVector::from_fn(m, |i, _| 1.0 / w[i]));
            let k = &bm * &winv * bm.transpose();
            let expect = &winv * bm.transpose() * k.lu().solve(&bv).expect("full rank");
            let p = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: &b, lo: &lo, hi: &hi };
            let sol = asq.solve(&p, &s);
            assert_eq!(sol.status, QpStatus::Solved, "n = {n}, case {case}");
            let err = (&sol.u - &expect).amax() / expect.amax().max(1e-300);
            assert!(err <= 1e-9, "n = {n}, case {case}: relative error {err:e}");
            // Boxed around the unconstrained answer's middle: some bounds bind.
            let half = 0.5 * expect.amax();
            let (lo, hi) = (vec![-half; m], vec![half; m]);
            let p = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: &b, lo: &lo, hi: &hi };
            let a = asq.solve(&p, &s);
            let r = clq.solve(&p, &s);
            if a.status == QpStatus::Solved && r.status == QpStatus::Solved {
                assert!(kkt_violation(&p, &a.u) <= 1e-8, "n = {n}, case {case}: KKT {:e}", kkt_violation(&p, &a.u));
                let du = (&a.u - &r.u).amax() / a.u.amax().max(1.0);
                assert!(du <= 1e-6, "n = {n}, case {case}: active set and clarabel differ by {du:e}");
                if a.u.iter().any(|u| (u.abs() - half).abs() <= 1e-12 * half) {
                    binding += 1;
                }
            }
        }
        assert!(binding >= 5, "n = {n}: only {binding} of 20 boxed cases solved with a bound binding");
    }
}
