//! The comparison harness (method.md §6): the same problem and seed run once per resolver,
//! reported side by side. The CLI's `compare`, the `compare_solvers` example and the tests
//! all use this one implementation.

use crate::error::Result;
#[cfg(feature = "plots")]
use crate::figures::muscle_figure;
#[cfg(feature = "plots")]
use crate::plot::{grouped_bars, PlotError};
use crate::problem::Problem;
use crate::report::{summarise, summarise_with_paths, RunSummary};
use crate::resolver::ResolverKind;
use crate::sim::{simulate, SimOptions, Simulation};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;
#[cfg(feature = "plots")]
use std::path::PathBuf;

/// `compare.json`: the problem and one summary per resolver.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Comparison {
    /// Problem name.
    pub problem: String,
    /// One summary per resolver, in the order requested.
    pub runs: Vec<RunSummary>,
    /// Activation tables beside the runs on a motion: `static_opt` (static optimisation
    /// along the same motion) and external references (`--reference-sto`), each with its
    /// RMS difference per muscle from every run and from the rows before it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub activation_rows: Vec<ActivationRow>,
}

/// Activations over time from outside the closed loop (static optimisation along the motion,
/// or a file such as OpenSim's `_StaticOptimization_activation.sto`), one column per muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct ActivationTable {
    /// Row label (`static_opt`, or the file's stem).
    pub label: String,
    /// Where it came from (a file, or `sinew static-opt`).
    pub source: String,
    /// Times since the motion's first frame (s), increasing.
    pub time: Vec<f64>,
    /// Per muscle (model order), one value per time.
    pub activation: Vec<Vec<f64>>,
    /// Mean time per frame (µs), for static optimisation.
    pub mean_us_per_frame: Option<f64>,
    /// Failed frames, for static optimisation.
    pub failed_frames: Option<usize>,
}

impl ActivationTable {
    /// Static optimisation along a motion as a row.
    pub fn from_static_opt(so: &crate::motion::static_opt::MotionStaticOpt) -> Self {
        let t0 = so.time[0];
        ActivationTable {
            label: "static_opt".into(),
            source: "sinew static-opt".into(),
            time: so.time.iter().map(|t| t - t0).collect(),
            activation: (0..so.muscle_names.len()).map(|i| so.activation_of(i)).collect(),
            mean_us_per_frame: Some(so.mean_us_per_frame()),
            failed_frames: Some(so.failures.len()),
        }
    }

    /// An activation table read from `path` (`.sto`, columns by muscle name; other columns
    /// such as reserve actuators are ignored), on the time base of a motion that starts at
    /// `t0` (s). Every muscle of `muscles` must have a column.
    pub fn from_file(path: &Path, muscles: &[String], t0: f64) -> Result<Self> {
        let t = crate::motion::read_table(path)?;
        let missing: Vec<&str> = muscles.iter().filter(|m| t.column(m).is_none()).map(|m| m.as_str()).collect();
        if !missing.is_empty() {
            return Err(t.error(
                "columns",
                format!(
                    "no activation column for muscle(s) {} (the file has: {})",
                    missing.join(", "),
                    t.labels.join(", ")
                ),
            ));
        }
        let label = path.file_stem().map_or("reference".into(), |s| s.to_string_lossy().into_owned());
        Ok(ActivationTable {
            label,
            source: path.display().to_string(),
            time: t.time.iter().map(|x| x - t0).collect(),
            activation: muscles.iter().map(|m| t.columns[t.column(m).unwrap_or(0)].clone()).collect(),
            mean_us_per_frame: None,
            failed_frames: None,
        })
    }

    /// Muscle `i`'s activation at time `t` (linear between samples, held at the ends).
    pub fn at(&self, i: usize, t: f64) -> f64 {
        interpolate(&self.time, &self.activation[i], t)
    }

