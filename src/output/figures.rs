//! The figures a person looks at after a run: joint tracking, the Lyapunov function, and
//! per-muscle rates, forces and activations (muscles in pairs, as in the paper's figures).

use crate::model::MotionType;
use crate::output::plot::{line_panels, line_panels_split, Canvas, LineStyle, Panel, PlotError, Series};
use crate::sim::Trace;
use std::path::{Path, PathBuf};

/// Muscles per panel in the muscle figures (the paper shows them in pairs).
const MUSCLES_PER_PANEL: usize = 2;
/// Columns of the muscle-figure grid.
const GRID_COLUMNS: usize = 2;
/// Largest number of points drawn per line (traces are decimated for plotting only).
const MAX_POINTS: usize = 2000;

fn stride(len: usize) -> usize {
    len.div_ceil(MAX_POINTS).max(1)
}

fn series(trace: &Trace, label: String, style: LineStyle, f: impl Fn(&crate::sim::StepRecord) -> f64) -> Series {
    let k = stride(trace.steps.len());
    let mut pts: Vec<(f64, f64)> = trace.steps.iter().step_by(k).map(|r| (r.t, f(r))).collect();
    if let Some(last) = trace.steps.last() {
        if pts.last().map(|p| p.0) != Some(last.t) {
            pts.push((last.t, f(last)));
        }
    }
    Series { label, points: pts, style }
}

/// A muscle quantity over time, one line per (run, muscle), grouped in panels of muscle pairs.
/// `runs` pairs a label (e.g. the resolver) with its trace; a single run gets plain labels.
pub(crate) fn muscle_figure(
    path: &Path,
    title: &str,
    y_label: &str,
    runs: &[(&str, &Trace)],
    f: impl Fn(&crate::sim::StepRecord, usize) -> f64 + Copy,
) -> Result<(), PlotError> {
    muscle_figure_with_limits(path, title, y_label, runs, f, &[])
}

/// [`muscle_figure`] with a dashed horizontal line per muscle at its activation limit
/// `limits[i]` (`a_max`), in the muscle's colour and labelled `<muscle> a_max = <value>`; when
/// the muscles of a panel share one limit, one grey line `a_max = <value>`. No lines when
/// `limits` is empty; non-finite entries are skipped.
pub(crate) fn muscle_figure_with_limits(
    path: &Path,
    title: &str,
    y_label: &str,
    runs: &[(&str, &Trace)],
    f: impl Fn(&crate::sim::StepRecord, usize) -> f64 + Copy,
    limits: &[f64],
) -> Result<(), PlotError> {
    line_panels(path, title, "time (s)", &muscle_panels(y_label, runs, f, limits), GRID_COLUMNS)
}

/// The panels of [`muscle_figure_with_limits`].
fn muscle_panels(
    y_label: &str,
    runs: &[(&str, &Trace)],
    f: impl Fn(&crate::sim::StepRecord, usize) -> f64 + Copy,
    limits: &[f64],
) -> Vec<Panel> {
    let names = &runs[0].1.muscle_names;
    let (t0, t1) = time_span(runs);
    names
        .chunks(MUSCLES_PER_PANEL)
        .enumerate()
        .map(|(c, chunk)| {
            let mut ss = Vec::new();
            let limit_line =
                |label: String, lim: f64| Series { label, points: vec![(t0, lim), (t1, lim)], style: LineStyle::Limit };
            // The panel's limits: one grey line when they are all equal, else one per muscle
            // in its colour (a limit line takes the colour of the series before it).
            let first = c * MUSCLES_PER_PANEL;
            let lims: Vec<f64> =
                (first..first + chunk.len()).filter_map(|i| limits.get(i).copied()).filter(|l| l.is_finite()).collect();
            let shared = lims.len() == chunk.len() && lims.windows(2).all(|w| w[0] == w[1]);
            if let (true, Some(&lim)) = (shared, lims.first()) {
                ss.push(limit_line(format!("a_max = {lim}"), lim));
            }
            for (k, name) in chunk.iter().enumerate() {
                let i = first + k;
                for (ri, (label, tr)) in runs.iter().enumerate() {
                    let l = if runs.len() == 1 { name.clone() } else { format!("{name} ({label})") };
                    let style = if ri == 0 { LineStyle::Solid } else { LineStyle::Dashed };
                    ss.push(series(tr, l, style, move |r| f(r, i)));
                }
                if let Some(&lim) = limits.get(i).filter(|l| l.is_finite() && !shared) {
                    ss.push(limit_line(format!("{name} a_max = {lim}"), lim));
                }
            }
            Panel { title: chunk.join(" and "), y_label: y_label.to_string(), series: ss, log_y: false }
        })
        .collect()
}

