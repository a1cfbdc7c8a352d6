//! Output of a report: the table (stdout), `study.csv`, the figures and [`write_report`].
//!
//! Units are the same everywhere: activation shares are in **%** in the table, in the
//! figures and in the `_pct` / `_pp` (percentage point) columns of `study.csv` (the older
//! columns `final_activation_share`, `effort_share` and their `delta_…` stay fractions of 1);
//! forces in N.

use crate::error::{Result, SinewError};
use crate::io::atomic::{ensure_dir, write_atomic_with};
use crate::io::study::IMPLICIT_BASELINE;
use crate::resolver::ResolverKind;
use crate::run::study::{
    MuscleValues, ReportJson, ReportParts, ReportView, RunChange, RunRecord, Spread, StudyReport, VariantMuscle,
    VariantReport,
};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1}", 100.0 * x)
    } else {
        "-".into()
    }
}

fn seeds_list(seeds: &[u64]) -> String {
    seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")
}

/// The share shown for a muscle of a variant (in the table and the figures) and its change
/// against the baseline: over the compared seeds for a variant, over its completed seeds for
/// the baseline (and for a variant never compared).
fn shown(v: &VariantReport, m: &VariantMuscle) -> (Spread, Option<f64>) {
    match (&m.compared_share, &m.delta) {
        (Some(c), Some(d)) if !v.is_baseline => (*c, Some(d.final_activation_share)),
        _ => (m.share, None),
    }
}

/// One table cell: the share (mean, and `[min–max]` over more than one seed) with the change
/// against the baseline.
fn cell(v: &VariantReport, m: &VariantMuscle) -> String {
    let (s, delta) = shown(v, m);
    let mut out = pct(s.mean);
    if s.n > 1 {
        let _ = write!(out, " [{}–{}]", pct(s.min), pct(s.max));
    }
    if let Some(d) = delta {
        let _ = write!(out, " ({:+.1})", 100.0 * d);
    }
    out
}

/// `rows` as columns: the first row a header underlined, the first and last columns
/// left-aligned, the others right-aligned.
fn aligned(s: &mut String, rows: &[Vec<String>]) {
    let ncol = rows[0].len();
    let widths: Vec<usize> = (0..ncol).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    for (k, row) in rows.iter().enumerate() {
        let mut line = String::new();
        for (c, cell) in row.iter().enumerate() {
            let pad = " ".repeat(widths[c] - cell.chars().count());
            if c == 0 || c == ncol - 1 {
                line.push_str(cell);
                line.push_str(&pad);
            } else {
                line.push_str(&pad);
                line.push_str(cell);
            }
            line.push_str("  ");
        }
        let _ = writeln!(s, "{}", line.trim_end());
        if k == 0 {
            let _ = writeln!(s, "{}", "-".repeat(widths.iter().sum::<usize>() + 2 * (ncol - 1)));
        }
    }
}

/// Along a motion, the shares over the motion: per variant and muscle the mean over seeds of
/// each run's mean share, and of its peak share, in %. `None` for a posture target.
fn motion_table(r: &ReportParts) -> Option<String> {
    if !r.variants.iter().any(|v| v.muscles.iter().any(|m| m.motion_share.is_some())) {
        return None;
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nalong the motion: activation share a_i/Σa_j over the records in %, mean (peak), each the mean over the \
         seeds that completed\n"
    );
    let mut head = vec!["variant".to_string()];
    head.extend(r.study.muscles.iter().cloned());
    head.push(String::new());
    let mut rows = vec![head];
    for v in r.variants {
        let mut row = vec![v.name.clone()];
        row.extend(r.study.muscles.iter().enumerate().map(
            |(i, _)| match v.muscles.get(i).and_then(|m| m.motion_share) {
                Some(ms) => format!("{} ({})", pct(ms.mean.mean), pct(ms.peak.mean)),
                None => "-".into(),
            },
        ));
        row.push(String::new());
        rows.push(row);
    }
    aligned(&mut s, &rows);
    Some(s)
}

/// How many muscles the metabolic table names per variant (the largest changes of mean
/// activation against the baseline).
pub const METABOLIC_TABLE_MUSCLES: usize = 3;

