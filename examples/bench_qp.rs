//! Micro-benchmark on shoulder-shaped problems (m = 8 muscles, n = 3 joint torques).
//!
//! Run with `cargo run --release --example bench_qp`.
//!
//! Problem: `min ½ Σ wᵢ uᵢ² − cᵀu  s.t.  R u = τ, 0 ≤ u ≤ 1`, with moment-arm-like
//! `R = r · F_max` (3×8), `wᵢ = 1` (activation squared) and small `c ≥ 0`.
//! Two scenarios: a smooth torque trajectory (warm start effective, ~10 %
//! of steps demand more torque than reachable → `Saturated`) and independent
//! random torques.

use nalgebra::DMatrix;
use sinew::qp::{ActiveSetQp, BoxEqQp, BoxEqQpSolver, ClarabelQp, QpSettings, QpStatus};
use std::time::Instant;

struct Rng(u64);
impl Rng {
    fn unif(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unif()
    }
}

fn stats(name: &str, mut t: Vec<f64>) {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    let med = t[t.len() / 2];
    let p99 = t[t.len() * 99 / 100];
    println!("{name:<44} n={:>6}  median {med:7.2} µs  mean {mean:7.2} µs  p99 {p99:7.2} µs", t.len());
}

fn run<S: BoxEqQpSolver>(
    solver: &mut S,
    bm: &DMatrix<f64>,
    taus: &[Vec<f64>],
    count: usize,
    w: &[f64],
    c: &[f64],
) -> (Vec<f64>, [usize; 3]) {
    let (lo, hi) = ([0.0; 8], [1.0; 8]);
    let s = QpSettings::default();
    let mut times = Vec::with_capacity(count);
    let mut counts = [0usize; 3];
    for k in 0..count {
        let tau = &taus[k % taus.len()];
        let p = BoxEqQp { w, c, b_mat: bm, b: tau, lo: &lo, hi: &hi };
        let t0 = Instant::now();
        let sol = solver.solve(&p, &s);
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        counts[match sol.status {
            QpStatus::Solved => 0,
            QpStatus::Saturated => 1,
            QpStatus::Failed { .. } => 2,
        }] += 1;
        std::hint::black_box(&sol);
    }
    (times, counts)
}

fn main() {
    let mut rng = Rng(2024);
    // Moment arms (m) × max isometric force (N): 3 DOF shoulder, 8 muscles.
    let fmax: Vec<f64> = (0..8).map(|_| rng.range(200.0, 1500.0)).collect();
    let bm = DMatrix::from_fn(3, 8, |_, j| rng.range(-0.04, 0.04) * fmax[j]);
    let w = vec![1.0; 8];
    let c: Vec<f64> = (0..8).map(|_| rng.range(0.0, 0.05)).collect();

    // Smooth trajectory: τ(t) = R a(t) · g(t), with g > 1 part of the time
    // (torque beyond capacity when a(t) is already large).
    let n_traj = 10_000;
    let traj: Vec<Vec<f64>> = (0..n_traj)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let a: Vec<f64> = (0..8).map(|j| 0.35 + 0.3 * (2.0 * t + j as f64).sin()).collect();
            let g = 1.0 + 3.0 * (0.7 * t).sin().max(0.0).powi(4);
            (0..3).map(|r| g * (0..8).map(|j| bm[(r, j)] * a[j]).sum::<f64>()).collect()
        })
        .collect();
    // Independent random torques (reachable and unreachable mixed).
    let random: Vec<Vec<f64>> = (0..10_000)
        .map(|_| {
            let a: Vec<f64> = (0..8).map(|_| rng.range(0.0, 1.0)).collect();
            let g = rng.range(0.2, 1.6);
            (0..3).map(|r| g * (0..8).map(|j| bm[(r, j)] * a[j]).sum::<f64>()).collect()
        })
        .collect();

    let mut asq = ActiveSetQp::new();
    let (t, k) = run(&mut asq, &bm, &traj, 100_000, &w, &c);
    stats("active set, trajectory (warm start)", t);
    println!("    statuses Solved/Saturated/Failed = {k:?}");
    let mut asq = ActiveSetQp::new();
    let (t, k) = run(&mut asq, &bm, &random, 100_000, &w, &c);
    stats("active set, independent random torques", t);
    println!("    statuses Solved/Saturated/Failed = {k:?}");
    let sub: Vec<Vec<f64>> = traj.iter().step_by(5).cloned().collect();
    for (label, reuse) in [("set up per solve", false), ("one solver, data updated", true)] {
        let mut clq = ClarabelQp::new();
        clq.reuse = reuse;
        let (t, k) = run(&mut clq, &bm, &sub, 2_000, &w, &c);
        stats(&format!("clarabel (polished, {label}), trajectory"), t);
        println!("    statuses Solved/Saturated/Failed = {k:?}");
        let (t, k) = run(&mut clq, &bm, &random, 2_000, &w, &c);
        stats(&format!("clarabel (polished, {label}), random torques"), t);
        println!("    statuses Solved/Saturated/Failed = {k:?}");
    }
}
