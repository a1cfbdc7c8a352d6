//! `sinew static-opt`: static optimisation along a motion, as OpenSim's StaticOptimization.

use crate::args::ActuatorArgs;
use crate::report::Report;
use crate::simulate::motion_notes;
use anyhow::{bail, Result};
use sinew::io::atomic::{ensure_dir, write_json};
use sinew::io::problem::ProblemSource;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub fn run(
    problem: &Path,
    motion: &Path,
    lowpass_hz: Option<f64>,
    out: Option<PathBuf>,
    no_plots: bool,
    actuators: &ActuatorArgs,
) -> Result<Report> {
    use sinew::report::static_opt::StaticOptSummary;
    use sinew::static_opt::along::MotionStaticOptSettings;
    let p = actuators.apply(ProblemSource::read(problem)?.with_motion(motion, lowpass_hz))?.validate()?;
    let Some(m) = p.reference.motion() else { bail!("{}: not a motion", motion.display()) };
    let settings = MotionStaticOptSettings::default();
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-static-opt", p.name)));
    ensure_dir(&dir)?;
    let so = sinew::static_optimization(&p, &settings)?;
    sinew::output::opensim::write_static_opt_tables(&so, &dir, &p.name)?;
    let summary = StaticOptSummary::of(&p, m, &so);
    write_json(&dir.join("summary.json"), &summary)?;
    if !no_plots {
        sinew::output::figures::static_opt_figure(
            &dir.join(sinew::output::opensim::ACTIVATION_PNG),
            &format!("Static optimization activations, {}", p.name),
            &so,
        )?;
    }
    let mut s = String::new();
    writeln!(
        s,
        "{}: static optimization over {} frames of {}{}: {:.2} µs per frame (inverse dynamics + QP), {} failed, largest torque residual {:.2e} N·m",
        p.name,
        summary.frames,
        motion.display(),
        lowpass_hz.map_or(String::new(), |f| format!(" (low-pass {f} Hz)")),
        summary.mean_us_per_frame,
        summary.failed_frames,
        summary.max_torque_residual_nm
    )?;
    writeln!(s, "{:<18} {:>10}", "muscle", "peak a")?;
    for (name, a) in summary.muscles.iter().zip(&summary.peak_activation) {
        writeln!(s, "{name:<18} {a:>10.4}")?;
    }
    if let Some(report) = &summary.actuators {
        s += &sinew::output::summary::actuators_table(report);
    }
    writeln!(
        s,
        "wrote static_optimization_activation.sto, static_optimization_force.sto, summary.json{} to {}",
        if no_plots { "" } else { " and a figure" },
        dir.display()
    )?;
    let mut warnings = motion_notes(&p);
    if let Some(report) = &summary.actuators {
        warnings.extend(sinew::report::actuators::warnings(report, None));
    }
    for f in summary.failures.iter().take(5) {
        warnings.push(format!("warning: frame {} (t = {:.4} s): {}", f.frame, f.time, f.reason));
    }
    if summary.failures.len() > 5 {
        warnings.push(format!(
            "warning: … and {} more failed frames (summary.json lists them all)",
            summary.failures.len() - 5
        ));
    }
    Ok(Report { stdout: s, warnings })
}
