//! `sinew import`: an OpenSim model into a problem file.

use crate::report::Report;
use anyhow::Result;
use sinew::Problem;
use std::fmt::Write as _;
use std::path::Path;

pub fn run(model: &Path, out: &Path, skip_unsupported: bool) -> Result<Report> {
    let t0 = std::time::Instant::now();
    let imp = sinew::io::osim::import_file(model, &sinew::io::osim::ImportOptions { skip_unsupported })?;
    // Validate before writing: nothing is written for a model sinew cannot load.
    Problem::from_parsed(&imp.problem, out)?;
    let mut text = serde_json::to_string_pretty(&imp.problem)?;
    text.push('\n');
    sinew::io::atomic::write_atomic(out, text.as_bytes())?;
    let mut report = imp.summary.to_text();
    writeln!(report, "wrote {} in {:.1} ms", out.display(), t0.elapsed().as_secs_f64() * 1e3)?;
    Ok(Report::text(report))
}