/// First and last recorded time over all runs (0..1 when there are none).
fn time_span(runs: &[(&str, &Trace)]) -> (f64, f64) {
    let ts = runs.iter().flat_map(|(_, tr)| [tr.steps.first(), tr.steps.last()]).flatten().map(|r| r.t);
    ts.fold(None, |acc: Option<(f64, f64)>, t| Some(acc.map_or((t, t), |(a, b)| (a.min(t), b.max(t)))))
        .unwrap_or((0.0, 1.0))
}

/// Write the standard figures of one run into `dir`; returns the files written.
/// `a_max[i]` is muscle `i`'s activation limit, drawn as a dashed line in `activations.png`
/// (pass `&[]` for none).
pub fn run_figures(
    dir: &Path,
    problem: &str,
    resolver: &str,
    trace: &Trace,
    a_max: &[f64],
) -> Result<Vec<PathBuf>, PlotError> {
    let tag = format!("{problem}, {resolver}");
    let tag = tag.as_str();
    // One job per figure; they share nothing but the trace, so with the `parallel` feature
    // they render and encode on all cores.
    // With OpenSim's activation cost, the activations against static optimisation's at the same records (the
    // figure a gait researcher compares a CMC run with).
    let so_trace = trace.steps.iter().any(|r| !r.so_activation.is_empty()).then(|| {
        let mut so = trace.clone();
        for r in so.steps.iter_mut() {
            if r.so_activation.len() == r.activation.len() {
                r.activation.copy_from(&r.so_activation);
            } else {
                r.activation.fill(f64::NAN);
            }
        }
        so
    });
    type Job<'a> = Box<dyn Fn() -> Result<PathBuf, PlotError> + Send + Sync + 'a>;
    let mut jobs: Vec<Job> = Vec::new();
    jobs.push(Box::new(move || {
        let panels: Vec<Panel> = trace
            .joint_names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                // Rotations in degrees, translations in metres (an unknown type: an angle).
                let t = trace.joint_motion_types.get(j).copied().unwrap_or_default();
                let y_label = match t {
                    MotionType::Rotational => "angle (deg)".to_string(),
                    MotionType::Translational => "position (m)".to_string(),
                    MotionType::Coupled => "value".to_string(),
                };
                Panel {
                    title: name.clone(),
                    y_label,
                    series: vec![
                        series(trace, "q".into(), LineStyle::Solid, |r| t.to_display(r.q[j])),
                        series(trace, "q desired".into(), LineStyle::Dashed, |r| t.to_display(r.q_ref[j])),
                    ],
                    log_y: false,
                }
            })
            .collect();
        let p = dir.join("tracking.png");
        line_panels(&p, &format!("Position tracking ({tag})"), "time (s)", &panels, 1)?;
        Ok(p)
    }));
    jobs.push(Box::new(move || {
        let panels = vec![
            Panel {
                title: "Lyapunov function V".into(),
                y_label: "V".into(),
                series: vec![series(trace, "V".into(), LineStyle::Solid, |r| r.v)],
                log_y: true,
            },
            Panel {
                title: "dV/dt".into(),
                y_label: "dV/dt (1/s)".into(),
                series: vec![
                    series(trace, "actual".into(), LineStyle::Solid, |r| r.v_rate_actual),
                    series(trace, "design".into(), LineStyle::Dashed, |r| r.v_rate_design),
                ],
                log_y: false,
            },
        ];
        let p = dir.join("lyapunov.png");
        line_panels(&p, &format!("Lyapunov function and its derivative ({tag})"), "time (s)", &panels, 1)?;
        Ok(p)
    }));
    type Quantity = fn(&crate::sim::StepRecord, usize) -> f64;
    let figures: [(&str, &str, &str, Quantity, &[f64]); 3] = [
        ("rates.png", "CE shortening rates u (the paper's 'activations')", "u (m/s)", |r, i| r.u[i], &[]),
        ("forces.png", "Muscle forces", "force (N)", |r, i| r.phi[i], &[]),
        (
            "activations.png",
            "Estimated neural activations a (dashed: a_max)",
            "activation",
            |r, i| r.activation[i],
            a_max,
        ),
    ];
    for (file, title, unit, f, limits) in figures {
        jobs.push(Box::new(move || {
            let p = dir.join(file);
            muscle_figure_with_limits(&p, &format!("{title} ({tag})"), unit, &[(resolver, trace)], f, limits)?;
            Ok(p)
        }));
    }
    if let Some(so) = &so_trace {
        jobs.push(Box::new(move || {
            let p = dir.join("activations_vs_static_opt.png");
            let runs = [(resolver, trace), ("static optimisation", so)];
            let title =
                format!("Activations (solid) against static optimisation's at the same states (dashed) ({tag})");
            muscle_figure_with_limits(&p, &title, "activation", &runs, |r, i| r.activation[i], &[])?;
            Ok(p)
        }));
    }
    if !trace.load_columns.is_empty() {
        jobs.push(Box::new(move || {
            let p = dir.join("loads.png");
            load_figure(&p, &format!("External loads ({tag})"), trace)?;
            Ok(p)
        }));
    }
    #[cfg(feature = "parallel")]
    let done: Vec<_> = {
        use rayon::prelude::*;
        jobs.par_iter().map(|job| job()).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let done: Vec<_> = jobs.iter().map(|job| job()).collect();
    done.into_iter().collect()
}