    /// The table as a trace (times and activations; everything else zero), so that the
    /// comparison figures draw it beside the runs.
    pub fn to_trace(&self, joint_names: &[String], muscle_names: &[String]) -> crate::sim::Trace {
        let (n, m) = (joint_names.len(), muscle_names.len());
        let steps = self
            .time
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let mut r = crate::sim::StepRecord::zeros(n, m);
                r.t = *t;
                for i in 0..m {
                    r.activation[i] = self.activation[i][k];
                }
                r
            })
            .collect();
        crate::sim::Trace {
            joint_names: joint_names.to_vec(),
            muscle_names: muscle_names.to_vec(),
            steps,
            ..Default::default()
        }
    }
}

/// Linear interpolation of `(x, y)` at `t` (held at the ends).
fn interpolate(x: &[f64], y: &[f64], t: f64) -> f64 {
    let k = x.partition_point(|v| *v <= t);
    if k == 0 {
        return y[0];
    }
    if k >= x.len() {
        return y[x.len() - 1];
    }
    let w = (t - x[k - 1]) / (x[k] - x[k - 1]);
    y[k - 1] + w * (y[k] - y[k - 1])
}

/// One activation row of `compare.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ActivationRow {
    /// `static_opt` or the reference file's stem.
    pub label: String,
    /// Where it came from.
    pub source: String,
    /// Mean time per frame (µs), for static optimisation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_us_per_frame: Option<f64>,
    /// Failed frames, for static optimisation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed_frames: Option<usize>,
    /// RMS activation difference per muscle from each run and each earlier row, over this
    /// row's frames (the other series interpolated linearly in time).
    pub rms_difference: Vec<RmsDifference>,
}

/// RMS difference of activations per muscle between a row and one other series.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RmsDifference {
    /// The other series (a resolver, `static_opt` or a reference).
    pub against: String,
    /// Per muscle, in model order (dimensionless activation).
    pub per_muscle: Vec<f64>,
    /// The largest of them.
    pub max: f64,
}

/// The activation tables a comparison on a motion adds beside the closed-loop runs: static
/// optimisation along the problem's motion reference ([`ActivationTable::from_static_opt`],
/// labelled `static_opt`), then the external table `reference_sto` if given (e.g. OpenSim's
/// `_StaticOptimization_activation.sto`, columns by muscle name, its time measured from the
/// motion's first frame). Without a motion reference there is no common time base: no
/// tables, and a `reference_sto` is an error naming the problem's `reference` and the table.
pub fn motion_activation_tables(p: &Problem, reference_sto: Option<&Path>) -> Result<Vec<ActivationTable>> {
    use crate::motion::static_opt::{static_opt_along, MotionStaticOptSettings};
    let Some(m) = p.reference.motion() else {
        return match reference_sto {
            Some(r) => Err(crate::SinewError::Invalid {
                path: p.path.clone(),
                field: "reference".into(),
                reason: format!(
                    "is not a motion: the external activation table {} needs a motion reference for the common time base (a motion given to the run, or a problem whose reference is a motion)",
                    r.display()
                ),
            }),
            None => Ok(Vec::new()),
        };
    };
    let mut out = vec![ActivationTable::from_static_opt(&static_opt_along(p, m, &MotionStaticOptSettings::default()))];
    if let Some(r) = reference_sto {
        let names: Vec<String> = p.model.muscles.iter().map(|mu| mu.name.clone()).collect();
        out.push(ActivationTable::from_file(r, &names, m.span().0)?);
    }
    Ok(out)
}

