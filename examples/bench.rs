//! `cargo run --release --example bench`: a short table of the hot-path figures on this
//! machine (median µs per evaluation, simulated seconds per wall second). `cargo bench` runs
//! the same measurements under criterion.

use sinew::math::DVec;
use sinew::model::Workspace;
use sinew::resolver::qp::QpBackend;
use sinew::resolver::{make_resolver, ResolverKind};
use sinew::sim::{simulate, ClosedLoop, Evaluation, SimOptions};
use sinew::Problem;
use std::time::Instant;

/// Median wall time (µs) of `f` over `reps` repetitions of `inner` calls each.
fn median_us(reps: usize, inner: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let c = Instant::now();
            for _ in 0..inner {
                f();
            }
            c.elapsed().as_secs_f64() * 1e6 / inner as f64
        })
        .collect();
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[t.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/shoulder.json");
    let base = Problem::from_file(path)?;
    let mut fast_file = base.file.clone();
    fast_file.resolver.qp.backend = QpBackend::ActiveSet;
    let fast = Problem::from_parsed(fast_file, std::path::Path::new(path))?;
    let (n, m) = (base.model.dof(), base.model.n_muscles());
    // A state from the middle of a run.
    let run = simulate(&base, &SimOptions { t_end_s: 0.5, ..SimOptions::from_problem(&base) })?;
    let r = run.trace.steps.last().unwrap();
    let mut x = DVec::zeros(2 * n + m);
    x.rows_mut(0, n).copy_from(&r.q);
    x.rows_mut(n, n).copy_from(&r.qd);
    x.rows_mut(2 * n, m).copy_from(&r.s);
    let (q, qd) = (r.q.as_slice().to_vec(), r.qd.as_slice().to_vec());

    println!("sinew hot-path benchmark (shoulder: n = {n} joints, m = {m} muscles; release build, one core)\n");
    println!("{:<52} {:>12}", "figure", "value");
    let row = |label: &str, v: f64, unit: &str| println!("{label:<52} {v:>9.3} {unit}");
    let mut ws = Workspace::new(&base.model);
    row(
        "model: M, c + g, L, R, dL/dt, dR/dt (one pass)",
        median_us(51, 5000, || base.model.evaluate_into(std::hint::black_box(&q), &qd, &mut ws)),
        "µs",
    );
    for (label, p, kind) in [
        ("evaluation (model + controller + resolver): pinv", &base, ResolverKind::Pinv),
        ("evaluation: QP, active-set back end", &fast, ResolverKind::Qp),
        ("evaluation: QP, clarabel back end", &base, ResolverKind::Qp),
    ] {
        let cl = ClosedLoop::new(p, p.simulation.dt_s);
        let mut res = make_resolver(kind, &p.resolver);
        let inner = if label.contains("clarabel") { 50 } else { 5000 };
        let mut ev = Evaluation::new(p);
        row(
            label,
            median_us(21, inner, || cl.evaluate_into(res.as_mut(), r.t, std::hint::black_box(&x), &mut ev)),
            "µs",
        );
    }
    for (label, p, kind) in [
        ("5 s closed loop, pinv", &base, ResolverKind::Pinv),
        ("5 s closed loop, QP (active set)", &fast, ResolverKind::Qp),
        ("5 s closed loop, QP (clarabel)", &base, ResolverKind::Qp),
    ] {
        let reps = if label.contains("clarabel") { 1 } else { 5 };
        let mut best = f64::INFINITY;
        let mut solve = 0.0;
        for seed in 0..reps {
            let o = SimOptions { resolver: kind, seed, ..SimOptions::from_problem(p) };
            let run = simulate(p, &o)?;
            best = best.min(run.wall_time_s);
            solve = run.trace.stats.total_solve_us / run.trace.stats.evaluations as f64;
        }
        row(&format!("{label}: simulated s per wall s"), 5.0 / best, "s/s");
        row(&format!("{label}: mean resolver time per evaluation"), solve, "µs");
    }
    for n in [10, 20, 40] {
        let text = chain_problem(n);
        let path = std::path::Path::new("chain.json");
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let clock = Instant::now();
            let p = Problem::from_json_str(&text, path)?;
            let o = SimOptions { t_end_s: p.simulation.dt_s, ..SimOptions::from_problem(&p) };
            simulate(&p, &o)?;
            best = best.min(clock.elapsed().as_secs_f64());
        }
        row(&format!("set-up, {n}-joint planar chain (incl. Lyapunov)"), best * 1e3, "ms");
    }
    Ok(())
}

/// A planar chain of `n` revolute joints about z (one 0.2 kg link each, 5 cm apart) with an
/// agonist/antagonist pair of constant-arm muscles per joint and a 5° step reference, as JSON.
fn chain_problem(n: usize) -> String {
    let joints: Vec<String> = (0..n)
        .map(|j| {
            format!(r#"{{"name": "j{j}", "origin": [{}, 0, 0], "axis": [0, 0, 1]}}"#, if j == 0 { 0.0 } else { 0.05 })
        })
        .collect();
    let bodies: Vec<String> = (0..n)
        .map(|j| {
            format!(
                r#"{{"name": "link{j}", "joint": "j{j}", "origin": [0, 0, 0], "mass": 0.2, "com": [0.025, 0, 0],
                "inertia": {{"ixx": 1e-4, "iyy": 1e-4, "izz": 1e-4}}}}"#
            )
        })
        .collect();
    let muscles: Vec<String> = (0..2 * n)
        .map(|k| {
            let (j, sign) = (k / 2, if k % 2 == 0 { 1.0 } else { -1.0 });
            let arms: Vec<String> =
                (0..n).map(|i| if i == j { format!("{}", 0.01 * sign) } else { "0".into() }).collect();
            format!(
                r#"{{"name": "m{k}", "f_max": 200, "l_opt": 0.1, "l_slack": 0.05,
                "constant_moment_arms": {{"length_at_zero": 0.15, "moment_arms": [{}]}}}}"#,
                arms.join(", ")
            )
        })
        .collect();
    let fives = vec!["5"; n].join(", ");
    let zeros = vec!["0"; n].join(", ");
    format!(
        r#"{{"name": "chain{n}", "gravity": [0, 0, 0], "joints": [{}], "bodies": [{}], "muscles": [{}],
        "controller": {{"kp": 4.0, "kd": 4.0, "lambda": 1000.0, "gamma": 20000.0}},
        "reference": {{"type": "step", "target_deg": [{fives}]}},
        "initial_state": {{"type": "fixed", "q_deg": [{zeros}]}},
        "resolver": {{"kind": "pinv"}}, "simulation": {{"t_end_s": 0.01, "dt_s": 0.001}}}}"#,
        joints.join(", "),
        bodies.join(", "),
        muscles.join(", ")
    )
}
