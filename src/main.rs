//! The `sinew` command-line tool. See `sinew --help` and the README.
//!
//! Every command writes all its files first and returns its report as text; `main` prints it
//! through one writer ([`write_stdout`]): a closed pipe ends the process quietly with status
//! 141 (128 + SIGPIPE), any other write error (a full disk) with a one-line error and status 1.

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sinew::compare::{Comparison, ComparisonRuns};
use sinew::motion::results::OpenSimResults;
use sinew::output::{ensure_dir, write_json};
use sinew::report::{RunSummary, SummaryBuilder};
use sinew::sim::{simulate_with, CsvTrace, Decimated, Observer, RunInfo, SimOptions, StepRecord};
use sinew::{Problem, ResolverKind};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Exit status after a closed standard output (128 + SIGPIPE), as a shell reports a process
/// killed by SIGPIPE.
const EXIT_BROKEN_PIPE: u8 = 141;

#[derive(Parser)]
#[command(
    name = "sinew",
    version,
    about = "Backstepping control of muscle-driven musculoskeletal models, with redundancy resolution by pseudoinverse or QP"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress bars, tables, summaries or warnings; only errors (on stderr). Files are
    /// still written.
    #[arg(long, short, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Load and check a problem file; print a short summary.
    Validate {
        /// Problem file (JSON).
        problem: PathBuf,
    },
    /// Model quantities at one state: M, c, g, muscle lengths and moment arms.
    Inspect {
        /// Problem file (JSON).
        problem: PathBuf,
        /// Joint angles (rad), comma separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
        q: Vec<f64>,
        /// Joint velocities (rad/s), comma separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qd: Option<Vec<f64>>,
        /// Read --q in degrees and --qd in deg/s instead.
        #[arg(long)]
        deg: bool,
        /// Print one JSON object (the interface other tools read).
        #[arg(long)]
        json: bool,
        /// A body point `BODY:x,y,z` (m, body frame): its world position, velocity and
        /// translational Jacobian (repeatable).
        #[arg(long = "point", allow_hyphen_values = true)]
        points: Vec<String>,
    },
    /// Run one closed-loop simulation; write trajectory.csv, summary.json and plots.
    Simulate {
        /// Problem file (JSON).
        problem: PathBuf,
        /// Resolver (default: the problem file's).
        #[arg(long)]
        resolver: Option<ResolverKind>,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run each resolver on the same problem and seed; print a side-by-side table and write
    /// compare.json plus comparison figures.
    Compare {
        /// Problem file (JSON).
        problem: PathBuf,
        /// Resolvers, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "pinv,qp")]
        resolvers: Vec<ResolverKind>,
        /// An external activation table (e.g. OpenSim's `_StaticOptimization_activation.sto`)
        /// compared as one more row and curve per muscle (needs a motion reference).
        #[arg(long)]
        reference_sto: Option<PathBuf>,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run a what-if weighting study (every variant × seed, in parallel); print a table and
    /// write study.json, study.csv and figures (or, with --shard, a partial result).
    Study {
        /// Study file (JSON).
        study: PathBuf,
        /// Output folder (default `out/<study name>/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all available cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only shard K of N (0-based K, e.g. `$SLURM_ARRAY_TASK_ID/4`): the jobs whose
        /// index ≡ K (mod N); writes `study-part-K-of-N.json` for `sinew study-merge`.
        #[arg(long, value_parser = parse_shard_arg)]
        shard: Option<(usize, usize)>,
        /// Reuse finished jobs' results in `DIR/runs/` that belong to this study.
        #[arg(long)]
        resume: bool,
        /// Skip the PNG figures.
        #[arg(long)]
        no_plots: bool,
        #[command(flatten)]
        motion: MotionArgs,
    },
    /// Convert an OpenSim 4 model (.osim) into a sinew problem file; print what was imported
    /// and what was skipped.
    Import {
        /// OpenSim model file.
        model: PathBuf,
        /// Problem file to write (JSON).
        #[arg(long)]
        out: PathBuf,
        /// Drop unsupported elements that change kinematics or paths (with a warning written
        /// into the problem's description) instead of failing.
        #[arg(long)]
        skip_unsupported: bool,
    },
    /// Static optimization along a motion, as OpenSim's StaticOptimization: inverse dynamics
    /// of the (filtered) motion, then min Σa² per frame; writes
    /// static_optimization_activation.sto, static_optimization_force.sto, summary.json and a
    /// figure.
    StaticOpt {
        /// Problem file (JSON) or OpenSim model (.osim).
        problem: PathBuf,
        /// Motion (.mot/.sto, or CSV with a header), columns matched by coordinate name.
        #[arg(long)]
        motion: PathBuf,
        /// Zero-phase Butterworth low-pass of the motion (cut-off in Hz, e.g. 6).
        #[arg(long)]
        lowpass_hz: Option<f64>,
        /// Output folder (default `out/<problem>-static-opt/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the PNG figure.
        #[arg(long)]
        no_plots: bool,
        /// Add a reserve actuator on every coordinate with this optimal force (N·m per unit
        /// control; N for a translation), as OpenSim's reserve CoordinateActuators.
        #[arg(long, value_name = "F_OPT")]
        reserves: Option<f64>,
        /// Weight of each reserve's control squared in the cost (default 1, OpenSim's).
        #[arg(long, value_name = "W", requires = "reserves")]
        reserve_weight: Option<f64>,
    },
    /// Merge the partial results of a sharded study into the full report (same table,
    /// study.json, study.csv and figures as one unsharded run).
    StudyMerge {
        /// Folders holding `study-part-K-of-N.json` files (or such files).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output folder (default: the first folder given).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the PNG figures.
        #[arg(long)]
        no_plots: bool,
    },
}

fn parse_shard_arg(s: &str) -> std::result::Result<(usize, usize), String> {
    sinew::study::parse_shard(s)
}

/// Flags shared by the commands that simulate; each overrides the problem file's setting.
#[derive(clap::Args)]
struct RunArgs {
    /// Seed of the random initial posture.
    #[arg(long)]
    seed: Option<u64>,
    /// Duration (s).
    #[arg(long)]
    t_end: Option<f64>,
    /// Step (s): the fixed step of rk4/euler, the record step of every integrator.
    #[arg(long)]
    dt: Option<f64>,
    /// Integrator: rk4, euler or dopri5 (default: the problem's `simulation.integrator`).
    #[arg(long)]
    integrator: Option<sinew::sim::Integrator>,
    /// Relative tolerance of dopri5 (default: the problem's `simulation.adaptive.rtol`).
    #[arg(long)]
    rtol: Option<f64>,
    /// Absolute tolerance of dopri5 on coordinates and tendon lengths, rad or m (default: the
    /// problem's `simulation.adaptive.atol`; velocities use `simulation.adaptive.atol_velocity`).
    #[arg(long)]
    atol: Option<f64>,
    /// Output folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Skip the PNG figures.
    #[arg(long)]
    no_plots: bool,
    #[command(flatten)]
    motion: MotionArgs,
}

/// `--motion FILE [--lowpass-hz F]`: an OpenSim motion as the reference (replacing the problem
/// file's), columns matched by coordinate name.
#[derive(clap::Args, Clone, Default)]
struct MotionArgs {
    /// Motion to follow (.mot/.sto, or CSV with a header): replaces the problem's reference.
    #[arg(long)]
    motion: Option<PathBuf>,
    /// Zero-phase Butterworth low-pass of the motion (cut-off in Hz, e.g. 6).
    #[arg(long, requires = "motion")]
    lowpass_hz: Option<f64>,
}

impl MotionArgs {
    /// The problem with the motion as its reference (re-validated), or as it is.
    fn apply(&self, p: Problem) -> Result<Problem> {
        let Some(motion) = &self.motion else { return Ok(p) };
        Ok(sinew::motion::with_motion(&p, motion, self.lowpass_hz)?)
    }
}

impl RunArgs {
    fn options(&self, p: &Problem) -> SimOptions {
        let mut o = SimOptions::from_problem(p);
        o.seed = self.seed.unwrap_or(o.seed);
        o.t_end_s = self.t_end.unwrap_or(o.t_end_s);
        o.dt_s = self.dt.unwrap_or(o.dt_s);
        o.integrator = self.integrator.unwrap_or(o.integrator);
        o.adaptive.rtol = self.rtol.unwrap_or(o.adaptive.rtol);
        o.adaptive.atol = self.atol.unwrap_or(o.adaptive.atol);
        o
    }

    fn out_dir(&self, default: String) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from("out").join(default))
    }
}

