//! The comparison's outputs: the side-by-side table, the activation rows, `compare.json`
//! and the comparison figures.

#[cfg(feature = "plots")]
use crate::error::Result;
use crate::model::{display_values, MotionType};
#[cfg(feature = "plots")]
use crate::output::figures::{muscle_figure, ACTIVATION_RANGE};
#[cfg(feature = "plots")]
use crate::output::plot::{grouped_bars, PlotError};
use crate::report::RunSummary;
use crate::run::compare::Comparison;
#[cfg(feature = "plots")]
use crate::run::compare::ComparisonRuns;
use std::fmt::Write as _;
#[cfg(feature = "plots")]
use std::path::{Path, PathBuf};

/// The coordinates' motion types of a summary (all rotational when it leaves them out).
fn coordinate_types(r: &RunSummary) -> Vec<MotionType> {
    if r.motion_types.len() == r.initial_q_deg.len() {
        r.motion_types.clone()
    } else {
        vec![MotionType::Rotational; r.initial_q_deg.len()]
    }
}

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or("never".into(), |v| format!("{v:.prec$}"))
}

/// The side-by-side table: one column per resolver for the run-level metrics, then per
/// muscle one column per resolver for each distribution metric.
pub fn table(c: &Comparison) -> String {
    let mut s = String::new();
    let names: Vec<&str> = c.runs.iter().map(|r| r.resolver.as_str()).collect();
    let r0 = &c.runs[0];
    let types = coordinate_types(r0);
    let _ = writeln!(
        s,
        "sinew comparison: problem `{}`, seed {}, {} s at dt = {} s, start {} → target {}\n",
        c.problem,
        r0.seed,
        r0.t_end,
        r0.dt,
        display_values(&r0.initial_q_deg, &types, 2),
        display_values(&r0.target_q_deg, &types, 2),
    );
    let w = 14;
    let mut row = |label: &str, vals: Vec<String>| {
        let _ = write!(s, "{label:<44}");
        for v in vals {
            let _ = write!(s, "{v:>w$}");
        }
        let _ = writeln!(s);
    };
    row("", names.iter().map(|n| n.to_string()).collect());
    let all = |f: &dyn Fn(&RunSummary) -> String| -> Vec<String> { c.runs.iter().map(f).collect() };
    row("TRACKING  RMS error (deg)", all(&|r| format!("{:.4}", r.tracking.rms_error_deg)));
    row("          final error (deg)", all(&|r| format!("{:.5}", r.tracking.final_error_deg)));
    if c.runs.iter().any(|r| r.tracking.rms_error_m.is_some()) {
        row("          RMS error, translations (m)", all(&|r| opt(r.tracking.rms_error_m, 6)));
        row("          final error, translations (m)", all(&|r| opt(r.tracking.final_error_m, 6)));
    }
    row("          settling time, all joints < 1° (s)", all(&|r| opt(r.tracking.settling_time_s, 3)));
    row("LYAPUNOV  V(0)", all(&|r| format!("{:.4e}", r.lyapunov.v0)));
    row("          V(T)", all(&|r| format!("{:.4e}", r.lyapunov.v_end)));
    row("          fraction of time with dV/dt > 0", all(&|r| format!("{:.4}", r.lyapunov.frac_vdot_positive)));
    row("          max |zeta_dot - zeta_dot_req| (N·m/s)", all(&|r| format!("{:.3e}", r.lyapunov.max_zeta_rate_error)));
    row("RESOLVER  evaluations", all(&|r| r.resolver_stats.evaluations.to_string()));
    row("          mean solve time (µs)", all(&|r| format!("{:.2}", r.resolver_stats.mean_solve_us)));
    row("          max solve time (µs)", all(&|r| format!("{:.1}", r.resolver_stats.max_solve_us)));
    row("          mean iterations", all(&|r| format!("{:.2}", r.resolver_stats.mean_iterations)));
    row("          saturated evaluations", all(&|r| r.resolver_stats.saturated.to_string()));
    row("          failed evaluations", all(&|r| r.resolver_stats.failed.to_string()));
    let frac = |k: usize, r: &RunSummary| format!("{:.1} %", 100.0 * k as f64 / r.violations.steps.max(1) as f64);
    row("LIMITS    time with some a > a_max", all(&|r| frac(r.violations.steps_activation_above_max, r)));
    row("          time with some a < a_min", all(&|r| frac(r.violations.steps_activation_below_min, r)));
    row("          time with some force < F_min", all(&|r| frac(r.violations.steps_force_below_min, r)));
    row("          time with some force > F_max", all(&|r| frac(r.violations.steps_force_above_max, r)));
    row(
        "SPREAD    activation-share entropy (1 = even)",
        all(&|r| format!("{:.3}", r.distribution.activation_share_entropy)),
    );
    row("          activation-share Gini (0 = even)", all(&|r| format!("{:.3}", r.distribution.activation_share_gini)));
    row("          effort-share entropy", all(&|r| format!("{:.3}", r.distribution.effort_share_entropy)));
    row("          ‖(F − F_static-opt)/F_max‖ at T", all(&|r| opt(r.distribution.force_distance_from_static_opt, 4)));
    for (k, l) in r0.loads.iter().enumerate() {
        let get = |r: &RunSummary| r.loads.get(k).cloned();
        row(
            &format!("LOAD {}  work by the machine (J)", l.name),
            all(&|r| get(r).map_or("-".into(), |x| format!("{:.4}", x.work_j))),
        );
        row(
            "          peak generalized force (N·m)",
            all(&|r| get(r).map_or("-".into(), |x| format!("{:.3}", x.peak_generalized_force_nm))),
        );
        if l.peak_force_n.is_some() {
            row("          peak interaction force (N)", all(&|r| opt(get(r).and_then(|x| x.peak_force_n), 3)));
        }
    }
    if let Some(a0) = &r0.actuators {
        let act = |r: &RunSummary, j: usize| r.actuators.as_ref().and_then(|a| a.actuators.get(j).cloned());
        row(
            "ACTUATORS muscles' share of the torques",
            all(&|r| r.actuators.as_ref().map_or("-".into(), |a| format!("{:.3}", a.muscles_torque_share))),
        );
        for (j, a) in a0.actuators.iter().enumerate() {
            row(
                &format!("  {} peak |f| ({})", a.name, a.unit),
                all(&|r| act(r, j).map_or("-".into(), |x| format!("{:.3}", x.peak))),
            );
            row(
                &format!("  {} RMS f / share", a.name),
                all(&|r| act(r, j).map_or("-".into(), |x| format!("{:.2} / {:.3}", x.rms, x.torque_share))),
            );
        }
    }
    row("WALL TIME (s)", all(&|r| format!("{:.3}", r.wall_time_s)));
    let _ = writeln!(s);
    // Per-muscle block.
    type Metric = (&'static str, fn(&crate::report::MuscleSummary) -> f64, usize);
    let metrics: [Metric; 6] = [
        ("final activation", |m| m.final_activation, 3),
        ("peak activation", |m| m.peak_activation, 3),
        ("final F/F_max", |m| m.final_force_frac, 3),
        ("activation share", |m| m.final_activation_share, 3),
        ("effort share", |m| m.effort_share, 3),
        ("peak |u| (mm/s)", |m| 1e3 * m.peak_rate, 2),
    ];
    let cw = 7;
    let group = metrics.iter().map(|(l, _, _)| l.chars().count()).max().unwrap_or(0).max(cw * names.len()) + 3;
    let cell = |text: String| format!("{text:>group$}");
    let _ = write!(s, "{:<10}", "muscle");
    for (label, _, _) in &metrics {
        s.push_str(&cell(label.to_string()));
    }
    let _ = writeln!(s, "{:>12}", "SO F/F_max");
    let _ = write!(s, "{:<10}", "");
    let heads: String = names.iter().map(|n| format!("{n:>cw$}")).collect();
    for _ in &metrics {
        s.push_str(&cell(heads.clone()));
    }
    let _ = writeln!(s);
    for (i, m0) in r0.muscles.iter().enumerate() {
        let _ = write!(s, "{:<10}", m0.name);
        for (_, f, prec) in &metrics {
            let vals: String = c.runs.iter().map(|r| format!("{:>cw$.prec$}", f(&r.muscles[i]))).collect();
            s.push_str(&cell(vals));
        }
        let so_frac = m0.static_opt_force_frac.map_or("-".into(), |v| format!("{v:.3}"));
        let _ = writeln!(s, "{so_frac:>12}");
    }
    let _ = writeln!(
        s,
        "\nShares are per muscle / sum over muscles: effort share = ∫|u|dt, activation share = a(T). \
         SO = static optimisation (min Σ(F/F_max)²) at the final posture."
    );
    s
}

/// Write `compare.json` and the comparison figures into `dir`; returns the files written.
#[cfg(feature = "plots")]
pub fn write_outputs(dir: &Path, runs: &ComparisonRuns) -> Result<Vec<PathBuf>> {
    crate::io::atomic::ensure_dir(dir)?;
    let json = dir.join("compare.json");
    crate::io::atomic::write_json(&json, &runs.comparison)?;
    let mut files = vec![json];
    let plot_err = |e: PlotError| crate::SinewError::Io {
        path: e.path.clone(),
        action: "plot",
        source: std::io::Error::other(e.reason),
    };
    let labelled: Vec<(&str, &crate::sim::Trace)> =
        runs.comparison.runs.iter().zip(&runs.sims).map(|(r, s)| (r.resolver.as_str(), &s.trace)).collect();
    // Static optimisation and reference tables drawn as more (dashed) series.
    let table_traces: Vec<crate::sim::Trace> = match runs.sims.first() {
        Some(s) => runs.tables.iter().map(|t| t.to_trace(&s.trace.joint_names, &s.trace.muscle_names)).collect(),
        None => Vec::new(),
    };
    let mut with_tables = labelled.clone();
    with_tables.extend(runs.tables.iter().zip(&table_traces).map(|(t, tr)| (t.label.as_str(), tr)));
    let p = dir.join("compare_activations.png");
    files.extend(
        muscle_figure(
            &p,
            &format!("Estimated activations per muscle, {} (solid: first resolver)", runs.comparison.problem),
            "activation",
            &with_tables,
            |r, i| r.activation[i],
            Some(ACTIVATION_RANGE),
        )
        .map_err(plot_err)?,
    );
    let p = dir.join("compare_forces.png");
    let title = format!("Muscle forces, {}", runs.comparison.problem);
    files.extend(muscle_figure(&p, &title, "force (N)", &labelled, |r, i| r.phi[i], None).map_err(plot_err)?);
    // The drift of the rate-level resolvers and the convergence of `effort`, side by side.
    let p = dir.join("compare_so_distance.png");
    let series: Vec<crate::output::plot::Series> = labelled
        .iter()
        .map(|(name, trace)| crate::output::plot::Series {
            label: name.to_string(),
            points: trace.steps.iter().map(|r| (r.t, r.so_distance)).collect(),
            style: crate::output::plot::LineStyle::Solid,
        })
        .collect();
    let panel = crate::output::plot::Panel {
        title: "‖(F − F_SO)/F_max‖ over time (log scale)".into(),
        y_label: "distance".into(),
        series,
        log_y: true,
    };
    crate::output::plot::line_panels(
        &p,
        &format!("Distance from static optimisation, {}", runs.comparison.problem),
        "t (s)",
        &[panel],
        1,
    )
    .map_err(plot_err)?;
    files.push(p);
    let cats: Vec<String> = runs.comparison.runs[0].muscles.iter().map(|m| m.name.clone()).collect();
    for (file, title, f) in [
        (
            "compare_effort_share.png",
            "Effort share ∫|u|dt per muscle",
            (|m: &crate::report::MuscleSummary| m.effort_share) as fn(&crate::report::MuscleSummary) -> f64,
        ),
        ("compare_activation_share.png", "Final activation share per muscle", |m| m.final_activation_share),
    ] {
        let members: Vec<(String, Vec<f64>)> =
            runs.comparison.runs.iter().map(|r| (r.resolver.clone(), r.muscles.iter().map(f).collect())).collect();
        let p = dir.join(file);
        grouped_bars(&p, &format!("{title} ({})", runs.comparison.problem), "share", &cats, &members)
            .map_err(plot_err)?;
        files.push(p);
    }
    Ok(files)
}

/// The activation rows as text: per row, the RMS difference per muscle from each series.
pub fn activation_rows_table(c: &Comparison) -> String {
    let mut s = String::new();
    if c.activation_rows.is_empty() {
        return s;
    }
    let names: Vec<&str> = c.runs.first().map_or(Vec::new(), |r| r.muscles.iter().map(|m| m.name.as_str()).collect());
    for row in &c.activation_rows {
        let extra = match (row.mean_us_per_frame, row.failed_frames) {
            (Some(us), Some(f)) => format!(": {us:.2} µs per frame, {f} failed frames"),
            _ => String::new(),
        };
        let _ = writeln!(s, "ACTIVATION ROW `{}` ({}){extra}", row.label, row.source);
        let _ = write!(s, "  {:<26}", "RMS difference from");
        for n in &names {
            let _ = write!(s, "{n:>10}");
        }
        let _ = writeln!(s, "{:>10}", "max");
        for d in &row.rms_difference {
            let _ = write!(s, "  {:<26}", d.against);
            for v in &d.per_muscle {
                let _ = write!(s, "{v:>10.4}");
            }
            let _ = writeln!(s, "{:>10.4}", d.max);
        }
    }
    s
}
