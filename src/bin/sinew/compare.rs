//! `sinew compare`: each resolver on the same problem and seed, side by side.

use crate::args::RunArgs;
use crate::progress::JobsBar;
use crate::report::Report;
use crate::simulate::{limit_warnings, motion_notes};
use anyhow::{bail, Result};
use sinew::io::atomic::{ensure_dir, write_json};
use sinew::run::compare::{Comparison, ComparisonRuns};
use sinew::ResolverKind;
use std::path::Path;

pub fn run(
    problem: &Path,
    resolvers: &[ResolverKind],
    reference_sto: Option<&Path>,
    args: &RunArgs,
    quiet: bool,
) -> Result<Report> {
    let (p, closed_loop) = args.load(problem)?;
    if resolvers.is_empty() {
        bail!("--resolvers: name at least one resolver");
    }
    let o = args.options(&p);
    let dir = args.out_dir(format!("{}-compare", p.name));
    // One resolver at a time through the comparison harness, so that the bar can tell which.
    let bar = JobsBar::new(!quiet, &format!("{} compare", p.name), resolvers.len());
    let mut runs = ComparisonRuns {
        comparison: Comparison { problem: p.name.clone(), runs: Vec::new(), activation_rows: Vec::new() },
        sims: Vec::new(),
        tables: Vec::new(),
    };
    for k in resolvers {
        bar.working_on(k.name());
        let one = sinew::run::compare::compare(&p, std::slice::from_ref(k), &o)?;
        runs.comparison.runs.extend(one.comparison.runs);
        runs.sims.extend(one.sims);
        bar.done_one();
    }
    bar.finish();
    // Each run's summary lists what the closed loop chose, as `simulate`'s does.
    for s in runs.comparison.runs.iter_mut() {
        s.closed_loop = closed_loop.reported();
    }
    let tables = sinew::run::compare::motion_activation_tables(&p, reference_sto)?;
    sinew::run::compare::add_activation_rows(&mut runs, &tables);
    let wrote = if args.no_plots {
        ensure_dir(&dir)?;
        write_json(&dir.join("compare.json"), &runs.comparison)?;
        format!("wrote compare.json to {}\n", dir.display())
    } else {
        let files = sinew::output::compare::write_outputs(&dir, &runs)?;
        format!("wrote compare.json and {} figures to {}\n", files.len() - 1, dir.display())
    };
    let warnings: Vec<String> = runs
        .comparison
        .runs
        .iter()
        .flat_map(|s| {
            let tag = Some(s.resolver.as_str());
            let actuated = s.actuators.as_ref().map_or(Vec::new(), |a| sinew::report::actuators::warnings(a, tag));
            limit_warnings(&p, s, tag).into_iter().chain(actuated)
        })
        .collect();
    let mut warnings: Vec<String> = motion_notes(&p).into_iter().chain(warnings).collect();
    for t in &runs.comparison.activation_rows {
        if let Some(f) = t.failed_frames.filter(|f| *f > 0) {
            warnings.push(format!("warning: {}: {f} frames failed (see sinew static-opt for each reason)", t.label));
        }
    }
    let text = sinew::output::compare::table(&runs.comparison)
        + &sinew::output::compare::activation_rows_table(&runs.comparison);
    Ok(Report { stdout: text + &wrote, warnings })
}