/// What a command has to say once its files are written: text for stdout and warning lines
/// for stderr. Neither is shown with `--quiet`.
#[derive(Default)]
struct Report {
    /// The table or summary, printed on stdout.
    stdout: String,
    /// One line each, printed on stderr after the stdout text.
    warnings: Vec<String>,
}

impl Report {
    fn text(stdout: String) -> Self {
        Report { stdout, warnings: Vec::new() }
    }
}

/// Standard output could not be written (closed pipe, full disk).
#[derive(Debug)]
struct StdoutError(std::io::Error);

impl std::fmt::Display for StdoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write to standard output: {}", self.0)
    }
}

impl std::error::Error for StdoutError {}

/// The one place where the binary writes to stdout: all of `text`, flushed, or the error.
fn write_stdout(text: &str) -> std::result::Result<(), StdoutError> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes()).and_then(|()| out.flush()).map_err(StdoutError)
}

/// A line on stderr; a closed or full stderr is ignored (there is nowhere left to report it).
fn write_stderr_line(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
    let _ = err.flush();
}

fn vector_arg(name: &str, v: &[f64], n: usize, deg: bool) -> Result<Vec<f64>> {
    if v.len() != n {
        bail!("--{name}: got {} values, the model has {n} joints", v.len());
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        bail!("--{name}: value {} ({}) is not a finite number", i + 1, v[i]);
    }
    Ok(v.iter().map(|x| if deg { x.to_radians() } else { *x }).collect())
}

