//! `sinew simulate`: one closed-loop run; trajectory, summary, OpenSim files and figures.

use crate::args::RunArgs;
use crate::progress::StepBar;
use crate::report::Report;
use anyhow::{bail, Result};
use sinew::io::atomic::{ensure_dir, wait_for_flushes, write_json};
use sinew::output::opensim::OpenSimResults;
use sinew::output::trajectory::CsvTrace;
use sinew::report::{RunSummary, SummaryBuilder, WallSplit};
use sinew::run::simulate::simulate_with;
use sinew::sim::Decimated;
use sinew::{Problem, ResolverKind};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Records kept for the figures of one run (the trace is decimated to about this many).
const FIGURE_RECORDS: usize = 4000;

pub fn run(
    problem: &Path,
    resolver: Option<ResolverKind>,
    args: &RunArgs,
    metabolics: Option<&str>,
    quiet: bool,
) -> Result<Report> {
    let clock = Instant::now();
    let request = sinew::report::metabolics::MetabolicsRequest::parse(metabolics, "--metabolics")?;
    let (p, closed_loop) = args.load(problem)?;
    let mut o = args.options(&p);
    o.resolver = resolver.unwrap_or(o.resolver);
    let dir = args.out_dir(format!("{}-{}", p.name, o.resolver));
    ensure_dir(&dir)?;
    // The run streams trajectory.csv and the OpenSim tables (committed only if the run
    // succeeds, the trajectory also up to a failure), builds the summary and keeps a thinned
    // trace for the figures: memory does not grow with the run's length.
    let mut csv = CsvTrace::create(&dir.join("trajectory.csv"))?;
    // Unknown point loads: first the run without them, for the points' undisturbed paths.
    let mut summary =
        SummaryBuilder::new(&p, &o).with_nominal_paths(sinew::run::simulate::nominal_point_paths(&p, &o)?);
    // The figures' thinned trace and the `so_distance` it asks for; without figures only the
    // first and the last record.
    let mut figures = Decimated::new(if args.no_plots { 2 } else { FIGURE_RECORDS });
    let mut bar = StepBar::new(!quiet);
    let mut opensim = OpenSimResults::new(&p.model, &dir, &p.name);
    let (energy, energy_note) = request.run(&p.model)?;
    let mut energy = energy.map(|e| sinew::output::opensim::MetabolicsStream::new(e, &dir, &p.name));
    let observers = &mut (&mut csv, &mut summary, &mut figures, &mut bar, &mut opensim, &mut energy);
    let run = match simulate_with(&p, &o, observers) {
        Ok(run) => run,
        // A run that fails after it started keeps its trajectory up to the failure.
        Err(e) if summary.records() > 0 => {
            csv.commit()?;
            bail!("{e}; trajectory.csv up to that point is in {}", dir.display());
        }
        Err(e) => return Err(e.into()),
    };
    let computed = clock.elapsed().as_secs_f64();
    // The figures render on a thread beside the commits of the tables and the summary's
    // finish (they share nothing but the finished run's thinned trace).
    let a_max: Vec<f64> = p.limits.iter().map(|l| l.a_max).collect();
    let (dir_ref, name, resolver_name) = (&dir, p.name.as_str(), o.resolver.name());
    let (mut summary, files, written) = std::thread::scope(|scope| -> Result<_> {
        let drawing = (!args.no_plots).then(|| {
            let trace = figures.into_trace();
            scope.spawn(move || sinew::output::figures::run_figures(dir_ref, name, resolver_name, &trace, &a_max))
        });
        csv.commit()?;
        opensim.commit()?;
        let energy = energy.map(|e| e.commit()).transpose()?;
        let mut summary = summary.finish(&p, &run);
        summary.metabolics = energy;
        summary.closed_loop = closed_loop.reported();
        let written = clock.elapsed().as_secs_f64();
        let files = match drawing {
            Some(h) => Some(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))?),
            None => None,
        };
        Ok((summary, files, written))
    })?;
    let wrote = match &files {
        None => format!(
            "wrote trajectory.csv, summary.json, motion.mot, activation.sto, force.sto, pErr.sto{} to {}\n",
            if summary.metabolics.is_some() { ", metabolics.sto" } else { "" },
            dir.display()
        ),
        Some(files) => format!(
            "wrote trajectory.csv, summary.json, motion.mot, activation.sto, force.sto, pErr.sto{} and {} figures to {}\n",
            if summary.metabolics.is_some() { ", metabolics.sto" } else { "" },
            files.len(),
            dir.display()
        ),
    };
    let drawn = clock.elapsed().as_secs_f64();
    let flush_wait = wait_for_flushes()?;
    summary.wall_split_s = Some(WallSplit {
        setup: computed - run.wall_time_s,
        compute: run.wall_time_s - run.recording_wall_time_s,
        recording: run.recording_wall_time_s,
        writing: written - computed,
        figures: drawn - written,
        flush_wait,
        total: clock.elapsed().as_secs_f64(),
    });
    write_json(&dir.join("summary.json"), &summary)?;
    let mut warnings = motion_notes(&p);
    warnings.extend(limit_warnings(&p, &summary, None));
    if let Some(a) = &summary.actuators {
        warnings.extend(sinew::report::actuators::warnings(a, None));
    }
    warnings.extend(energy_note);
    if !summary.path_switches.is_empty() {
        let listed: Vec<String> = summary
            .path_switches
            .iter()
            .take(6)
            .map(|w| format!("{} at {:.3} s ({})", w.muscle, w.t_s, w.coordinate))
            .collect();
        let more = summary.path_switches.len().saturating_sub(listed.len());
        warnings.push(format!(
            "note: {} path switch(es) along the motion, where a ConditionalPathPoint joins or leaves its path and the \
             path length jumps: {}{}; V jumps there and the certificate holds between them (summary.json: path_switches)",
            summary.path_switches.len(),
            listed.join(", "),
            if more > 0 { format!(" and {more} more") } else { String::new() }
        ));
    }
    let mut text = summary_text(&summary);
    if let Some(e) = &summary.metabolics {
        text += &format!(
            "metabolic power ({}, excitation from the activation dynamics): mean {:.1} W ({:.2} W/kg), peak {:.1} W, basal {:.1} W\n",
            e.model, e.mean_total_w, e.mean_total_w_per_kg, e.peak_total_w, e.basal_w
        );
    }
    Ok(Report { stdout: text + &wrote, warnings })
}

