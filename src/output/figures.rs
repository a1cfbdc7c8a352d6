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

/// Panels per page of a muscle figure (six rows of two): a figure of more panels is written
/// as pages `<name>.png`, `<name>_2.png`, … so that no page is taller than about 2300 px
/// (a 92-muscle model's figure was one 1200 × 8094 px image).
const PANELS_PER_PAGE: usize = 12;
/// Lines per actuator panel (a model with dozens of reserves gets several panels).
const ACTUATORS_PER_PANEL: usize = 8;
/// The physiological range of an activation: an activation figure's lines are drawn within
/// it, and a series that leaves it by more than [`OFF_SCALE_TOL`] is pinned at its edge with
/// its extremes in the legend (a pseudoinverse run's activations of 10 would otherwise set
/// the axis and flatten every physiological curve).
pub(crate) const ACTIVATION_RANGE: (f64, f64) = (0.0, 1.0);
/// How far past [`ACTIVATION_RANGE`] a series may go before it is pinned (round-off and the
/// limits' own tolerance stay on scale).
const OFF_SCALE_TOL: f64 = 1e-3;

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

/// A muscle quantity over time, one line per (run, muscle), in panels of two muscles
/// ([`muscle_groups`]), written to `path` and, for many muscles, further pages
/// ([`PANELS_PER_PAGE`]); returns the files written. `runs` pairs a label (e.g. the resolver)
/// with its trace; a single run gets plain labels. `range`: the y-range the lines are pinned
/// to ([`pin_to_range`]).
pub(crate) fn muscle_figure(
    path: &Path,
    title: &str,
    y_label: &str,
    runs: &[(&str, &Trace)],
    f: impl Fn(&crate::sim::StepRecord, usize) -> f64 + Copy,
    range: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>, PlotError> {
    muscle_figure_with_limits(path, title, y_label, runs, f, &[], range)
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
    range: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>, PlotError> {
    paged_line_panels(path, title, &muscle_panels(y_label, runs, f, limits, range))
}

/// The file of page `k` (0-based) of a figure at `path`: `path` itself, then
/// `<stem>_<k + 1>.<ext>`.
fn page_path(path: &Path, k: usize) -> PathBuf {
    if k == 0 {
        return path.to_path_buf();
    }
    let stem = path.file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let ext = path.extension().map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
    path.with_file_name(format!("{stem}_{}{ext}", k + 1))
}

/// `title` on page `k` of `pages`.
fn page_title(title: &str, k: usize, pages: usize) -> String {
    if pages > 1 {
        format!("{title} (page {} of {pages})", k + 1)
    } else {
        title.to_string()
    }
}

/// Line panels over time in [`GRID_COLUMNS`] columns, [`PANELS_PER_PAGE`] to a page; the
/// files written.
fn paged_line_panels(path: &Path, title: &str, panels: &[Panel]) -> Result<Vec<PathBuf>, PlotError> {
    write_pages(path, title, panels, 0)
}

/// Pages `from …` of [`paged_line_panels`]; the files written.
fn write_pages(path: &Path, title: &str, panels: &[Panel], from: usize) -> Result<Vec<PathBuf>, PlotError> {
    let pages = panels.len().div_ceil(PANELS_PER_PAGE).max(1);
    let mut files = Vec::with_capacity(pages);
    for k in from..pages {
        let page = &panels[(k * PANELS_PER_PAGE).min(panels.len())..((k + 1) * PANELS_PER_PAGE).min(panels.len())];
        let p = page_path(path, k);
        line_panels(&p, &page_title(title, k, pages), "time (s)", page, GRID_COLUMNS)?;
        files.push(p);
    }
    Ok(files)
}

/// Which side of the body a muscle's name says it is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Right,
    Left,
}

/// A muscle's name without its side and the side, when it names one: OpenSim's `_r` / `_l`
/// suffix (either case) or an `r_` / `l_` prefix.
fn side_stem(name: &str) -> Option<(&str, Side)> {
    let side = |c: u8| match c.to_ascii_lowercase() {
        b'r' => Some(Side::Right),
        b'l' => Some(Side::Left),
        _ => None,
    };
    let b = name.as_bytes();
    if b.len() > 2 && b[b.len() - 2] == b'_' {
        if let Some(s) = side(b[b.len() - 1]) {
            return Some((&name[..name.len() - 2], s));
        }
    }
    if b.len() > 2 && b[1] == b'_' {
        if let Some(s) = side(b[0]) {
            return Some((&name[2..], s));
        }
    }
    None
}

/// The muscles of each panel of a muscle figure, in order: a muscle named for one side with
/// its namesake on the other side (`soleus_r` with `soleus_l`: one function, both legs),
/// the rest two by two in file order (the paper's pairs on a one-sided model). Panels come
/// in the order of their first muscle.
fn muscle_groups(names: &[String]) -> Vec<Vec<usize>> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    // Stem (lower case) → its panel, while that panel holds one side only.
    let mut open: std::collections::HashMap<String, (usize, Side)> = std::collections::HashMap::new();
    for (i, name) in names.iter().enumerate() {
        if let Some((stem, side)) = side_stem(name) {
            let key = stem.to_ascii_lowercase();
            if let Some(&(g, other)) = open.get(&key) {
                if other != side {
                    groups[g].push(i);
                    open.remove(&key);
                    continue;
                }
            }
            open.insert(key, (groups.len(), side));
        }
        groups.push(vec![i]);
    }
    // The muscles left alone, two by two in order.
    let mut out: Vec<Vec<usize>> = Vec::with_capacity(groups.len());
    let mut filling: Option<usize> = None;
    for g in groups {
        if g.len() > 1 {
            out.push(g);
            continue;
        }
        match filling {
            Some(k) if out[k].len() < MUSCLES_PER_PANEL => out[k].extend(g),
            _ => {
                filling = Some(out.len());
                out.push(g);
            }
        }
    }
    out
}