fn rows(m: &sinew::math::DMat) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

/// Parse `--point BODY:x,y,z` into the inspected point (an error names the argument).
fn point_arg(p: &sinew::Problem, q: &[f64], qd: &[f64], arg: &str) -> Result<sinew::inspect::PointInspection> {
    let bad = |why: String| anyhow::anyhow!("argument --point `{arg}`: {why} (expected BODY:x,y,z in m, body frame)");
    let (body, xyz) = arg.split_once(':').ok_or_else(|| bad("no `:` between the body and the point".into()))?;
    let v: Vec<f64> = xyz
        .split(',')
        .map(|s| s.trim().parse::<f64>().map_err(|_| bad(format!("`{s}` is not a number"))))
        .collect::<Result<_>>()?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad(format!("needs 3 finite coordinates, got {}", v.len())));
    }
    sinew::inspect::Inspection::point(p, q, qd, body, [v[0], v[1], v[2]]).ok_or_else(|| {
        let names: Vec<&str> = p.model.tree.bodies.iter().map(|b| b.name.as_str()).collect();
        bad(format!("unknown body `{body}` (bodies: {})", names.join(", ")))
    })
}

fn inspect(problem: &Path, q: &[f64], qd: Option<&[f64]>, deg: bool, json: bool, points: &[String]) -> Result<Report> {
    let p = load_problem(problem)?;
    let n = p.model.dof();
    let q = vector_arg("q", q, n, deg)?;
    let qd = match qd {
        Some(v) => vector_arg("qd", v, n, deg)?,
        None => vec![0.0; n],
    };
    let d = p.model.dynamics(&q, &qd);
    let k = p.model.muscle_kinematics(&q, &qd);
    let coordinates = p.model.tree.coordinate_names();
    let points = points.iter().map(|a| point_arg(&p, &q, &qd, a)).collect::<Result<Vec<_>>>()?;
    if json {
        let mut v = sinew::inspect::Inspection::at(&p, &q, &qd);
        v.points = points;
        return Ok(Report::text(serde_json::to_string_pretty(&v)? + "\n"));
    }
    let mut s = String::new();
    writeln!(
        s,
        "{} at q = {:?} deg, q̇ = {:?} rad/s",
        p.name,
        q.iter().map(|x| round(x.to_degrees(), 4)).collect::<Vec<_>>(),
        qd
    )?;
    writeln!(s, "joints: {}", coordinates.join(", "))?;
    writeln!(s, "mass matrix M(q) (kg·m²):")?;
    for r in rows(&d.mass_matrix) {
        writeln!(s, "  {}", r.iter().map(|x| format!("{x:12.6e}")).collect::<Vec<_>>().join(" "))?;
    }
    writeln!(s, "coriolis c(q, q̇) (N·m): {}", fmt_vec(d.coriolis.as_slice()))?;
    writeln!(s, "gravity  g(q)    (N·m): {}", fmt_vec(d.gravity.as_slice()))?;
    writeln!(s, "total mass: {:.5} kg", p.model.tree.total_mass())?;
    writeln!(s, "{:<18} {:>10}  moment arms (mm) per joint", "muscle", "length (m)")?;
    for (i, mu) in p.model.muscles.iter().enumerate() {
        let arms: Vec<String> = k.moment_arms.row(i).iter().map(|x| format!("{:8.2}", x * 1000.0)).collect();
        writeln!(s, "{:<18} {:>10.5}  {}", mu.name, k.length[i], arms.join(" "))?;
    }
    for pt in &points {
        writeln!(s, "point {}:{:?} (body frame, m):", pt.body, pt.point)?;
        writeln!(s, "  position (m): {}", fmt_vec(&pt.position))?;
        writeln!(s, "  velocity (m/s): {}", fmt_vec(&pt.velocity))?;
        for (r, axis) in pt.jacobian.iter().zip(["x", "y", "z"]) {
            writeln!(s, "  ∂{axis}/∂q: {}", fmt_vec(r))?;
        }
    }
    Ok(Report::text(s))
}