/// Add `tables` to a comparison as activation rows: for each, the RMS difference per muscle
/// from every run (its trace interpolated at the table's times) and from every earlier table.
pub fn add_activation_rows(runs: &mut ComparisonRuns, tables: &[ActivationTable]) {
    for (k, tab) in tables.iter().enumerate() {
        let m = tab.activation.len();
        let mut diffs = Vec::new();
        let rms = |other: &dyn Fn(usize, f64) -> f64| -> Vec<f64> {
            (0..m)
                .map(|i| {
                    let s: f64 =
                        tab.time.iter().enumerate().map(|(f, t)| (tab.activation[i][f] - other(i, *t)).powi(2)).sum();
                    (s / tab.time.len().max(1) as f64).sqrt()
                })
                .collect()
        };
        for (summary, sim) in runs.comparison.runs.iter().zip(&runs.sims) {
            let ts: Vec<f64> = sim.trace.steps.iter().map(|r| r.t).collect();
            let cols: Vec<Vec<f64>> =
                (0..m).map(|i| sim.trace.steps.iter().map(|r| r.activation[i]).collect()).collect();
            let per_muscle = rms(&|i, t| interpolate(&ts, &cols[i], t));
            diffs.push(RmsDifference { against: summary.resolver.clone(), max: max_of(&per_muscle), per_muscle });
        }
        for other in &tables[..k] {
            let per_muscle = rms(&|i, t| other.at(i, t));
            diffs.push(RmsDifference { against: other.label.clone(), max: max_of(&per_muscle), per_muscle });
        }
        runs.comparison.activation_rows.push(ActivationRow {
            label: tab.label.clone(),
            source: tab.source.clone(),
            mean_us_per_frame: tab.mean_us_per_frame,
            failed_frames: tab.failed_frames,
            rms_difference: diffs,
        });
    }
    runs.tables.extend(tables.iter().cloned());
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a: f64, b| a.max(*b))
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

/// A comparison with the full traces (for plots).
pub struct ComparisonRuns {
    /// The summaries.
    pub comparison: Comparison,
    /// The runs, in the same order.
    pub sims: Vec<Simulation>,
    /// The activation tables behind `comparison.activation_rows`, in the same order.
    pub tables: Vec<ActivationTable>,
}

/// Run every resolver in `kinds` on `p` with the options `base` (its `resolver` is replaced).
pub fn compare(p: &Problem, kinds: &[ResolverKind], base: &SimOptions) -> Result<ComparisonRuns> {
    let mut runs = Vec::new();
    let mut sims = Vec::new();
    for &k in kinds {
        let mut o = base.clone();
        o.resolver = k;
        let sim = simulate(p, &o)?;
        // Unknown point loads: their deviation from the run without them (no extra run else).
        let paths = crate::loads::nominal_point_paths(p, &o)?;
        runs.push(if paths.is_empty() { summarise(p, &sim) } else { summarise_with_paths(p, &sim, paths) });
        sims.push(sim);
    }
    Ok(ComparisonRuns {
        comparison: Comparison { problem: p.name.clone(), runs, activation_rows: Vec::new() },
        sims,
        tables: Vec::new(),
    })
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
    let _ = writeln!(
        s,
        "sinew comparison: problem `{}`, seed {}, {} s at dt = {} s, start {:?} deg → target {:?} deg\n",
        c.problem,
        r0.seed,
        r0.t_end,
        r0.dt,
        r0.initial_q_deg.iter().map(|x| (x * 100.0).round() / 100.0).collect::<Vec<_>>(),
        r0.target_q_deg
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
    crate::output::ensure_dir(dir)?;
    let json = dir.join("compare.json");
    crate::output::write_json(&json, &runs.comparison)?;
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
    muscle_figure(
        &p,
        &format!("Estimated activations per muscle, {} (solid: first resolver)", runs.comparison.problem),
        "activation",
        &with_tables,
        |r, i| r.activation[i],
    )
    .map_err(plot_err)?;
    files.push(p);
    let p = dir.join("compare_forces.png");
    muscle_figure(&p, &format!("Muscle forces, {}", runs.comparison.problem), "force (N)", &labelled, |r, i| r.phi[i])
        .map_err(plot_err)?;
    files.push(p);
    // The drift of the rate-level resolvers and the convergence of `effort`, side by side.
    let p = dir.join("compare_so_distance.png");
    let series: Vec<crate::plot::Series> = labelled
        .iter()
        .map(|(name, trace)| crate::plot::Series {
            label: name.to_string(),
            points: trace.steps.iter().map(|r| (r.t, r.so_distance)).collect(),
            style: crate::plot::LineStyle::Solid,
        })
        .collect();
    let panel = crate::plot::Panel {
        title: "‖(F − F_SO)/F_max‖ over time (log scale)".into(),
        y_label: "distance".into(),
        series,
        log_y: true,
    };
    crate::plot::line_panels(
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