/// The one-screen summary of a run.
pub fn summary_text(s: &RunSummary) -> String {
    let mut out = String::new();
    let settle = s.tracking.settling_time_s.map_or("never".to_string(), |t| format!("{t:.3} s"));
    // Translations in millimetres, beside the angles' degrees.
    let translations = match (s.tracking.rms_error_m, s.tracking.final_error_m) {
        (Some(rms), Some(fin)) => format!(" (translations: RMS {:.3} mm, final {:.4} mm)", 1e3 * rms, 1e3 * fin),
        _ => String::new(),
    };
    let _ = writeln!(
        out,
        "{} / {} / seed {}: RMS error {:.3}°, final error {:.4}°{translations}, settling {} | V {:.3e} → {:.3e} | {} evaluations, {:.1} µs mean solve, {} saturated | wall {:.3} s (simulation {:.3} s, recording {:.3} s)",
        s.problem, s.resolver, s.seed, s.tracking.rms_error_deg, s.tracking.final_error_deg, settle, s.lyapunov.v0, s.lyapunov.v_end,
        s.resolver_stats.evaluations, s.resolver_stats.mean_solve_us, s.resolver_stats.saturated, s.wall_time_s,
        s.wall_time_s - s.recording_wall_time_s, s.recording_wall_time_s
    );
    if !s.muscles.is_empty() {
        let _ = writeln!(
            out,
            "{:<18} {:>10} {:>10} {:>11} {:>10} {:>10}",
            "muscle", "force (N)", "F/F_max", "activation", "act share", "effort"
        );
    }
    for m in &s.muscles {
        let _ = writeln!(
            out,
            "{:<18} {:>10.2} {:>10.4} {:>11.4} {:>10.3} {:>10.3}",
            m.name, m.final_force_n, m.final_force_frac, m.final_activation, m.final_activation_share, m.effort_share
        );
    }
    out += &sinew::output::summary::loads_table(&s.loads);
    if let Some(a) = &s.actuators {
        out += &sinew::output::summary::actuators_table(a);
    }
    out
}

/// A warning when resolver evaluations failed (`N of M resolver evaluations failed`), then one
/// warning line per muscle that broke a limit (a > a_max, a < a_min, F > F_max, F < F_min)
/// by more than the summary's one tolerance ([`sinew::report::LIMIT_TOLERANCE`], the `LIMITS`
/// rows' too), naming each broken limit with its value and the share of the run's time spent
/// beyond it, e.g.
/// `warning: DELT2: a > a_max (1.00) for 87.3 % of the run; F > F_max (1103.0 N) for 80.1 % of
/// the run`. `tag` names the run in a comparison.
pub fn limit_warnings(p: &Problem, s: &RunSummary, tag: Option<&str>) -> Vec<String> {
    let t_end = s.t_end;
    if t_end.is_nan() || t_end <= 0.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let stats = &s.resolver_stats;
    if stats.failed > 0 {
        let run = tag.map_or(String::new(), |t| format!(" ({t})"));
        out.push(format!(
            "warning: {} of {} resolver evaluations failed{run}: the resolver found no solution there (the `status` column of trajectory.csv says where)",
            stats.failed, stats.evaluations
        ));
    }
    for (i, m) in s.muscles.iter().enumerate() {
        let (Some(lim), Some(mu)) = (p.limits.get(i), p.model.muscles.get(i)) else { continue };
        let broken: Vec<String> = [
            (m.time_above_a_max_s, format!("a > a_max ({:.2})", lim.a_max)),
            (m.time_below_a_min_s, format!("a < a_min ({:.2})", lim.a_min)),
            (m.time_above_force_max_s, format!("F > F_max ({:.1} N)", lim.force_max_frac * mu.hill.f_max)),
            (m.time_below_force_min_s, format!("F < F_min ({:.1} N)", lim.force_min_frac * mu.hill.f_max)),
        ]
        .into_iter()
        .filter(|(time_s, _)| *time_s > 0.0)
        .map(|(time_s, what)| format!("{what} for {:.1} % of the run", (100.0 * time_s / t_end).min(100.0)))
        .collect();
        if !broken.is_empty() {
            let name = match tag {
                Some(t) => format!("{} ({t})", m.name),
                None => m.name.clone(),
            };
            out.push(format!("warning: {name}: {}", broken.join("; ")));
        }
    }
    out
}

/// Notes on a motion reference (its ignored columns, values that look like degrees read as
/// radians) and on the set-up (an ExternalLoads file's ignored fields; stderr).
pub fn motion_notes(p: &Problem) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some(m) = p.reference.motion() {
        let coords = sinew::io::motion::coordinate_columns(&p.model);
        notes.extend(m.note().into_iter().chain(sinew::io::motion::degrees_note(m, &coords)));
    }
    notes.extend(p.notes.iter().cloned());
    notes
}