/// A static-optimisation study: per variant the time-averaged metabolic power (W), its
/// change against the baseline (W and %), and the muscles whose time-averaged activation
/// changed most (with their baseline and new values); then the variant that saves the most.
/// `None` when no variant has a metabolic cost.
fn metabolic_table(r: &ReportParts) -> Option<String> {
    if !r.variants.iter().any(|v| v.metabolic_w.is_some()) {
        return None;
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "
metabolic power over the motion (time average, W; mean over the seeds that completed) and the largest \
         changes of time-averaged activation against the baseline\n"
    );
    let base = r.variants.iter().find(|v| v.is_baseline);
    let mut rows = vec![vec!["variant".to_string(), "W".into(), "ΔW".into(), "Δ%".into(), "activation changes".into()]];
    for v in r.variants {
        let f = |x: Option<f64>, d: usize| x.map_or("-".to_string(), |x| format!("{x:.prec$}", prec = d));
        let mut changes: Vec<(f64, String)> = v
            .muscles
            .iter()
            .filter_map(|m| {
                let d = m.delta.as_ref()?.mean_activation?;
                let now = m.mean_activation?;
                Some((d, format!("{} {:.3}→{:.3} ({:+.3})", m.name, now - d, now, d)))
            })
            .collect();
        changes.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
        let named: Vec<String> =
            changes.into_iter().take(METABOLIC_TABLE_MUSCLES).filter(|(d, _)| d.abs() > 5e-4).map(|(_, t)| t).collect();
        rows.push(vec![
            v.name.clone(),
            f(v.metabolic_w, 1),
            if v.is_baseline { "-".into() } else { f(v.metabolic_change_w, 2) },
            if v.is_baseline { "-".into() } else { f(v.metabolic_change_pct, 2) },
            if named.is_empty() { "-".into() } else { named.join(", ") },
        ]);
    }
    aligned(&mut s, &rows);
    let best = r
        .variants
        .iter()
        .filter(|v| !v.is_baseline)
        .filter_map(|v| v.metabolic_change_w.map(|d| (d, v)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    if let (Some((d, v)), Some(b)) = (best, base) {
        let _ = writeln!(
            s,
            "\nbest: {} saves {:.2} W ({:.2} % of the baseline's {:.1} W){}",
            v.name,
            -d,
            -v.metabolic_change_pct.unwrap_or(f64::NAN),
            b.metabolic_w.unwrap_or(f64::NAN),
            if d >= 0.0 { " — no variant saves energy" } else { "" }
        );
    }
    Some(s)
}

/// With actuators (residuals, reserves): per variant the muscles' share of the generalized
/// forces and each actuator's share and largest peak, the mean share over the seeds that
/// completed, and how many runs broke OpenSim's best-practice limit.
fn actuators_table(r: &ReportParts) -> Option<String> {
    use std::collections::BTreeMap;
    // Per variant: (runs, Σ muscles' share, per actuator (Σ share, max peak, runs beyond the limit)).
    type Sums = (usize, f64, Vec<(f64, f64, usize)>);
    let mut names: Vec<(String, String)> = Vec::new();
    let mut sums: BTreeMap<String, Sums> = BTreeMap::new();
    r.for_each_run(|run, _| {
        let Some(a) = run.results().and_then(|d| d.actuators.as_ref()) else { return Ok(()) };
        if names.is_empty() {
            names = a.actuators.iter().map(|x| (x.name.clone(), x.unit.clone())).collect();
        }
        let e = sums.entry(run.variant.clone()).or_insert_with(|| (0, 0.0, vec![(0.0, 0.0, 0); names.len()]));
        e.0 += 1;
        e.1 += a.muscles_torque_share;
        for (slot, x) in e.2.iter_mut().zip(&a.actuators) {
            slot.0 += x.torque_share;
            slot.1 = slot.1.max(x.peak);
            slot.2 += usize::from(x.verdict == Some(crate::report::actuators::Verdict::Exceeds));
        }
        Ok(())
    })
    .ok()?;
    if sums.is_empty() {
        return None;
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "
actuators: share of Σ|generalized forces| in %, mean over the seeds that completed (largest peak; runs \
         beyond OpenSim's best-practice limit)\n"
    );
    let mut head = vec!["variant".to_string(), "muscles".into()];
    head.extend(names.iter().map(|(n, _)| n.clone()));
    let mut rows = vec![head];
    for v in r.variants {
        let Some((runs, muscles, per)) = sums.get(&v.name) else { continue };
        let k = *runs as f64;
        let mut row = vec![v.name.clone(), pct(muscles / k)];
        row.extend(per.iter().zip(&names).map(|((share, peak, beyond), (_, unit))| {
            let flag = if *beyond > 0 { format!("; {beyond}/{runs} beyond") } else { String::new() };
            format!("{} ({peak:.3} {unit}{flag})", pct(share / k))
        }));
        rows.push(row);
    }
    aligned(&mut s, &rows);
    Some(s)
}

/// The table: variants as rows, per muscle the final activation share (%) with its seed
/// spread and its change against the baseline (percentage points), and the muscles that take
/// over load. A variant is compared with the baseline over the seeds where both completed; a
/// footnote names the variants where these are fewer than the study's seeds.
pub fn table(r: &impl ReportView) -> String {
    let r = r.parts();
    let h = r.study;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "sinew study `{}`: problem `{}`, resolver {}{}, seeds {:?}, {} s at dt = {} s; baseline `{}`",
        h.study,
        h.problem,
        h.resolver,
        if h.resolver == ResolverKind::Qp {
            format!(
                " ({})",
                serde_json::to_value(h.qp_backend).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
            )
        } else {
            String::new()
        },
        h.seeds,
        h.t_end_s,
        h.dt_s,
        h.baseline
    );
    let _ = writeln!(
        s,
        "final activation share a_i(T)/Σa_j(T) in %, mean [min–max over seeds]; a variant's values and its \
         (Δ vs baseline, percentage points) are over the seeds where both it and the baseline completed\n"
    );
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut head = vec!["variant".to_string(), "ok".into(), "settled".into()];
    head.extend(h.muscles.iter().cloned());
    head.push("takes over (ΔF, N)".into());
    rows.push(head);
    for v in r.variants {
        let mut row = vec![
            if v.is_baseline && v.name != IMPLICIT_BASELINE {
                format!("{} (baseline)", v.name)
            } else {
                v.name.clone()
            },
            format!("{}/{}", v.ok, v.runs),
            format!("{}/{}", v.tracking_ok, v.runs),
        ];
        if v.muscles.is_empty() {
            row.extend(h.muscles.iter().map(|_| "-".to_string()));
            row.push("FAILED".into());
        } else {
            row.extend(v.muscles.iter().map(|m| cell(v, m)));
            let t: Vec<String> = v.takes_over.iter().map(|t| format!("{} +{:.1}", t.muscle, t.delta_force_n)).collect();
            row.push(if v.is_baseline {
                "".into()
            } else if t.is_empty() {
                "-".into()
            } else {
                t.join(", ")
            });
        }
        rows.push(row);
    }
    aligned(&mut s, &rows);
    if let Some(t) = motion_table(&r) {
        s.push_str(&t);
    }
    if let Some(t) = metabolic_table(&r) {
        s.push_str(&t);
    }
    if let Some(t) = actuators_table(&r) {
        s.push_str(&t);
    }
    let fewer: Vec<&VariantReport> =
        r.variants.iter().filter(|v| !v.is_baseline && v.ok > 0 && v.compared_seeds.len() < h.seeds.len()).collect();
    if !fewer.is_empty() {
        let _ = writeln!(s, "\ncompared over fewer seeds than the study's ({}):", seeds_list(&h.seeds));
        for v in fewer {
            if v.compared_seeds.is_empty() {
                let _ = writeln!(s, "  {}: no seed where both it and the baseline completed (no Δ)", v.name);
            } else {
                // The baseline over the same seeds: the shown mean minus the mean change.
                let base: Vec<String> = v
                    .muscles
                    .iter()
                    .map(|m| match shown(v, m) {
                        (c, Some(d)) => format!("{} {}", m.name, pct(c.mean - d)),
                        (_, None) => format!("{} -", m.name),
                    })
                    .collect();
                let _ = writeln!(
                    s,
                    "  {}: seeds {} (the baseline over these seeds: {})",
                    v.name,
                    seeds_list(&v.compared_seeds),
                    base.join(", ")
                );
            }
        }
    }
    let failures: Vec<String> =
        r.variants.iter().flat_map(|v| v.failures.iter().map(move |f| format!("  {} {f}", v.name))).collect();
    if !failures.is_empty() {
        let _ = writeln!(s, "\nfailed runs:");
        for f in failures {
            let _ = writeln!(s, "{f}");
        }
    }
    if !r.complete {
        let _ = writeln!(s, "\npartial report: {} of {} jobs missing", r.missing_jobs.len(), h.total_jobs);
    }
    s
}

/// One row of `study.csv` (one run × one muscle). Empty cells: no value (failed run, no
/// baseline run to compare with, or a non-finite number).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CsvRow<'a> {
    /// Job index.
    pub index: usize,
    /// Variant name.
    pub variant: &'a str,
    /// Seed.
    pub seed: u64,
    /// `ok` or `failed`.
    pub status: &'static str,
    /// Whether the run tracked its reference.
    pub tracking_ok: Option<bool>,
    /// Settling time (s).
    pub settling_time_s: Option<f64>,
    /// Final tracking error (deg).
    pub final_error_deg: Option<f64>,
    /// Muscle name.
    pub muscle: &'a str,
    /// Final activation.
    pub final_activation: Option<f64>,
    /// Final force (N).
    pub final_force_n: Option<f64>,
    /// Final force / F_max.
    pub final_force_frac: Option<f64>,
    /// Effort share.
    pub effort_share: Option<f64>,
    /// Final activation share.
    pub final_activation_share: Option<f64>,
    /// Change of the final activation against the baseline run of the same seed.
    pub delta_final_activation: Option<f64>,
    /// Change of the final force (N).
    pub delta_final_force_n: Option<f64>,
    /// Change of the effort share.
    pub delta_effort_share: Option<f64>,
    /// Change of the final activation share.
    pub delta_final_activation_share: Option<f64>,
    /// Why the run failed.
    pub reason: Option<&'a str>,
    /// Final activation share (%).
    pub final_activation_share_pct: Option<f64>,
    /// Change of the final activation share (percentage points).
    pub delta_final_activation_share_pp: Option<f64>,
}

/// The columns of `study.csv`, in order (the fields of its row type).
pub const CSV_COLUMNS: [&str; 20] = [
    "index",
    "variant",
    "seed",
    "status",
    "tracking_ok",
    "settling_time_s",
    "final_error_deg",
    "muscle",
    "final_activation",
    "final_force_n",
    "final_force_frac",
    "effort_share",
    "final_activation_share",
    "delta_final_activation",
    "delta_final_force_n",
    "delta_effort_share",
    "delta_final_activation_share",
    "reason",
    "final_activation_share_pct",
    "delta_final_activation_share_pp",
];

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// `study.csv`: one row per variant × seed × muscle (failed runs: one row per muscle with
/// empty values and the reason); changes against the baseline run of the same seed. No
/// wall-clock fields.
pub fn csv(r: &impl ReportView) -> String {
    let mut out = Vec::new();
    write_csv(&mut out, &r.parts()).expect("writing CSV to memory");
    String::from_utf8(out).expect("CSV of UTF-8 text is UTF-8")
}

/// Write `study.csv` to `out`, one run at a time.
fn write_csv(out: &mut dyn std::io::Write, r: &ReportParts) -> Result<()> {
    let mut w = csv::WriterBuilder::new().has_headers(false).terminator(csv::Terminator::Any(b'\n')).from_writer(out);
    let io = |e: csv::Error| SinewError::Io { path: "study.csv".into(), action: "write", source: e.into() };
    w.write_record(CSV_COLUMNS).map_err(io)?;
    r.for_each_run(|run, change| {
        for row in rows_of(&r.study.muscles, run, change) {
            w.serialize(row).map_err(io)?;
        }
        Ok(())
    })?;
    w.flush().map_err(|source| SinewError::Io { path: "study.csv".into(), action: "write", source })
}

/// The rows of `study.csv` as data ([`csv()`] writes them).
pub fn csv_rows(r: &StudyReport) -> Vec<CsvRow<'_>> {
    let mut rows = Vec::new();
    for run in &r.runs {
        let change = r.run_changes.binary_search_by_key(&run.index, |c| c.index).ok().map(|k| &r.run_changes[k]);
        rows.extend(rows_of(&r.study.muscles, run, change));
    }
    rows
}

