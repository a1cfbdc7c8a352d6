//! `sinew study` and `sinew study-merge`: what-if studies, whole or in shards.

use crate::args::{ActuatorArgs, LoadArgs, MotionArgs};
use crate::progress::{JobsBar, StudyBar};
use crate::report::Report;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub struct StudyArgs {
    pub out: Option<PathBuf>,
    pub jobs: Option<usize>,
    pub shard: Option<(usize, usize)>,
    pub resume: bool,
    pub retry_failed: bool,
    pub no_plots: bool,
    pub quiet: bool,
    pub motion: MotionArgs,
    pub loads: LoadArgs,
    pub actuators: ActuatorArgs,
}

pub fn run(path: &Path, a: StudyArgs) -> Result<Report> {
    use sinew::output::study::{table, write_report};
    use sinew::run::study::{part_file_name, run_study_stored, RunConfig, Study};
    // The base problem's ExternalLoads and actuators are patched in as its reference is (a
    // study with them runs here; its jobs cannot be sent to workers, which rebuild the base
    // from its file).
    let patch = a.actuators.patch()?;
    let (xml, hz) = (a.loads.external_loads.as_deref(), a.loads.loads_lowpass_hz);
    let study = match (&a.motion.motion, xml.is_some() || hz.is_some() || !patch.is_empty()) {
        (None, false) => Study::from_file(path)?,
        (m, _) => Study::from_file_with(path, |base| {
            let f = match m {
                Some(m) => sinew::io::problem::with_motion(&base, m, a.motion.lowpass_hz),
                None => base,
            };
            patch.apply(sinew::io::problem::with_external_loads(&f, xml, hz), path)
        })?,
    };
    let dir = a.out.unwrap_or_else(|| PathBuf::from("out").join(&study.definition.name));
    let cfg = RunConfig {
        jobs: a.jobs.unwrap_or(0),
        shard: a.shard,
        out_dir: Some(dir.clone()),
        resume: a.resume,
        retry_failed: a.retry_failed,
    };
    let mine = match a.shard {
        None => study.total_jobs(),
        Some((k, n)) => study.total_jobs().saturating_sub(k).div_ceil(n),
    };
    let bar = StudyBar(JobsBar::new(!a.quiet, &format!("study {}", study.definition.name), mine));
    // The records stay in DIR/runs/; the report reads them back one at a time.
    let report = run_study_stored(&study, &cfg, &bar)?;
    bar.0.finish();
    if a.shard.is_none() {
        write_report(&dir, &report, !a.no_plots)?;
    }
    let s = &report.summary;
    let failed: usize = s.variants.iter().map(|v| v.failed).sum();
    let present: usize = s.variants.iter().map(|v| v.runs).sum();
    let e = s.execution;
    let counts = format!(
        "{} runs reused from runs/, {} simulated in {:.1} s on {} thread(s)",
        e.reused, e.simulated, s.wall_time_s, e.threads
    );
    let mut out = String::new();
    match a.shard {
        Some((k, n)) => {
            writeln!(
                out,
                "shard {k}/{n} of study `{}`: {} of {} jobs ({} failed); {counts}; wrote {}",
                study.definition.name,
                present,
                s.study.total_jobs,
                failed,
                dir.join(part_file_name(k, n)).display()
            )?;
            writeln!(out, "merge all shards with: sinew study-merge {} --out DIR", dir.display())?;
        }
        None => {
            write!(out, "{}", table(&report))?;
            writeln!(
                out,
                "\n{} runs ({} failed): {counts}; wrote study.json, study.csv{} and runs/ to {}",
                present,
                failed,
                if a.no_plots { "" } else { ", figures" },
                dir.display()
            )?;
        }
    }
    Ok(Report::text(out))
}

pub fn merge(parts: &[PathBuf], out: Option<PathBuf>, no_plots: bool) -> Result<Report> {
    // Each part is read one job at a time; the report reads the records back from a spill file.
    let report = sinew::run::study::merge_parts_stored(parts)?;
    let dir = out.unwrap_or_else(|| parts[0].clone());
    let files = sinew::output::study::write_report(&dir, &report, !no_plots)?;
    let mut text = sinew::output::study::table(&report);
    let s = &report.summary;
    writeln!(
        text,
        "\nmerged {} simulations ({} failed) from {} input(s); wrote {} files to {}",
        s.variants.iter().map(|v| v.runs).sum::<usize>(),
        s.variants.iter().map(|v| v.failed).sum::<usize>(),
        parts.len(),
        files.len(),
        dir.display()
    )?;
    Ok(Report::text(text))
}