/// `loads.png`: the machine's generalized forces per coordinate, the power it delivers and,
/// for point loads, the world force components (one line per `load_<name>_…` column).
pub(crate) fn load_figure(path: &Path, title: &str, trace: &Trace) -> Result<(), PlotError> {
    let groups: [(&str, &str, &[&str]); 3] = [
        ("Generalized force", "N·m", &["_nm"]),
        ("Power delivered by the machine", "W", &["_power_w"]),
        ("Point force (world frame)", "N", &["_fx_n", "_fy_n", "_fz_n"]),
    ];
    let panels: Vec<Panel> = groups
        .iter()
        .filter_map(|(name, unit, suffixes)| {
            let ss: Vec<Series> = trace
                .load_columns
                .iter()
                .enumerate()
                .filter(|(_, c)| suffixes.iter().any(|s| c.ends_with(s)))
                .map(|(k, c)| {
                    let label = c.trim_start_matches("load_").to_string();
                    series(trace, label, LineStyle::Solid, move |r| r.loads.get(k).copied().unwrap_or(f64::NAN))
                })
                .collect();
            (!ss.is_empty()).then(|| Panel {
                title: name.to_string(),
                y_label: unit.to_string(),
                series: ss,
                log_y: false,
            })
        })
        .collect();
    line_panels(path, title, "time (s)", &panels, 1)
}

/// The figure of activations over time (muscles in pairs), written to `path`.
pub fn static_opt_figure(
    path: &Path,
    title: &str,
    so: &crate::static_opt::along::MotionStaticOpt,
) -> crate::Result<()> {
    static_opt_figure_split(path, title, so, None, || Ok::<(), ()>(())).1
}

/// The buffers of [`static_opt_figure_split`]'s figure for `muscles` muscles, made ahead of
/// time ([`Canvas::for_panels`]).
pub fn static_opt_canvas(muscles: usize) -> Canvas {
    Canvas::for_panels(muscles.div_ceil(MUSCLES_PER_PANEL), GRID_COLUMNS)
}

/// [`static_opt_figure`] drawn by two threads, with `beside` run first on the calling
/// thread (`line_panels_split`: no figure is written when `beside` fails); the same
/// pixels. Returns `beside`'s result and the figure's.
pub fn static_opt_figure_split<T, E>(
    path: &Path,
    title: &str,
    so: &crate::static_opt::along::MotionStaticOpt,
    canvas: Option<Canvas>,
    beside: impl FnOnce() -> Result<T, E>,
) -> (Result<T, E>, crate::Result<()>) {
    let trace =
        crate::run::compare::ActivationTable::from_static_opt(so).to_trace(&so.coordinate_names, &so.muscle_names);
    let panels = muscle_panels("activation", &[("static_opt", &trace)], |r, i| r.activation[i], &[]);
    let (done, drawn) = line_panels_split(path, title, "time (s)", &panels, GRID_COLUMNS, canvas, beside);
    let drawn = drawn.map_err(|e| crate::SinewError::Io {
        path: e.path.clone(),
        action: "plot",
        source: std::io::Error::other(e.reason),
    });
    (done, drawn)
}