/// The rows of one run (`muscles`: the study's, for a failed run).
fn rows_of<'a>(muscles: &'a [String], run: &'a RunRecord, change: Option<&'a RunChange>) -> Vec<CsvRow<'a>> {
    let res = run.results();
    let values: Vec<(&str, Option<&MuscleValues>)> = match res {
        Some(d) => d.muscles.iter().map(|m| (m.name.as_str(), Some(m))).collect(),
        None => muscles.iter().map(|m| (m.as_str(), None)).collect(),
    };
    let mut rows = Vec::with_capacity(values.len());
    for (name, m) in values {
        let d = change.and_then(|c| c.muscles.iter().find(|d| d.name == name));
        let v = |f: fn(&MuscleValues) -> f64| m.and_then(|m| finite(f(m)));
        let dv = |f: fn(&MuscleValues) -> f64| d.and_then(|d| finite(f(d)));
        rows.push(CsvRow {
            index: run.index,
            variant: &run.variant,
            seed: run.seed,
            status: if res.is_some() { "ok" } else { "failed" },
            tracking_ok: res.map(|d| d.tracking_ok),
            settling_time_s: res.and_then(|d| d.tracking.settling_time_s).and_then(finite),
            final_error_deg: res.and_then(|d| finite(d.tracking.final_error_deg)),
            muscle: name,
            final_activation: v(|m| m.final_activation),
            final_force_n: v(|m| m.final_force_n),
            final_force_frac: v(|m| m.final_force_frac),
            effort_share: v(|m| m.effort_share),
            final_activation_share: v(|m| m.final_activation_share),
            delta_final_activation: dv(|d| d.final_activation),
            delta_final_force_n: dv(|d| d.final_force_n),
            delta_effort_share: dv(|d| d.effort_share),
            delta_final_activation_share: dv(|d| d.final_activation_share),
            reason: run.reason(),
            final_activation_share_pct: v(|m| 100.0 * m.final_activation_share),
            delta_final_activation_share_pp: dv(|d| 100.0 * d.final_activation_share),
        });
    }
    rows
}