fn round(x: f64, d: i32) -> f64 {
    let s = 10f64.powi(d);
    (x * s).round() / s
}

fn fmt_vec(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:12.6e}")).collect::<Vec<_>>().join(" ")
}

fn validate(problem: &Path) -> Result<Report> {
    let p = load_problem(problem)?;
    let m = &p.model;
    let mut s = String::new();
    writeln!(s, "{}: ok", problem.display())?;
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
    writeln!(
        s,
        "  reference target: {:?} deg",
        p.reference.target().iter().map(|x| round(x.to_degrees(), 3)).collect::<Vec<_>>()
    )?;
    writeln!(s, "  resolver: {}", p.resolver.kind)?;
    Ok(Report::text(s))
}

/// The one-screen summary of a run.
fn summary_text(s: &RunSummary) -> String {
    let mut out = String::new();
    let settle = s.tracking.settling_time_s.map_or("never".to_string(), |t| format!("{t:.3} s"));
    let _ = writeln!(
        out,
        "{} / {} / seed {}: RMS error {:.3}°, final error {:.4}°, settling {} | V {:.3e} → {:.3e} | {} evaluations, {:.1} µs mean solve, {} saturated | wall {:.3} s (simulation {:.3} s, recording {:.3} s)",
        s.problem, s.resolver, s.seed, s.tracking.rms_error_deg, s.tracking.final_error_deg, settle, s.lyapunov.v0, s.lyapunov.v_end,
        s.resolver_stats.evaluations, s.resolver_stats.mean_solve_us, s.resolver_stats.saturated, s.wall_time_s,
        s.wall_time_s - s.recording_wall_time_s, s.recording_wall_time_s
    );
    let _ = writeln!(
        out,
        "{:<18} {:>10} {:>10} {:>11} {:>10} {:>10}",
        "muscle", "force (N)", "F/F_max", "activation", "act share", "effort"
    );
    for m in &s.muscles {
        let _ = writeln!(
            out,
            "{:<18} {:>10.2} {:>10.4} {:>11.4} {:>10.3} {:>10.3}",
            m.name, m.final_force_n, m.final_force_frac, m.final_activation, m.final_activation_share, m.effort_share
        );
    }
    out + &sinew::loads::summary::table(&s.loads)
}

