//! `cargo build --release --example profile_runs`: the default pinv and QP runs of the
//! paper's 5 s shoulder problem (problems/shoulder.json, its settings, no observer),
//! repeated, for a profiler (`perf record -g --call-graph dwarf`). Arguments: the number of
//! repetitions (default 100) and `pinv`, `qp` or `both` (default).

use sinew::resolver::ResolverKind;
use sinew::run::simulate::simulate_with;
use sinew::sim::SimOptions;
use sinew::Problem;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/shoulder.json");
    let p = Problem::from_file(path)?;
    let mut args = std::env::args().skip(1);
    let reps: usize = args.next().map_or(Ok(100), |a| a.parse())?;
    let which = args.next().unwrap_or_else(|| "both".into());
    let kinds: &[ResolverKind] = match which.as_str() {
        "pinv" => &[ResolverKind::Pinv],
        "qp" => &[ResolverKind::Qp],
        _ => &[ResolverKind::Pinv, ResolverKind::Qp],
    };
    for &kind in kinds {
        let o = SimOptions { resolver: kind, ..p.sim_options() };
        let (mut best, mut stats, mut last_q) = (f64::INFINITY, None, vec![]);
        for _ in 0..reps {
            let run = simulate_with(&p, &o, &mut ())?;
            best = best.min(run.wall_time_s);
            stats = Some(run.stats);
            last_q = run.last.q.as_slice().to_vec();
        }
        let st = stats.ok_or("no repetitions")?;
        let evals = st.evaluations as f64;
        println!(
            "{kind}: {} evaluations, best {:.0} simulated s / s, {:.3} µs per evaluation \
             ({:.3} µs in the resolver, {:.2} iterations), last x = {:?}",
            st.evaluations,
            o.t_end_s / best,
            best * 1e6 / evals,
            st.total_solve_us / evals,
            st.iterations as f64 / evals,
            last_q,
        );
    }
    Ok(())
}
