//! `cargo bench`: the hot path of sinew on the shoulder problem — model evaluation, one
//! controller + resolver evaluation per resolver, and one full 5 s closed-loop run per
//! resolver. `cargo run --release --example bench` prints the same figures as a short table.

use criterion::{criterion_group, criterion_main, Criterion};
use sinew::math::DVec;
use sinew::model::Workspace;
use sinew::qp::QpBackend;
use sinew::resolver::{make_resolver, ResolverKind};
use sinew::run::simulate::simulate;
use sinew::sim::{Evaluation, SimOptions};
use sinew::Problem;
use std::hint::black_box;
use std::path::Path;

fn problems() -> (Problem, Problem) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/shoulder.json");
    let src = sinew::io::problem::ProblemSource::read(Path::new(path)).unwrap();
    let base = src.validate().unwrap();
    let mut file = src.file.clone();
    file.resolver.qp.backend = QpBackend::ActiveSet;
    let fast = Problem::from_parsed(&file, Path::new(path)).unwrap();
    (base, fast)
}

fn mid_run_state(p: &Problem) -> (f64, DVec) {
    let run = simulate(p, &SimOptions { t_end_s: 0.5, ..p.sim_options() }).unwrap();
    let r = run.trace.steps.last().unwrap();
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let mut x = DVec::zeros(2 * n + m);
    x.rows_mut(0, n).copy_from(&r.q);
    x.rows_mut(n, n).copy_from(&r.qd);
    x.rows_mut(2 * n, m).copy_from(&r.s);
    (r.t, x)
}

fn bench(c: &mut Criterion) {
    let (base, fast) = problems();
    let (t, x) = mid_run_state(&base);
    let n = base.model.dof();
    let (q, qd) = (x.as_slice()[..n].to_vec(), x.as_slice()[n..2 * n].to_vec());
    let mut ws = Workspace::new(&base.model);
    c.bench_function("model: M, c+g, L, R, dL/dt, dR/dt", |b| {
        b.iter(|| base.model.evaluate_into(black_box(&q), black_box(&qd), &mut ws))
    });
    for (name, p, kind) in [
        ("evaluation: pinv", &base, ResolverKind::Pinv),
        ("evaluation: qp active-set", &fast, ResolverKind::Qp),
        ("evaluation: qp clarabel", &base, ResolverKind::Qp),
    ] {
        let cl = p.closed_loop();
        let mut resolver = make_resolver(kind, &p.resolver);
        let mut ev = Evaluation::for_model(&p.model);
        c.bench_function(name, |b| b.iter(|| cl.evaluate_into(resolver.as_mut(), t, black_box(&x), &mut ev)));
    }
    let mut g = c.benchmark_group("5 s shoulder closed loop");
    g.sample_size(10);
    for (name, p, kind) in [
        ("pinv", &base, ResolverKind::Pinv),
        ("qp active-set", &fast, ResolverKind::Qp),
        ("qp clarabel", &base, ResolverKind::Qp),
    ] {
        let o = SimOptions { resolver: kind, ..p.sim_options() };
        g.bench_function(name, |b| b.iter(|| simulate(p, &o).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