/// One warning line per muscle that broke a limit (a > a_max, F > F_max, F < F_min), naming
/// each broken limit with its value and the share of the run's time spent beyond it, e.g.
/// `warning: DELT2: a > a_max (1.00) for 87.3 % of the run; F > F_max (1103.0 N) for 80.1 % of
/// the run`. `tag` names the run in a comparison.
fn limit_warnings(p: &Problem, s: &RunSummary, tag: Option<&str>) -> Vec<String> {
    let t_end = s.t_end;
    if t_end.is_nan() || t_end <= 0.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for (i, m) in s.muscles.iter().enumerate() {
        let (Some(lim), Some(mu)) = (p.limits.get(i), p.model.muscles.get(i)) else { continue };
        let broken: Vec<String> = [
            (m.time_above_a_max_s, format!("a > a_max ({:.2})", lim.a_max)),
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

fn compare_cmd(
    problem: &Path,
    resolvers: &[ResolverKind],
    reference_sto: Option<&Path>,
    args: &RunArgs,
    quiet: bool,
) -> Result<Report> {
    let p = args.motion.apply(load_problem(problem)?)?;
    if resolvers.is_empty() {
        bail!("--resolvers: name at least one resolver");
    }
    let o = args.options(&p);
    let dir = args.out_dir(format!("{}-compare", p.name));
    // One resolver at a time through the comparison harness, so that the bar can tell which.
    let bar = JobsBar::new(!quiet, &format!("{} compare", p.name), resolvers.len());
    let mut runs = ComparisonRuns {
        comparison: Comparison { problem: p.name.clone(), runs: Vec::new(), activation_rows: Vec::new() },
        sims: Vec::new(),
        tables: Vec::new(),
    };
    for k in resolvers {
        bar.working_on(k.name());
        let one = sinew::compare::compare(&p, std::slice::from_ref(k), &o)?;
        runs.comparison.runs.extend(one.comparison.runs);
        runs.sims.extend(one.sims);
        bar.done_one();
    }
    bar.finish();
    let tables = sinew::compare::motion_activation_tables(&p, reference_sto)?;
    sinew::compare::add_activation_rows(&mut runs, &tables);
    let wrote = if args.no_plots {
        ensure_dir(&dir)?;
        write_json(&dir.join("compare.json"), &runs.comparison)?;
        format!("wrote compare.json to {}\n", dir.display())
    } else {
        let files = sinew::compare::write_outputs(&dir, &runs)?;
        format!("wrote compare.json and {} figures to {}\n", files.len() - 1, dir.display())
    };
    let warnings: Vec<String> =
        runs.comparison.runs.iter().flat_map(|s| limit_warnings(&p, s, Some(s.resolver.as_str()))).collect();
    let mut warnings: Vec<String> = motion_notes(&p).into_iter().chain(warnings).collect();
    for t in &runs.comparison.activation_rows {
        if let Some(f) = t.failed_frames.filter(|f| *f > 0) {
            warnings.push(format!("warning: {}: {f} frames failed (see sinew static-opt for each reason)", t.label));
        }
    }
    let text = sinew::compare::table(&runs.comparison) + &sinew::compare::activation_rows_table(&runs.comparison);
    Ok(Report { stdout: text + &wrote, warnings })
}

/// Records kept for the figures of one run (the trace is decimated to about this many).
const FIGURE_RECORDS: usize = 4000;

fn simulate_cmd(problem: &Path, resolver: Option<ResolverKind>, args: &RunArgs, quiet: bool) -> Result<Report> {
    let p = args.motion.apply(load_problem(problem)?)?;
    let mut o = args.options(&p);
    o.resolver = resolver.unwrap_or(o.resolver);
    let dir = args.out_dir(format!("{}-{}", p.name, o.resolver));
    ensure_dir(&dir)?;
    // The run streams trajectory.csv (committed only if the run succeeds), builds the summary
    // and keeps a thinned trace for the figures: memory does not grow with the run's length.
    let mut csv = CsvTrace::create(&dir.join("trajectory.csv"))?;
    // Unknown point loads: first the run without them, for the points' undisturbed paths.
    let mut summary = SummaryBuilder::new(&p, &o).with_nominal_paths(sinew::loads::nominal_point_paths(&p, &o)?);
    let mut figures = Decimated::new(FIGURE_RECORDS);
    let mut bar = StepBar::new(!quiet);
    let mut opensim = OpenSimResults::new(&p.model);
    let run = match simulate_with(&p, &o, &mut (&mut csv, &mut summary, &mut figures, &mut bar, &mut opensim)) {
        Ok(run) => run,
        // A run that fails after it started keeps its trajectory up to the failure.
        Err(e) if summary.records() > 0 => {
            csv.commit()?;
            bail!("{e}; trajectory.csv up to that point is in {}", dir.display());
        }
        Err(e) => return Err(e.into()),
    };
    csv.commit()?;
    let summary = summary.finish(&p, &run);
    write_json(&dir.join("summary.json"), &summary)?;
    opensim.write(&dir, &p.name)?;
    let wrote = if args.no_plots {
        format!("wrote trajectory.csv, summary.json, motion.mot, activation.sto, force.sto to {}\n", dir.display())
    } else {
        let a_max: Vec<f64> = p.limits.iter().map(|l| l.a_max).collect();
        let trace = figures.into_trace();
        let files = sinew::figures::run_figures(&dir, &p.name, o.resolver.name(), &trace, &a_max)?;
        format!(
            "wrote trajectory.csv, summary.json, motion.mot, activation.sto, force.sto and {} figures to {}\n",
            files.len(),
            dir.display()
        )
    };
    let mut warnings = motion_notes(&p);
    warnings.extend(limit_warnings(&p, &summary, None));
    Ok(Report { stdout: summary_text(&summary) + &wrote, warnings })
}

/// Template of the progress bars: label, bar, percentage, elapsed and remaining time.
const BAR_TEMPLATE: &str = "{msg} [{bar:30}] {percent:>3}%  {elapsed} elapsed, ~{eta} left";

fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template(BAR_TEMPLATE).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("#>-")
}

/// A progress bar over the records of one run, as an [`Observer`] of the loop. It draws on
/// stderr only when stderr is a terminal (indicatif's `ProgressDrawTarget::stderr()` hides
/// itself otherwise), and never with `--quiet`.
struct StepBar {
    enabled: bool,
    bar: Option<ProgressBar>,
}

impl StepBar {
    fn new(enabled: bool) -> Self {
        StepBar { enabled, bar: None }
    }
}

impl Observer for StepBar {
    fn start(&mut self, info: &RunInfo) {
        if self.enabled {
            let bar = ProgressBar::with_draw_target(Some(info.records as u64), ProgressDrawTarget::stderr());
            bar.set_style(bar_style());
            bar.set_message(format!("{} [{}]", info.problem, info.resolver));
            self.bar = Some(bar);
        }
    }

    fn record(&mut self, _rec: &StepRecord) -> sinew::Result<()> {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
        Ok(())
    }

    fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

/// A progress bar over whole jobs (the resolvers of `compare`), with the same rules as
/// [`StepBar`].
struct JobsBar {
    bar: Option<ProgressBar>,
    label: String,
}

impl JobsBar {
    fn new(enabled: bool, label: &str, jobs: usize) -> Self {
        let bar = enabled.then(|| {
            let bar = ProgressBar::with_draw_target(Some(jobs as u64), ProgressDrawTarget::stderr());
            bar.set_style(bar_style());
            bar.set_message(label.to_string());
            bar
        });
        JobsBar { bar, label: label.to_string() }
    }

    fn working_on(&self, what: &str) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!("{}: {what}", self.label));
        }
    }

    fn done_one(&self) {
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

struct StudyArgs {
    out: Option<PathBuf>,
    jobs: Option<usize>,
    shard: Option<(usize, usize)>,
    resume: bool,
    no_plots: bool,
    quiet: bool,
    motion: MotionArgs,
}

/// Study progress: one tick per finished job, as a [`sinew::study::StudyObserver`] (the
/// bar is `Sync`, the jobs run on a thread pool).
struct StudyBar(JobsBar);

impl sinew::study::StudyObserver for StudyBar {
    fn job_finished(&self, _done: usize, _total: usize, record: &sinew::study::RunRecord) {
        self.0.working_on(&format!("{} seed {}", record.variant, record.seed));
        self.0.done_one();
    }
}

fn study_cmd(path: &Path, a: StudyArgs) -> Result<Report> {
    use sinew::study::{part_file_name, run_study_with, table, RunConfig, Study};
    let study = match &a.motion.motion {
        None => Study::from_file(path)?,
        Some(m) => Study::from_file_with(path, |base| sinew::motion::with_motion(&base, m, a.motion.lowpass_hz))?,
    };
    let dir = a.out.unwrap_or_else(|| PathBuf::from("out").join(&study.definition.name));
    let cfg = RunConfig {
        jobs: a.jobs.unwrap_or(0),
        shard: a.shard,
        out_dir: Some(dir.clone()),
        resume: a.resume,
        plots: !a.no_plots,
    };
    let mine = study.jobs().iter().filter(|j| a.shard.is_none_or(|(k, n)| j.index % n == k)).count();
    let bar = StudyBar(JobsBar::new(!a.quiet, &format!("study {}", study.definition.name), mine));
    let report = run_study_with(&study, &cfg, &bar)?;
    bar.0.finish();
    let failed = report.failed_runs();
    let e = report.execution;
    let counts = format!(
        "{} runs reused from runs/, {} simulated in {:.1} s on {} thread(s)",
        e.reused, e.simulated, report.wall_time_s, e.threads
    );
    let mut out = String::new();
    match a.shard {
        Some((k, n)) => {
            writeln!(
                out,
                "shard {k}/{n} of study `{}`: {} of {} jobs ({} failed); {counts}; wrote {}",
                study.definition.name,
                report.runs.len(),
                report.study.total_jobs,
                failed,
                dir.join(part_file_name(k, n)).display()
            )?;
            writeln!(out, "merge all shards with: sinew study-merge {} --out DIR", dir.display())?;
        }
        None => {
            write!(out, "{}", table(&report))?;
            writeln!(
                out,
                "\n{} runs ({} failed): {counts}; wrote study.json, study.csv{} and runs/ to {}",
                report.runs.len(),
                failed,
                if a.no_plots { "" } else { ", figures" },
                dir.display()
            )?;
        }
    }
    Ok(Report::text(out))
}

fn study_merge_cmd(parts: &[PathBuf], out: Option<PathBuf>, no_plots: bool) -> Result<Report> {
    let report = sinew::study::merge_parts(parts)?;
    let dir = out.unwrap_or_else(|| parts[0].clone());
    let files = sinew::study::write_report(&dir, &report, !no_plots)?;
    let mut text = sinew::study::table(&report);
    writeln!(
        text,
        "\nmerged {} simulations ({} failed) from {} input(s); wrote {} files to {}",
        report.runs.len(),
        report.failed_runs(),
        parts.len(),
        files.len(),
        dir.display()
    )?;
    Ok(Report::text(text))
}

/// The error and its causes on one line, each cause once: a cause whose text the message
/// already contains (an OS error that a [`sinew::SinewError`] also displays) is not repeated.
fn error_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !line.contains(&c) {
            line.push_str(": ");
            line.push_str(&c);
        }
    }
    line
}