/// Write the figures: `study_shares.png` (grouped bars of the mean final activation shares in
/// % per variant, the values of the table) and, when the study has grids, `study_sweep.png` (share in % against the
/// swept value, one line per muscle, one panel per grid and group of four muscles, each panel
/// titled with its muscles). Returns the files written.
#[cfg(feature = "plots")]
pub(crate) fn write_plots(dir: &Path, r: &impl ReportView) -> Result<Vec<PathBuf>> {
    let r = r.parts();
    use crate::output::plot::{grouped_bars, line_panels, LineStyle, Panel, PlotError, Series};
    let plot_err =
        |e: PlotError| SinewError::Io { path: e.path.clone(), action: "plot", source: std::io::Error::other(e.reason) };
    ensure_dir(dir)?;
    let h = &r.study;
    let mut files = Vec::new();
    // The values of the table: a variant over the seeds where it and the baseline completed.
    let share_pct = |v: &VariantReport, i: usize| v.muscles.get(i).map_or(f64::NAN, |m| 100.0 * shown(v, m).0.mean);
    let members: Vec<(String, Vec<f64>)> = r
        .variants
        .iter()
        .map(|v| {
            let vals = (0..h.muscles.len()).map(|i| share_pct(v, i)).collect();
            let name = if v.muscles.is_empty() { format!("{} (failed)", v.name) } else { v.name.clone() };
            (name, vals)
        })
        .collect();
    let p = dir.join("study_shares.png");
    grouped_bars(
        &p,
        &format!("Final activation share per muscle, study {} (mean over seeds, as in the table)", h.study),
        "final activation share (%)",
        &h.muscles,
        &members,
    )
    .map_err(plot_err)?;
    files.push(p);
    if r.variants.iter().any(|v| v.metabolic_change_pct.is_some()) {
        // The metabolic change of every variant against the baseline, one bar each.
        let names: Vec<String> = r.variants.iter().filter(|v| !v.is_baseline).map(|v| v.name.clone()).collect();
        let values: Vec<f64> =
            r.variants.iter().filter(|v| !v.is_baseline).map(|v| v.metabolic_change_pct.unwrap_or(f64::NAN)).collect();
        let p = dir.join("study_metabolics.png");
        grouped_bars(
            &p,
            &format!("Metabolic power change against the baseline, study {}", h.study),
            "metabolic power change (%)",
            &names,
            &[("change against the baseline".to_string(), values)],
        )
        .map_err(plot_err)?;
        files.push(p);
    }
    let sweeps: std::collections::BTreeSet<usize> =
        r.variants.iter().filter_map(|v| v.grid.as_ref().map(|g| g.sweep)).collect();
    if !sweeps.is_empty() {
        // One panel per sweep and group of at most four muscles (legends stay small).
        let groups: Vec<Vec<usize>> = (0..h.muscles.len()).collect::<Vec<_>>().chunks(4).map(|c| c.to_vec()).collect();
        let mut panels: Vec<Panel> = Vec::new();
        let mut swept = Vec::new();
        for &k in &sweeps {
            let pts: Vec<&VariantReport> =
                r.variants.iter().filter(|v| v.grid.as_ref().is_some_and(|g| g.sweep == k)).collect();
            let Some(g) = pts.first().and_then(|v| v.grid.as_ref()) else { continue };
            let who = if g.muscle == crate::model::ALL_MUSCLES { "all muscles" } else { g.muscle.as_str() };
            swept.push(format!("{who} {}", g.parameter.name()));
            for group in &groups {
                let series = group
                    .iter()
                    .map(|&i| Series {
                        label: h.muscles[i].clone(),
                        points: pts
                            .iter()
                            .filter_map(|v| v.grid.as_ref().map(|g| (g.value, share_pct(v, i))))
                            .collect(),
                        style: LineStyle::Solid,
                    })
                    .collect();
                let names: Vec<&str> = group.iter().map(|&i| h.muscles[i].as_str()).collect();
                panels.push(Panel {
                    title: format!("{}: {}", names.join(", "), swept.last().map_or("", |s| s.as_str())),
                    y_label: "final activation share (%)".into(),
                    series,
                    log_y: false,
                });
            }
        }
        let p = dir.join("study_sweep.png");
        let cols = groups.len().clamp(1, 2);
        let x_label = if swept.len() == 1 { swept[0].clone() } else { "swept value".to_string() };
        line_panels(&p, &format!("Study {}: final activation share vs swept value", h.study), &x_label, &panels, cols)
            .map_err(plot_err)?;
        files.push(p);
    }
    Ok(files)
}

