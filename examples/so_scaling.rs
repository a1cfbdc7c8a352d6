//! `cargo run --release --example so_scaling`: static optimisation against the muscle count.
//!
//! The shoulder (problems/shoulder.json, n = 3) grown to m muscles: each of its 8 muscles
//! copied `m / 8` times (the rest spread over the first ones), each copy with `F_max / copies`
//! and its insertion moved by up to ±2 mm (a fixed seed), so that the model stays as strong
//! and the copies differ. For each m the table gives
//!
//! * the static-optimisation QP at the target posture under gravity (`min Σa²`,
//!   `R(q)ᵀ diag(F_max f_L) a = g(q)`, `0 ≤ a ≤ 1`, the activation cost's problem), solved
//!   cold by the dense primal active set, the dual Newton method and clarabel: µs per solve
//!   and the largest `|Δa|` of the dual Newton method from clarabel;
//! * the back end the default picks at that size;
//! * `simulate` of the grown problem for 5 ms with the QP resolver (the initial state by
//!   static optimisation, then the loop with the `so_distance` of every record): wall time.
//!
//! `--max-m M` stops after M muscles (default 1000; 3000 is the largest); the dense active set is skipped above
//! `--dense-max M` muscles (default 500: it takes seconds there); `--write DIR` also writes
//! each grown problem as `DIR/shoulder_<m>.json` (to time the command line on it).

use nalgebra::DMatrix;
use sinew::math::SplitMix64;
use sinew::model::Workspace;
use sinew::qp::{
    ActiveSetQp, BoxEqQp, BoxEqQpSolver, ClarabelQp, DualNewtonQp, QpSettings, QpStatus, ACTIVE_SET_MAX_VARIABLES,
};
use sinew::resolver::ResolverKind;
use sinew::run::simulate::simulate;
use sinew::sim::SimOptions;
use std::path::Path;
use std::time::Instant;

/// The shoulder's problem file with its muscles copied to `m` (see the module docs).
fn grown(m: usize) -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/shoulder.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let base = v["muscles"].as_array().unwrap().clone();
    let k = base.len();
    let mut rng = SplitMix64::new(7);
    let mut muscles = Vec::with_capacity(m);
    for j in 0..m {
        let i = j % k;
        let copies = m / k + usize::from(i < m % k);
        let mut mu = base[i].clone();
        mu["name"] = format!("{}_{}", base[i]["name"].as_str().unwrap(), j / k).into();
        mu["f_max"] = (mu["f_max"].as_f64().unwrap() / copies as f64).into();
        let path = mu["path"].as_array_mut().unwrap();
        let last = path.len() - 1;
        for x in path[last]["point"].as_array_mut().unwrap() {
            *x = (x.as_f64().unwrap() + 0.002 * (2.0 * rng.uniform() - 1.0)).into();
        }
        muscles.push(mu);
    }
    v["muscles"] = muscles.into();
    v["name"] = format!("shoulder_{m}").into();
    v
}

/// Median wall time (µs) of `f` over `reps` calls (at least one).
fn median_us(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let c = Instant::now();
            f();
            c.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[t.len() / 2]
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (max_m, dense_max) = (arg("--max-m", 1000), arg("--dense-max", 500));
    println!("static optimisation of the shoulder grown to m muscles (n = 3; release build, one core)\n");
    println!(
        "{:>6} {:>14} {:>14} {:>14} {:>12} {:>11} {:>18}",
        "m", "active set µs", "dual Newton µs", "clarabel µs", "max |Δa|", "default", "simulate 5 ms (ms)"
    );
    for m in [10, 20, 50, 100, 200, 300, 500, 1000, 3000].into_iter().filter(|m| *m <= max_m) {
        let text = serde_json::to_string(&grown(m))?;
        if let Some(dir) = std::env::args().skip_while(|a| a != "--write").nth(1) {
            std::fs::write(Path::new(&dir).join(format!("shoulder_{m}.json")), &text)?;
        }
        let p = sinew::Problem::from_json_str(&text, Path::new("<grown shoulder>"))?;
        let (n, model) = (p.model.dof(), &p.model);
        let q = p.reference.target();
        let mut ws = Workspace::new(model);
        model.evaluate_into(&q, &vec![0.0; n], &mut ws);
        // B = Rᵀ diag(F_max f_L(L − L_slack)): the torque of unit activations.
        let mut bm = DMatrix::zeros(n, m);
        for (i, mu) in model.muscles.iter().enumerate() {
            let strength = mu.hill.f_max * mu.hill.force_length(ws.kin.length[i] - mu.hill.l_slack);
            for j in 0..n {
                bm[(j, i)] = ws.kin.moment_arms[(i, j)] * strength;
            }
        }
        let (w, c, lo, hi) = (vec![1.0; m], vec![0.0; m], vec![0.0; m], vec![1.0; m]);
        let b: Vec<f64> = ws.bias.iter().copied().collect();
        let qp = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: &b, lo: &lo, hi: &hi };
        let s = QpSettings::default();
        let reps = if m <= 100 { 201 } else { 11 };
        let dense = (m <= dense_max).then(|| {
            median_us(if m <= 100 { 51 } else { 3 }, || {
                std::hint::black_box(ActiveSetQp::new().solve(&qp, &s));
            })
        });
        let dual_us = median_us(reps, || {
            std::hint::black_box(DualNewtonQp::new().solve(&qp, &s));
        });
        let clarabel_us = median_us(if m <= 200 { 11 } else { 3 }, || {
            std::hint::black_box(ClarabelQp::default().solve(&qp, &s));
        });
        let (d, r) = (DualNewtonQp::new().solve(&qp, &s), ClarabelQp::default().solve(&qp, &s));
        assert_eq!(d.status, QpStatus::Solved, "m = {m}: the gravity torque is reachable");
        let da = d.u.iter().zip(r.u.iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let default = if m <= ACTIVE_SET_MAX_VARIABLES { "active set" } else { "dual" };
        let clock = Instant::now();
        let o = SimOptions { t_end_s: 0.005, resolver: ResolverKind::Qp, ..p.sim_options() };
        simulate(&p, &o)?;
        let sim_ms = clock.elapsed().as_secs_f64() * 1e3;
        let dense = dense.map_or("—".to_string(), |t| format!("{t:.1}"));
        println!("{m:>6} {dense:>14} {dual_us:>14.1} {clarabel_us:>14.1} {da:>12.2e} {default:>11} {sim_ms:>18.2}");
    }
    Ok(())
}