/// A problem file, or an OpenSim model converted in memory (`.osim`).
fn load_problem(path: &Path) -> Result<Problem> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("osim")) {
        let imp = sinew::osim::import_file(path, &sinew::osim::ImportOptions::default())?;
        return Ok(Problem::from_parsed(imp.problem, path)?);
    }
    Ok(Problem::from_file(path)?)
}

fn import_cmd(model: &Path, out: &Path, skip_unsupported: bool) -> Result<Report> {
    let t0 = std::time::Instant::now();
    let imp = sinew::osim::import_file(model, &sinew::osim::ImportOptions { skip_unsupported })?;
    // Validate before writing: nothing is written for a model sinew cannot load.
    Problem::from_parsed(imp.problem.clone(), out)?;
    let mut text = serde_json::to_string_pretty(&imp.problem)?;
    text.push('\n');
    sinew::output::write_atomic(out, text.as_bytes())?;
    let mut report = imp.summary.to_text();
    writeln!(report, "wrote {} in {:.1} ms", out.display(), t0.elapsed().as_secs_f64() * 1e3)?;
    Ok(Report::text(report))
}

/// Notes on a motion reference's ignored columns (stderr).
fn motion_notes(p: &Problem) -> Vec<String> {
    p.reference.motion().and_then(|m| m.note()).into_iter().collect()
}