/// Write `study.json`, `study.csv` and (with `plots`, when built with the `plots` feature)
/// the figures into `dir`; returns the files. The runs are read one at a time (a stored
/// report's from its folder), so memory does not grow with the number of jobs.
pub fn write_report(dir: &Path, r: &impl ReportView, plots: bool) -> Result<Vec<PathBuf>> {
    ensure_dir(dir)?;
    let parts = r.parts();
    let json = dir.join("study.json");
    let report = ReportJson::new(&parts);
    let written = write_atomic_with(&json, |w| {
        serde_json::to_writer_pretty(&mut *w, &report).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    });
    if let Some(e) = report.take_error() {
        return Err(e);
    }
    written?;
    let csv_path = dir.join("study.csv");
    let mut failed = None;
    let written = write_atomic_with(&csv_path, |w| {
        write_csv(w, &parts).map_err(|e| {
            let msg = e.to_string();
            failed = Some(e);
            std::io::Error::other(msg)
        })
    });
    if let Some(e) = failed {
        return Err(e);
    }
    written?;
    #[allow(unused_mut)]
    let mut files = vec![json, csv_path];
    #[cfg(feature = "plots")]
    if plots {
        files.extend(write_plots(dir, r)?);
    }
    #[cfg(not(feature = "plots"))]
    let _ = plots;
    Ok(files)
}
