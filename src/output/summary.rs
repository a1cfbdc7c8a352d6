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
