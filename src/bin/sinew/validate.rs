//! `sinew validate`: load and check a problem; print a short summary.

use crate::args::{load_problem, ActuatorArgs, LoadArgs};
use crate::report::Report;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::Path;

pub fn run(problem: &Path, loads: &LoadArgs, actuators: &ActuatorArgs) -> Result<Report> {
    let p = load_problem(problem, loads, actuators)?;
    // The summary is printed either way: an under-actuated model is read and can be inspected
    // or inverse-dynamics'd, but it cannot be simulated (exit 1 after the summary).
    let actuated = sinew::run::actuation::check_actuated(&p);
    let m = &p.model;
    let mut s = String::new();
    let verdict = if actuated.is_ok() { "ok" } else { "read; it cannot be simulated as it is (the error below)" };
    writeln!(s, "{}: {verdict}", problem.display())?;
    writeln!(s, "  name: {}", p.name)?;
    writeln!(s, "  degrees of freedom: {} ({})", m.dof(), m.tree.coordinate_names().join(", "))?;
    writeln!(
        s,
        "  bodies: {} ({})",
        m.tree.bodies.len(),
        m.tree.bodies.iter().map(|b| b.name.as_str()).collect::<Vec<_>>().join(", ")
    )?;
    writeln!(
        s,
        "  muscles: {} ({})",
        m.n_muscles(),
        m.muscles.iter().map(|mu| mu.name.as_str()).collect::<Vec<_>>().join(", ")
    )?;
    writeln!(s, "  total mass: {:.5} kg", m.tree.total_mass())?;
    writeln!(s, "  reference target: {}", m.posture_text(&p.reference.target(), 3))?;
    if !p.actuators.is_empty() {
        writeln!(
            s,
            "  actuators: {} ({})",
            p.actuators.len(),
            p.actuators.items.iter().map(|a| format!("{} {}", a.name, a.kind.name())).collect::<Vec<_>>().join(", ")
        )?;
    }
    if !p.loads.is_empty() {
        writeln!(
            s,
            "  loads: {} ({})",
            p.loads.items.len(),
            p.loads.items.iter().map(|l| format!("{} {}", l.name, l.kind.name())).collect::<Vec<_>>().join(", ")
        )?;
    }
    writeln!(s, "  resolver: {}", p.resolver.kind)?;
    // Ground reactions (the forces of an ExternalLoads file) are listed; other loads are in the
    // problem file for all to see.
    let grf: Vec<&str> =
        p.loads.items.iter().filter(|l| l.kind.name() == "external_force").map(|l| l.name.as_str()).collect();
    if !grf.is_empty() {
        writeln!(s, "  external forces: {} ({})", grf.len(), grf.join(", "))?;
    }
    if let Err(e) = actuated {
        print!("{s}");
        for w in &p.notes {
            eprintln!("{w}");
        }
        return Err(e.into());
    }
    Ok(Report { stdout: s, warnings: p.notes.clone() })
}