/// Pin `series` to `[lo, hi]` when it leaves that range by more than [`OFF_SCALE_TOL`]:
/// every value beyond is drawn on the edge, and the label gives the series' extremes.
fn pin_to_range(series: &mut Series, (lo, hi): (f64, f64)) {
    let finite = || series.points.iter().map(|p| p.1).filter(|y| y.is_finite());
    let (min, max) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    let tol = OFF_SCALE_TOL * (hi - lo);
    if min >= lo - tol && max <= hi + tol {
        return;
    }
    for p in series.points.iter_mut() {
        if p.1.is_finite() {
            p.1 = p.1.clamp(lo, hi);
        }
    }
    series.label = format!("{} (off scale: {} to {})", series.label, fmt_extreme(min), fmt_extreme(max));
}

/// An extreme for a legend: three significant digits.
fn fmt_extreme(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() < 1e-3 {
        return format!("{v:.2e}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// The panels of [`muscle_figure_with_limits`].
fn muscle_panels(
    y_label: &str,
    runs: &[(&str, &Trace)],
    f: impl Fn(&crate::sim::StepRecord, usize) -> f64 + Copy,
    limits: &[f64],
    range: Option<(f64, f64)>,
) -> Vec<Panel> {
    let names = &runs[0].1.muscle_names;
    let (t0, t1) = time_span(runs);
    muscle_groups(names)
        .into_iter()
        .map(|group| {
            let mut ss = Vec::new();
            let limit_line =
                |label: String, lim: f64| Series { label, points: vec![(t0, lim), (t1, lim)], style: LineStyle::Limit };
            // The panel's limits: one grey line when they are all equal, else one per muscle
            // in its colour (a limit line takes the colour of the series before it).
            let lims: Vec<f64> =
                group.iter().filter_map(|&i| limits.get(i).copied()).filter(|l| l.is_finite()).collect();
            let shared = lims.len() == group.len() && lims.windows(2).all(|w| w[0] == w[1]);
            if let (true, Some(&lim)) = (shared, lims.first()) {
                ss.push(limit_line(format!("a_max = {lim}"), lim));
            }
            for &i in &group {
                let name = &names[i];
                for (ri, (label, tr)) in runs.iter().enumerate() {
                    let l = if runs.len() == 1 { name.clone() } else { format!("{name} ({label})") };
                    let style = if ri == 0 { LineStyle::Solid } else { LineStyle::Dashed };
                    let mut line = series(tr, l, style, move |r| f(r, i));
                    if let Some(range) = range {
                        pin_to_range(&mut line, range);
                    }
                    ss.push(line);
                }
                if let Some(&lim) = limits.get(i).filter(|l| l.is_finite() && !shared) {
                    ss.push(limit_line(format!("{name} a_max = {lim}"), lim));
                }
            }
            let title: Vec<&str> = group.iter().map(|&i| names[i].as_str()).collect();
            Panel { title: title.join(" and "), y_label: y_label.to_string(), series: ss, log_y: false }
        })
        .collect()
}

/// Panels of the actuators' values over time, [`ACTUATORS_PER_PANEL`] lines to a panel:
/// `groups` pairs a panel title and unit with the actuators' `(name, values over time)`.
fn actuator_panels(groups: Vec<(String, String, Vec<Series>)>) -> Vec<Panel> {
    let mut panels = Vec::new();
    for (title, unit, lines) in groups {
        // As many panels as the cap needs, the lines shared evenly between them.
        let parts = lines.len().div_ceil(ACTUATORS_PER_PANEL);
        let per = lines.len().div_ceil(parts.max(1));
        let mut lines = lines.into_iter();
        for k in 0..parts {
            let chunk: Vec<Series> = lines.by_ref().take(per).collect();
            let title = if parts > 1 { format!("{title} ({} of {parts})", k + 1) } else { title.clone() };
            panels.push(Panel { title, y_label: unit.clone(), series: chunk, log_y: false });
        }
    }
    panels
}

/// The actuators of a run (the trace's `actuator_<name>_<unit>` columns): their forces, one
/// panel group per unit (N, N·m).
fn run_actuator_panels(trace: &Trace) -> Vec<Panel> {
    let k = trace.actuator_columns.len() / 2;
    let units = [("_n", "Actuator forces", "force (N)"), ("_nm", "Actuator moments", "moment (N·m)")];
    let groups = units
        .iter()
        .map(|(suffix, title, unit)| {
            let lines: Vec<Series> = trace.actuator_columns[..k]
                .iter()
                .enumerate()
                .filter_map(|(j, c)| {
                    let name = c.strip_prefix("actuator_")?.strip_suffix(suffix)?;
                    Some(series(trace, name.to_string(), LineStyle::Solid, move |r| {
                        r.actuator_force.get(j).copied().unwrap_or(f64::NAN)
                    }))
                })
                .collect();
            (title.to_string(), unit.to_string(), lines)
        })
        .filter(|g| !g.2.is_empty())
        .collect();
    actuator_panels(groups)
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
    type Job<'a> = Box<dyn Fn() -> Result<Vec<PathBuf>, PlotError> + Send + Sync + 'a>;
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
        Ok(vec![p])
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
        Ok(vec![p])
    }));
    type Quantity = fn(&crate::sim::StepRecord, usize) -> f64;
    type Figure<'a> = (&'a str, &'a str, &'a str, Quantity, &'a [f64], Option<(f64, f64)>);
    let figures: [Figure; 3] = [
        ("rates.png", "CE shortening rates u (the paper's 'activations')", "u (m/s)", |r, i| r.u[i], &[], None),
        ("forces.png", "Muscle forces", "force (N)", |r, i| r.phi[i], &[], None),
        (
            "activations.png",
            "Estimated neural activations a (dashed: a_max)",
            "activation",
            |r, i| r.activation[i],
            a_max,
            Some(ACTIVATION_RANGE),
        ),
    ];
    for (file, title, unit, f, limits, range) in figures {
        jobs.push(Box::new(move || {
            let p = dir.join(file);
            muscle_figure_with_limits(&p, &format!("{title} ({tag})"), unit, &[(resolver, trace)], f, limits, range)
        }));
    }
    if !trace.actuator_columns.is_empty() {
        jobs.push(Box::new(move || {
            let p = dir.join("actuators.png");
            paged_line_panels(&p, &format!("Residual and reserve actuators ({tag})"), &run_actuator_panels(trace))
        }));
    }
    if let Some(so) = &so_trace {
        jobs.push(Box::new(move || {
            let p = dir.join("activations_vs_static_opt.png");
            let runs = [(resolver, trace), ("static optimisation", so)];
            let title =
                format!("Activations (solid) against static optimisation's at the same states (dashed) ({tag})");
            muscle_figure(&p, &title, "activation", &runs, |r, i| r.activation[i], Some(ACTIVATION_RANGE))
        }));
    }
    if !trace.load_columns.is_empty() {
        jobs.push(Box::new(move || {
            let p = dir.join("loads.png");
            load_figure(&p, &format!("External loads ({tag})"), trace)?;
            Ok(vec![p])
        }));
    }
    #[cfg(feature = "parallel")]
    let done: Vec<_> = {
        use rayon::prelude::*;
        jobs.par_iter().map(|job| job()).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let done: Vec<_> = jobs.iter().map(|job| job()).collect();
    let mut files = Vec::new();
    for d in done {
        files.extend(d?);
    }
    Ok(files)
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

/// The figure of activations over time (muscles in pairs, `muscle_groups`, then the
/// actuators' controls), written to `path` and, for many muscles, further pages.
pub fn static_opt_figure(
    path: &Path,
    title: &str,
    so: &crate::static_opt::along::MotionStaticOpt,
) -> crate::Result<()> {
    static_opt_figure_split(path, title, so, None, || Ok::<(), ()>(())).1
}

/// The panels of the static-optimisation figure: the muscles' activations (pinned to
/// [`ACTIVATION_RANGE`]), then the actuators' controls `f / F_opt`.
fn static_opt_panels(so: &crate::static_opt::along::MotionStaticOpt) -> Vec<Panel> {
    let trace =
        crate::run::compare::ActivationTable::from_static_opt(so).to_trace(&so.coordinate_names, &so.muscle_names);
    let mut panels =
        muscle_panels("activation", &[("static_opt", &trace)], |r, i| r.activation[i], &[], Some(ACTIVATION_RANGE));
    // On the muscles' time base (from the first frame), frame by frame.
    let (k, t0) = (stride(so.time.len()), so.time.first().copied().unwrap_or(0.0));
    let lines: Vec<Series> = so
        .actuator_names
        .iter()
        .enumerate()
        .map(|(j, name)| Series {
            label: name.clone(),
            points: so
                .time
                .iter()
                .zip(&so.actuator_control)
                .step_by(k)
                .map(|(t, x)| (t - t0, x.get(j).copied().unwrap_or(f64::NAN)))
                .collect(),
            style: LineStyle::Solid,
        })
        .collect();
    if !lines.is_empty() {
        panels.extend(actuator_panels(vec![(
            "Actuator controls".to_string(),
            "control (f / F_opt)".to_string(),
            lines,
        )]));
    }
    panels
}

/// The number of panels on the first page of [`static_opt_figure`] for a model with
/// `muscles` (names) and `actuators`.
fn static_opt_first_page(muscles: &[String], actuators: usize) -> usize {
    (muscle_groups(muscles).len() + actuators.div_ceil(ACTUATORS_PER_PANEL)).min(PANELS_PER_PAGE)
}

/// The buffers of [`static_opt_figure_split`]'s first page for a model with `muscles`
/// (names) and `actuators`, made ahead of time ([`Canvas::for_panels`]).
pub fn static_opt_canvas(muscles: &[String], actuators: usize) -> Canvas {
    Canvas::for_panels(static_opt_first_page(muscles, actuators), GRID_COLUMNS)
}

/// [`static_opt_figure`] with its first page drawn by two threads, with `beside` run first on
/// the calling thread (`line_panels_split`: no figure is written when `beside` fails); the
/// same pixels. Further pages are drawn after. Returns `beside`'s result and the figure's.
pub fn static_opt_figure_split<T, E>(
    path: &Path,
    title: &str,
    so: &crate::static_opt::along::MotionStaticOpt,
    canvas: Option<Canvas>,
    beside: impl FnOnce() -> Result<T, E>,
) -> (Result<T, E>, crate::Result<()>) {
    let panels = static_opt_panels(so);
    let pages = panels.len().div_ceil(PANELS_PER_PAGE).max(1);
    let first = &panels[..panels.len().min(PANELS_PER_PAGE)];
    let (done, mut drawn) =
        line_panels_split(path, &page_title(title, 0, pages), "time (s)", first, GRID_COLUMNS, canvas, beside);
    if done.is_ok() && drawn.is_ok() && pages > 1 {
        drawn = write_pages(path, title, &panels, 1).map(|_| ());
    }
    let drawn = drawn.map_err(|e| crate::SinewError::Io {
        path: e.path.clone(),
        action: "plot",
        source: std::io::Error::other(e.reason),
    });
    (done, drawn)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn named(groups: Vec<Vec<usize>>, n: &[String]) -> Vec<Vec<String>> {
        groups.into_iter().map(|g| g.into_iter().map(|i| n[i].clone()).collect()).collect()
    }

    #[test]
    fn muscles_on_both_sides_are_drawn_with_their_namesake() {
        // gait10dof18musc's order: the right leg's nine, then the left leg's.
        let stems =
            ["hamstrings", "bifemsh", "glut_max", "iliopsoas", "rect_fem", "vasti", "gastroc", "soleus", "tib_ant"];
        let n: Vec<String> = ["_r", "_l"].iter().flat_map(|s| stems.iter().map(move |m| format!("{m}{s}"))).collect();
        let g = named(muscle_groups(&n), &n);
        assert_eq!(g.len(), 9);
        for (panel, stem) in g.iter().zip(stems) {
            assert_eq!(panel, &vec![format!("{stem}_r"), format!("{stem}_l")]);
        }
        // Prefixes and capitals name a side too; the sides may come in any order.
        let n = names(&["R_soleus", "l_gastroc", "L_soleus", "r_gastroc"]);
        assert_eq!(
            named(muscle_groups(&n), &n),
            vec![names(&["R_soleus", "L_soleus"]), names(&["l_gastroc", "r_gastroc"])]
        );
    }

    #[test]
    fn muscles_without_a_namesake_pair_up_in_file_order() {
        // arm26: no sides, the paper's pairs in file order.
        let n = names(&["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]);
        assert_eq!(
            named(muscle_groups(&n), &n),
            vec![names(&["TRIlong", "TRIlat"]), names(&["TRImed", "BIClong"]), names(&["BICshort", "BRA"])]
        );
        // A one-legged model (leg6dof9musc's `_r` only), and a lone muscle among pairs.
        let n = names(&["hamstrings_r", "bifemsh_r", "glut_max_r", "soleus_r", "soleus_l", "lumbar"]);
        assert_eq!(
            named(muscle_groups(&n), &n),
            vec![
                names(&["hamstrings_r", "bifemsh_r"]),
                names(&["glut_max_r", "lumbar"]),
                names(&["soleus_r", "soleus_l"])
            ]
        );
        // "bar_" and "a_r_b" are not sides.
        assert_eq!(side_stem("bar_"), None);
        assert_eq!(side_stem("sar_t"), None);
        assert_eq!(side_stem("x_r"), Some(("x", Side::Right)));
    }

    #[test]
    fn off_scale_activations_are_pinned_and_their_extremes_named() {
        let line = |ys: &[f64]| Series {
            label: "m".into(),
            points: ys.iter().enumerate().map(|(k, y)| (k as f64, *y)).collect(),
            style: LineStyle::Solid,
        };
        // Round-off past the range is left alone.
        let mut s = line(&[-1e-6, 0.5, 1.0 + 1e-6]);
        pin_to_range(&mut s, ACTIVATION_RANGE);
        assert_eq!(s.label, "m");
        assert_eq!(s.points[0].1, -1e-6);
        // A pseudoinverse's 11.8 is drawn on the edge, and the legend says how far it went.
        let mut s = line(&[-0.25, 0.5, 11.8, f64::NAN]);
        pin_to_range(&mut s, ACTIVATION_RANGE);
        let ys: Vec<f64> = s.points.iter().map(|p| p.1).collect();
        assert_eq!(&ys[..3], &[0.0, 0.5, 1.0]);
        assert!(ys[3].is_nan());
        assert_eq!(s.label, "m (off scale: -0.250 to 11.8)");
    }

    #[test]
    fn pages_after_the_first_are_numbered() {
        let p = Path::new("/x/activations.png");
        assert_eq!(page_path(p, 0), p);
        assert_eq!(page_path(p, 1), Path::new("/x/activations_2.png"));
        assert_eq!(page_title("T", 2, 4), "T (page 3 of 4)");
        assert_eq!(page_title("T", 0, 1), "T");
    }
}
