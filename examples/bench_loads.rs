//! `cargo run --release --example bench_loads`: the cost of external loads per closed-loop
//! evaluation (least batch mean, µs), on the shoulder (pinv) and the planar arm's curl-field reach
//! (QP), each without and with its loads.

use sinew::io::loads::LoadSpec;
use sinew::io::problem::ProblemSource;
use sinew::math::DVec;
use sinew::resolver::{make_resolver, ResolverKind};
use sinew::run::simulate::simulate;
use sinew::sim::{Evaluation, SimOptions};
use sinew::Problem;
use std::time::Instant;

/// The least mean wall time (µs) of `f` over 15 batches of `inner` calls: the batch least
/// disturbed by other work on a shared machine.
fn best_batch_us(inner: usize, mut f: impl FnMut()) -> f64 {
    (0..15)
        .map(|_| {
            let c = Instant::now();
            (0..inner).for_each(|_| f());
            c.elapsed().as_secs_f64() * 1e6 / inner as f64
        })
        .fold(f64::INFINITY, f64::min)
}

/// Least µs per evaluation of `p` with `kind`, at the state 0.5 s into a run.
fn per_evaluation(p: &Problem, kind: ResolverKind) -> Result<f64, Box<dyn std::error::Error>> {
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let run = simulate(p, &SimOptions { t_end_s: 0.5, resolver: kind, ..p.sim_options() })?;
    let r = run.trace.steps.last().unwrap();
    let mut x = DVec::zeros(2 * n + m);
    x.rows_mut(0, n).copy_from(&r.q);
    x.rows_mut(n, n).copy_from(&r.qd);
    x.rows_mut(2 * n, m).copy_from(&r.s);
    let cl = p.closed_loop();
    let mut res = make_resolver(kind, &p.resolver);
    let mut ev = Evaluation::for_model(&p.model);
    Ok(best_batch_us(2000, || cl.evaluate_into(res.as_mut(), r.t, std::hint::black_box(&x), &mut ev)))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/");
    let src = ProblemSource::read(std::path::Path::new(&format!("{dir}shoulder.json")))?;
    let shoulder = src.validate()?;
    let mut file = src.file.clone();
    file.loads = serde_json::from_str::<Vec<LoadSpec>>(
        r#"[{"kind": "gravity_assist", "name": "robot", "fraction": 0.5},
            {"kind": "spring_damper", "name": "band", "body": "hand", "point": [0, -0.05, 0],
             "anchor": [0.3, 0.2, 0.1], "stiffness_n_m": 30.0, "damping_n_s_m": 2.0}]"#,
    )?;
    let loaded = Problem::from_parsed(&file, &shoulder.path)?;
    let plain = Problem::from_file(format!("{dir}planar_arm.json"))?;
    let curl = Problem::from_file(format!("{dir}planar_arm_curl.json"))?;
    println!("sinew external-load cost per closed-loop evaluation (release build, one core)\n");
    let row = |label: &str, v: f64| println!("{label:<64} {v:>9.3} µs");
    row("shoulder, pinv, no loads", per_evaluation(&shoulder, ResolverKind::Pinv)?);
    row("shoulder, pinv, gravity_assist + spring_damper (known)", per_evaluation(&loaded, ResolverKind::Pinv)?);
    row("planar arm, QP, no loads", per_evaluation(&plain, ResolverKind::Qp)?);
    row("planar arm, QP, curl velocity_field (known)", per_evaluation(&curl, ResolverKind::Qp)?);
    let clock = Instant::now();
    simulate(&curl, &curl.sim_options())?;
    println!("{:<64} {:>9.3} s", "planar_arm_curl.json, the whole 2 s run (wall time)", clock.elapsed().as_secs_f64());
    Ok(())
}
