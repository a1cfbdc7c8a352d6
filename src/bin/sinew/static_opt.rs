//! `sinew static-opt`: static optimisation along a motion, as OpenSim's StaticOptimization.

use crate::report::Report;
use crate::simulate::motion_notes;
use anyhow::{bail, Result};
use sinew::error::FieldError;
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
    reserves: Option<f64>,
    reserve_weight: Option<f64>,
) -> Result<Report> {
    use sinew::report::static_opt::StaticOptSummary;
    use sinew::static_opt::along::MotionStaticOptSettings;
    let p = ProblemSource::read(problem)?.with_motion(motion, lowpass_hz).validate()?;
    let Some(m) = p.reference.motion() else { bail!("{}: not a motion", motion.display()) };
    let settings = MotionStaticOptSettings::with_uniform_reserves(p.model.dof(), reserves, reserve_weight).or_else(
        |FieldError { field, reason }| {
            let flag = if field.contains("weight") { "--reserve-weight" } else { "--reserves" };
            bail!("{flag}: {reason} ({field})")
        },
    )?;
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
    if let Some(peaks) = &summary.peak_reserve_torque {
        writeln!(s, "{:<18} {:>10}", "reserve", "peak |τ_r|")?;
        for (name, t) in so.coordinate_names.iter().zip(peaks) {
            writeln!(s, "{name:<18} {t:>10.4}")?;
        }
    }
    writeln!(
        s,
        "wrote static_optimization_activation.sto, static_optimization_force.sto, summary.json{} to {}",
        if no_plots { "" } else { " and a figure" },
        dir.display()
    )?;
    let mut warnings = motion_notes(&p);
    // Failed frames: one line (summary.json lists them all); every frame failed is an error,
    // after the files (which hold the best achievable activations) are written.
    if let Some(line) = sinew::report::static_opt::failure_line(&so) {
        if summary.failed_frames == summary.frames {
            bail!(
                "{}: {line} (the best achievable activations are in {}; summary.json lists every frame)",
                p.name,
                dir.display()
            );
        }
        warnings.push(format!("warning: {line} (summary.json lists them all)"));
    }
    Ok(Report { stdout: s, warnings })
}
