//! The one-screen text of a run's summary.

use crate::report::loads::LoadSummary;

/// The loads' lines of the one-screen summary (empty without loads).
pub fn loads_table(loads: &[LoadSummary]) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    if loads.is_empty() {
        return out;
    }
    let _ = writeln!(
        out,
        "{:<18} {:<15} {:>7} {:>10} {:>12} {:>12} {:>14}",
        "load", "kind", "known", "work (J)", "peak τ (N·m)", "peak |F| (N)", "max dev (mm)"
    );
    let opt = |x: Option<f64>, scale: f64| x.map_or("-".to_string(), |v| format!("{:.3}", v * scale));
    for l in loads {
        let _ = writeln!(
            out,
            "{:<18} {:<15} {:>7} {:>10.4} {:>12.4} {:>12} {:>14}",
            l.name,
            l.kind,
            if l.known { "yes" } else { "no" },
            l.work_j,
            l.peak_generalized_force_nm,
            opt(l.peak_force_n, 1.0),
            opt(l.max_deviation_m, 1e3)
        );
    }
    out
}

/// The actuators' lines of a summary (residuals, reserves): peak and RMS actuation, share of
/// the generalized forces, and the best-practice limit with the verdict; then the muscles'
/// share.
pub fn actuators_table(report: &crate::report::actuators::ActuatorReport) -> String {
    use crate::model::actuators::ActuatorRole;
    use crate::report::actuators::Verdict;
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<24} {:<15} {:>12} {:>12} {:>7} {:>12} {:>8}",
        "actuator", "role", "peak", "RMS", "share", "limit", "verdict"
    );
    for a in &report.actuators {
        let role = match a.role {
            ActuatorRole::ResidualForce => "residual force",
            ActuatorRole::ResidualMoment => "residual moment",
            ActuatorRole::Reserve => "reserve",
            ActuatorRole::Other => "actuator",
        };
        let verdict = match a.verdict {
            Some(Verdict::Good) => "good",
            Some(Verdict::Ok) => "ok",
            Some(Verdict::Exceeds) => "EXCEEDS",
            None => "-",
        };
        let unit = |x: f64| format!("{x:.3} {}", a.unit);
        let _ = writeln!(
            out,
            "{:<24} {:<15} {:>12} {:>12} {:>7.3} {:>12} {:>8}",
            a.name,
            role,
            unit(a.peak),
            unit(a.rms),
            a.torque_share,
            a.limit.map_or("-".to_string(), unit),
            verdict
        );
    }
    let _ = writeln!(out, "{:<24} {:<15} {:>12} {:>12} {:>7.3}", "(muscles)", "", "", "", report.muscles_torque_share);
    out
}
