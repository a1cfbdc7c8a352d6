//! Placeholder clarabel back end (hard equality, then elastic).
use super::*;
use clarabel::algebra::CscMatrix;
use clarabel::solver::*;

/// clarabel back end.
#[derive(Default)]
pub struct ClarabelQp;

fn solve_once(p: &BoxEqQp, rho: Option<f64>, s: &QpSettings) -> (Vec<f64>, SolverStatus, usize) {
    let m = p.w.len();
    let n = p.b.len();
    let nv = if rho.is_some() { m + n } else { m };
    let mut pdiag: Vec<f64> = p.w.to_vec();
    if let Some(r) = rho {
        pdiag.extend(std::iter::repeat_n(r, n));
    }
    let pm = CscMatrix::new(nv, nv, (0..=nv).collect(), (0..nv).collect(), pdiag);
    let mut q: Vec<f64> = p.c.iter().map(|x| -x).collect();
    q.resize(nv, 0.0);
    // Rows: n equalities, then finite bounds.
    let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nv];
    let mut rhs = Vec::new();
    for i in 0..n {
        for j in 0..m {
            let v = p.b_mat[(i, j)];
            if v != 0.0 {
                rows[j].push((i, v));
            }
        }
        if rho.is_some() {
            rows[m + i].push((i, 1.0));
        }
        rhs.push(p.b[i]);
    }
    let mut r = n;
    for j in 0..m {
        if p.hi[j].is_finite() {
            rows[j].push((r, 1.0));
            rhs.push(p.hi[j]);
            r += 1;
        }
    }
    for j in 0..m {
        if p.lo[j].is_finite() {
            rows[j].push((r, -1.0));
            rhs.push(-p.lo[j]);
            r += 1;
        }
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for col in &rows {
        for &(i, v) in col {
            rowval.push(i);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(r, nv, colptr, rowval, nzval);
    let cones = [ZeroConeT(n), NonnegativeConeT(r - n)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(s.max_iter as u32)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("valid settings");
    match DefaultSolver::new(&pm, &q, &a, &rhs, &cones, settings) {
        Ok(mut solver) => {
            solver.solve();
            let x = solver.solution.x.clone();
            (x, solver.solution.status, solver.solution.iterations as usize)
        }
        Err(_) => (vec![0.0; nv], SolverStatus::Unsolved, 0),
    }
}

impl BoxEqQpSolver for ClarabelQp {
    fn solve(&mut self, p: &BoxEqQp, s: &QpSettings) -> QpSolution {
        let m = p.w.len();
        let finish = |x: &[f64], status: QpStatus, iters: usize| {
            let u = DVec::from_column_slice(&x[..m]);
            let residual = (p.b_mat * &u - DVec::from_column_slice(p.b)).norm();
            let objective =
                0.5 * (0..m).map(|i| p.w[i] * u[i] * u[i]).sum::<f64>() - (0..m).map(|i| p.c[i] * u[i]).sum::<f64>();
            QpSolution { u, status, residual, objective, iterations: iters }
        };
        let (x, st, it) = solve_once(p, None, s);
        let bnorm = p.b.iter().map(|x| x * x).sum::<f64>().sqrt().max(1.0);
        if matches!(st, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            let sol = finish(&x, QpStatus::Solved, it);
            if sol.residual <= s.feas_tol * bnorm * 1e2 {
                return sol;
            }
        }
        let bf2: f64 = p.b_mat.norm_squared().max(1e-300);
        let wmax = p.w.iter().cloned().fold(0.0, f64::max);
        let rho = s.penalty.unwrap_or(1e6 * wmax / bf2 * bf2.max(1.0));
        let (x2, st2, it2) = solve_once(p, Some(rho), s);
        match st2 {
            SolverStatus::Solved | SolverStatus::AlmostSolved => finish(&x2, QpStatus::Saturated, it + it2),
            other => finish(&x2, QpStatus::Failed { reason: format!("clarabel: {other:?}") }, it + it2),
        }
    }
}