fn static_opt_cmd(
    problem: &Path,
    motion: &Path,
    lowpass_hz: Option<f64>,
    out: Option<PathBuf>,
    no_plots: bool,
    reserves: Option<f64>,
    reserve_weight: Option<f64>,
) -> Result<Report> {
    use sinew::motion::static_opt::{static_opt_along, MotionStaticOptSettings, StaticOptSummary};
    let p = sinew::motion::with_motion(&load_problem(problem)?, motion, lowpass_hz)?;
    let Some(m) = p.reference.motion() else { bail!("{}: not a motion", motion.display()) };
    let settings = MotionStaticOptSettings::with_uniform_reserves(p.model.dof(), reserves, reserve_weight).or_else(
        |(field, reason)| {
            let flag = if field.contains("weight") { "--reserve-weight" } else { "--reserves" };
            bail!("{flag}: {reason} ({field})")
        },
    )?;
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-static-opt", p.name)));
    ensure_dir(&dir)?;
    let so = static_opt_along(&p, m, &settings);
    so.write_tables(&dir, &p.name)?;
    let summary = StaticOptSummary::of(&p, m, &so);
    write_json(&dir.join("summary.json"), &summary)?;
    if !no_plots {
        sinew::motion::static_opt::activation_figure(
            &dir.join(sinew::motion::static_opt::ACTIVATION_PNG),
            &format!("Static optimization activations, {}", p.name),
            &so,
        )?;
    }
    let mut s = String::new();
    writeln!(
        s,
        "{}: static optimization over {} frames of {}{}: {:.2} µs per frame (inverse dynamics + QP), {} failed, largest torque residual {:.2e} N·m",
        p.name,
        summary.frames,
        motion.display(),
        lowpass_hz.map_or(String::new(), |f| format!(" (low-pass {f} Hz)")),
        summary.mean_us_per_frame,
        summary.failed_frames,
        summary.max_torque_residual_nm
    )?;
    writeln!(s, "{:<18} {:>10}", "muscle", "peak a")?;
    for (name, a) in summary.muscles.iter().zip(&summary.peak_activation) {
        writeln!(s, "{name:<18} {a:>10.4}")?;
    }
    if let Some(peaks) = &summary.peak_reserve_torque {
        writeln!(s, "{:<18} {:>10}", "reserve", "peak |τ_r|")?;
        for (name, t) in so.coordinate_names.iter().zip(peaks) {
            writeln!(s, "{name:<18} {t:>10.4}")?;
        }
    }
    writeln!(
        s,
        "wrote static_optimization_activation.sto, static_optimization_force.sto, summary.json{} to {}",
        if no_plots { "" } else { " and a figure" },
        dir.display()
    )?;
    let mut warnings = motion_notes(&p);
    for f in summary.failures.iter().take(5) {
        warnings.push(format!("warning: frame {} (t = {:.4} s): {}", f.frame, f.time, f.reason));
    }
    if summary.failures.len() > 5 {
        warnings.push(format!(
            "warning: … and {} more failed frames (summary.json lists them all)",
            summary.failures.len() - 5
        ));
    }
    Ok(Report { stdout: s, warnings })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let quiet = cli.quiet;
    let r = match cli.command {
        Command::Validate { problem } => validate(&problem),
        Command::Inspect { problem, q, qd, deg, json, points } => {
            inspect(&problem, &q, qd.as_deref(), deg, json, &points)
        }
        Command::Simulate { problem, resolver, run } => simulate_cmd(&problem, resolver, &run, quiet),
        Command::Compare { problem, resolvers, reference_sto, run } => {
            compare_cmd(&problem, &resolvers, reference_sto.as_deref(), &run, quiet)
        }
        Command::Study { study, out, jobs, shard, resume, no_plots, motion } => {
            study_cmd(&study, StudyArgs { out, jobs, shard, resume, no_plots, quiet, motion })
        }
        Command::StudyMerge { parts, out, no_plots } => study_merge_cmd(&parts, out, no_plots),
        Command::Import { model, out, skip_unsupported } => import_cmd(&model, &out, skip_unsupported),
        Command::StaticOpt { problem, motion, lowpass_hz, out, no_plots, reserves, reserve_weight } => {
            static_opt_cmd(&problem, &motion, lowpass_hz, out, no_plots, reserves, reserve_weight)
        }
    };
    let report = match r {
        Ok(report) => report,
        Err(e) => {
            write_stderr_line(&format!("error: {}", error_line(&e)));
            return ExitCode::FAILURE;
        }
    };
    if quiet {
        return ExitCode::SUCCESS;
    }
    if let Err(e) = write_stdout(&report.stdout) {
        if e.0.kind() == std::io::ErrorKind::BrokenPipe {
            return ExitCode::from(EXIT_BROKEN_PIPE);
        }
        write_stderr_line(&format!("error: {e}"));
        return ExitCode::FAILURE;
    }
    for w in &report.warnings {
        write_stderr_line(w);
    }
    ExitCode::SUCCESS
}
