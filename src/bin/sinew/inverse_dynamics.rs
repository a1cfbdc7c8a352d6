//! `sinew inverse-dynamics`: the generalized forces of a motion, as OpenSim's
//! InverseDynamicsTool (with the problem's loads and ExternalLoads).

use crate::args::MotionOn;
use crate::report::Report;
use crate::simulate::motion_notes;
use anyhow::Result;
use sinew::io::atomic::{ensure_dir, write_json};
use sinew::output::inverse_dynamics::{write_sto, INVERSE_DYNAMICS_PNG, INVERSE_DYNAMICS_STO};
use sinew::report::inverse_dynamics::InverseDynamicsSummary;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub fn run(problem: &Path, on: &MotionOn, out: Option<PathBuf>, no_plots: bool) -> Result<Report> {
    let p = on.load(problem, &crate::args::ActuatorArgs::default())?;
    let Some(m) = p.reference.motion() else { anyhow::bail!("{}: not a motion", on.motion.display()) };
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-inverse-dynamics", p.name)));
    ensure_dir(&dir)?;
    let id = sinew::run::inverse_dynamics::inverse_dynamics(&p)?;
    write_sto(&dir.join(INVERSE_DYNAMICS_STO), &p.model, &id)?;
    let summary = InverseDynamicsSummary::of(&p, m, &id);
    write_json(&dir.join("summary.json"), &summary)?;
    if !no_plots {
        sinew::output::inverse_dynamics::figure(
            &dir.join(INVERSE_DYNAMICS_PNG),
            &format!("Inverse dynamics, {}", p.name),
            &p.model,
            &id,
        )?;
    }
    let mut s = String::new();
    let loads =
        if summary.loads.is_empty() { "no loads".to_string() } else { format!("loads {}", summary.loads.join(", ")) };
    writeln!(
        s,
        "{}: inverse dynamics over {} frames ({:.6}–{:.6} s) of {}{}, {loads}: {:.2} µs per frame",
        p.name,
        summary.frames,
        summary.time_range_s[0],
        summary.time_range_s[1],
        on.motion.display(),
        on.lowpass_hz.map_or(String::new(), |f| format!(" (low-pass {f} Hz)")),
        summary.mean_us_per_frame
    )?;
    writeln!(s, "{:<28} {:>12} {:>12}", "column", "peak |τ|", "RMS")?;
    for c in &summary.columns {
        writeln!(s, "{:<28} {:>12.4} {:>12.4}", c.column, c.peak_abs, c.rms)?;
    }
    if let Some(base) = &summary.floating_base {
        let r: Vec<String> =
            base.residuals.iter().map(|c| format!("{} {:.2} / {:.2}", c.column, c.peak_abs, c.rms)).collect();
        writeln!(s, "floating base ({}) residuals, peak / RMS: {}", base.body, r.join(", "))?;
    }
    writeln!(
        s,
        "wrote {INVERSE_DYNAMICS_STO}, summary.json{} to {}",
        if no_plots { "" } else { " and a figure" },
        dir.display()
    )?;
    Ok(Report { stdout: s, warnings: motion_notes(&p) })
}
