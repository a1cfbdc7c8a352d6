//! `sinew._sinew`: the compiled part of the Python package `sinew` (PyO3). Every function
//! runs the same library code as the CLI (`sinew simulate`, `compare`, `inspect`, `study`,
//! `static-opt`) and returns plain Python data: dicts, lists, floats and numpy arrays. The
//! summaries are the CLI's JSON objects, converted through their serde form, so they equal
//! the files the CLI writes.
//!
//! A problem (or study) is a path (`str` or `os.PathLike`) or a dict holding the JSON file as
//! Python data; a dict is named `<dict>` in error messages and its relative paths resolve
//! against the working directory. The GIL is released while a problem is loaded and run.
//! Bad input raises `ValueError` with the CLI's message (file, field, reason); a run that
//! cannot be carried out raises `RuntimeError`.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sinew::report::{summarise, RunSummary};
use sinew::run::compare::Comparison;
use sinew::run::inspect::Inspection;
use sinew::run::simulate::simulate_with;
use sinew::run::study::{RunConfig, Study};
use sinew::sim::{Observer, SimOptions, Simulation, StepRecord, Trace, TraceRecorder};
use sinew::{Problem, ProblemSource, ResolverKind, SinewError};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The name a dict problem (or study) carries in error messages.
const DICT_PATH: &str = "<dict>";

/// A library error as a Python exception: `Infeasible` (the run cannot be carried out) is a
/// `RuntimeError`, `OutOfMemory` (a run too long to keep in memory) a `MemoryError`; every other kind (unreadable file, bad JSON, invalid value) is bad input,
/// a `ValueError`. The message is the CLI's (file, field, reason).
fn py_err(e: SinewError) -> PyErr {
    match e {
        SinewError::Infeasible { .. } => PyRuntimeError::new_err(e.to_string()),
        SinewError::OutOfMemory { .. } => PyMemoryError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// Where a problem or study comes from.
enum Source {
    /// A JSON file.
    File(PathBuf),
    /// JSON text made from a Python dict.
    Dict(String),
}

impl Source {
    /// Read a `problem` argument: a dict (dumped to JSON; numpy arrays and scalars inside are
    /// converted with `.tolist()`) or a path.
    fn from_py(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Source> {
        let py = obj.py();
        if obj.is_instance_of::<PyDict>() {
            let kwargs = PyDict::new(py);
            kwargs.set_item("default", wrap_pyfunction!(json_default, py)?)?;
            let text: String = py.import("json")?.call_method("dumps", (obj,), Some(&kwargs))?.extract()?;
            return Ok(Source::Dict(text));
        }
        if let Ok(path) = obj.extract::<PathBuf>() {
            return Ok(Source::File(path));
        }
        let type_name = obj.get_type().name()?;
        Err(PyTypeError::new_err(format!(
            "{what}: expected a path (str or os.PathLike) or a dict of the JSON file, got {type_name}"
        )))
    }

    /// Read the problem's file form: a problem file, an OpenSim model (`.osim`, converted
    /// as `sinew import` does) or the dict's JSON.
    fn problem_source(&self) -> sinew::Result<ProblemSource> {
        match self {
            Source::File(path) => ProblemSource::read(path),
            Source::Dict(text) => Ok(ProblemSource {
                file: sinew::io::parse_json(text, Path::new(DICT_PATH))?,
                path: PathBuf::from(DICT_PATH),
            }),
        }
    }

    /// Load and validate the problem.
    fn problem(&self) -> sinew::Result<Problem> {
        self.problem_source()?.validate()
    }

    /// Load and validate the study.
    fn study(&self) -> sinew::Result<Study> {
        match self {
            Source::File(path) => Study::from_file(path),
            Source::Dict(text) => Study::from_json_str(text, Path::new(DICT_PATH)),
        }
    }
}

/// `json.dumps` fallback for a dict problem: numpy arrays and scalars become lists and
/// numbers.
#[pyfunction]
fn json_default<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    if obj.hasattr("tolist")? {
        return obj.call_method0("tolist");
    }
    let type_name = obj.get_type().name()?;
    Err(PyTypeError::new_err(format!("object of type {type_name} is not JSON serializable")))
}

/// A serde value (a summary, a report) as Python data, through its JSON text: exactly what
/// the CLI writes to its JSON files (non-finite numbers are `None` there as here).
fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// How often a run looks for a pending signal (Ctrl-C, a notebook's interrupt).
const SIGNAL_CHECK_EVERY: Duration = Duration::from_millis(100);

/// Records the trace in memory (as `sinew::sim::simulate` does) and, every
/// [`SIGNAL_CHECK_EVERY`], re-attaches to the interpreter to run its signal handlers: a
/// `KeyboardInterrupt` stops the run at the next record.
struct Interruptible {
    recorder: TraceRecorder,
    last_check: Instant,
    /// The exception a signal handler raised.
    interrupt: Option<PyErr>,
}

impl Observer for Interruptible {
    fn start(&mut self, info: &sinew::sim::RunInfo) {
        self.recorder.start(info);
    }
    fn record(&mut self, rec: &StepRecord) -> sinew::Result<()> {
        self.recorder.record(rec)?;
        if self.last_check.elapsed() >= SIGNAL_CHECK_EVERY {
            self.last_check = Instant::now();
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                self.interrupt = Some(e);
                return Err(SinewError::Infeasible { context: "sinew".into(), reason: "interrupted".into() });
            }
        }
        Ok(())
    }
}

/// Why a run without the GIL ended early.
enum RunError {
    /// The library refused or failed.
    Sinew(SinewError),
    /// A signal handler raised this (e.g. `KeyboardInterrupt`).
    Interrupted(PyErr),
}

impl From<SinewError> for RunError {
    fn from(e: SinewError) -> Self {
        RunError::Sinew(e)
    }
}

impl From<RunError> for PyErr {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Sinew(e) => py_err(e),
            RunError::Interrupted(e) => e,
        }
    }
}

/// One run with the full trace in memory, like `sinew::sim::simulate` (and so the CLI), but
/// stoppable by Ctrl-C: call without the GIL.
fn run_interruptible(p: &Problem, o: &SimOptions) -> Result<Simulation, RunError> {
    // The records, and the arrays `run_dict` copies them into (one f64 per value and column,
    // the status strings): both are in memory at once.
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let recorder = TraceRecorder::with_extra_bytes_per_record(8 * (7 + 4 * n + 4 * m) + 48);
    let mut obs = Interruptible { recorder, last_check: Instant::now(), interrupt: None };
    let result = simulate_with(p, o, &mut obs);
    // An interrupt the observer caught wins over however the run ended (a run may end its
    // own way at the record it stopped), and one still pending at the end is raised too.
    if let Some(e) = obs.interrupt.take() {
        return Err(RunError::Interrupted(e));
    }
    if let Err(e) = Python::attach(|py| py.check_signals()) {
        return Err(RunError::Interrupted(e));
    }
    match result {
        Ok(mut sim) => {
            obs.recorder.trace.stats = sim.stats.clone();
            sim.trace = obs.recorder.trace;
            Ok(sim)
        }
        Err(e) => Err(RunError::Sinew(e)),
    }
}

/// The run options: the problem file's, overridden by the arguments given.
fn options(
    p: &Problem,
    resolver: Option<ResolverKind>,
    seed: Option<u64>,
    t_end: Option<f64>,
    dt: Option<f64>,
) -> SimOptions {
    let mut o = p.sim_options();
    o.resolver = resolver.unwrap_or(o.resolver);
    o.seed = seed.unwrap_or(o.seed);
    o.t_end_s = t_end.unwrap_or(o.t_end_s);
    o.dt_s = dt.unwrap_or(o.dt_s);
    o
}

/// Parse a resolver name (`ValueError` naming the argument).
fn resolver_kind(arg: &str, name: &str) -> PyResult<ResolverKind> {
    name.parse::<ResolverKind>().map_err(|e| PyValueError::new_err(format!("{arg}: {e}")))
}

/// A seed: a non-negative integer below 2⁶⁴ (`ValueError` otherwise).
fn seed_arg(seed: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u64>> {
    match seed {
        None => Ok(None),
        Some(s) if s.is_none() => Ok(None),
        Some(s) => s
            .extract::<u64>()
            .map(Some)
            .map_err(|_| PyValueError::new_err(format!("seed: must be an integer in [0, 2^64), got {s}"))),
    }
}

/// The `motion` argument (a path, or `None`) and its `lowpass_hz` (`ValueError` naming the
/// argument otherwise).
fn motion_arg(motion: Option<&Bound<'_, PyAny>>, lowpass_hz: Option<f64>) -> PyResult<Option<PathBuf>> {
    let path = match motion {
        Some(m) if !m.is_none() => Some(m.extract::<PathBuf>().map_err(|_| {
            PyTypeError::new_err(format!(
                "motion: expected a path (str or os.PathLike), got {}",
                m.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
            ))
        })?),
        _ => None,
    };
    if path.is_none() && lowpass_hz.is_some() {
        return Err(PyValueError::new_err("lowpass_hz: applies to a motion; pass motion= too"));
    }
    Ok(path)
}

/// The problem of `source`, with the motion (if any) as its reference (`sinew simulate
/// --motion FILE [--lowpass-hz F]`).
fn problem_with_motion(source: &Source, motion: Option<&Path>, lowpass_hz: Option<f64>) -> sinew::Result<Problem> {
    let src = source.problem_source()?;
    match motion {
        Some(m) => src.with_motion(m, lowpass_hz).validate(),
        None => src.validate(),
    }
}

/// Rows of equal width as a 2-D array, shape `(rows.len(), width)`.
fn rows_array<'py>(py: Python<'py>, rows: &[Vec<f64>], width: usize) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([rows.len(), width])?.into_any())
}

/// One column of the trace: a float per record, shape `(N,)`.
fn column<'py>(py: Python<'py>, steps: &[StepRecord], f: impl Fn(&StepRecord) -> f64) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, steps.iter().map(f).collect())
}

/// A vector per record, shape `(N, width)`.
fn matrix<'py>(
    py: Python<'py>,
    steps: &[StepRecord],
    width: usize,
    f: impl Fn(&StepRecord) -> &sinew::math::DVec,
) -> PyResult<Bound<'py, PyAny>> {
    let mut flat = Vec::with_capacity(steps.len() * width);
    for r in steps {
        flat.extend(f(r).iter().copied());
    }
    Ok(PyArray1::from_vec(py, flat).reshape([steps.len(), width])?.into_any())
}

/// The dict of one run: the trace as numpy arrays (one row per record), the name lists and
/// the summary (summary.json as Python data).
fn run_dict<'py>(py: Python<'py>, trace: &Trace, summary: &RunSummary) -> PyResult<Bound<'py, PyDict>> {
    let steps = &trace.steps;
    let (n, m) = (trace.joint_names.len(), trace.muscle_names.len());
    let d = PyDict::new(py);
    d.set_item("t", column(py, steps, |r| r.t))?;
    d.set_item("q", matrix(py, steps, n, |r| &r.q)?)?;
    d.set_item("qd", matrix(py, steps, n, |r| &r.qd)?)?;
    d.set_item("q_ref", matrix(py, steps, n, |r| &r.q_ref)?)?;
    d.set_item("tendon_length", matrix(py, steps, m, |r| &r.s)?)?;
    d.set_item("force", matrix(py, steps, m, |r| &r.phi)?)?;
    d.set_item("activation", matrix(py, steps, m, |r| &r.activation)?)?;
    d.set_item("u", matrix(py, steps, m, |r| &r.u)?)?;
    d.set_item("V", column(py, steps, |r| r.v))?;
    d.set_item("Vdot_design", column(py, steps, |r| r.v_rate_design))?;
    d.set_item("Vdot_actual", column(py, steps, |r| r.v_rate_actual))?;
    d.set_item("zeta_rate_error", column(py, steps, |r| r.zeta_rate_error))?;
    d.set_item("residual", column(py, steps, |r| r.residual))?;
    d.set_item("solve_us", column(py, steps, |r| r.solve_us))?;
    let status: Vec<&str> = steps
        .iter()
        .map(|r| match r.status {
            sinew::resolver::ResolveStatus::Solved => "solved",
            sinew::resolver::ResolveStatus::Saturated => "saturated",
            sinew::resolver::ResolveStatus::Failed(_) => "failed",
        })
        .collect();
    d.set_item("status", py.import("numpy")?.call_method1("array", (PyList::new(py, status)?,))?)?;
    d.set_item("coordinates", PyList::new(py, &trace.joint_names)?)?;
    d.set_item("muscles", PyList::new(py, &trace.muscle_names)?)?;
    d.set_item("summary", to_py(py, summary)?)?;
    Ok(d)
}

/// Run one closed-loop simulation (`sinew simulate`) and return its trace and summary.
///
/// `problem` is a path to a problem file or a dict of its JSON. `resolver` (`"pinv"`, `"qp"`,
/// `"effort"`: `sinew.RESOLVERS`), `seed` (of the random initial posture), `t_end` and `dt`
/// (s) override the problem file's settings; `None` keeps them (the file's defaults are pinv,
/// seed 0, 5 s, 1 ms). `motion` (an OpenSim `.mot`/`.sto`, or CSV with a header; columns
/// matched by coordinate name) replaces the problem's reference, low-passed at `lowpass_hz`
/// (zero-phase Butterworth) when given; the run then lasts the motion unless `t_end` says
/// otherwise (`sinew simulate --motion FILE --lowpass-hz F`).
///
/// Returns a dict: `t` (N,), `q`, `qd`, `q_ref` (N, n) in rad and rad/s; `tendon_length`,
/// `force`, `activation`, `u` (N, m) in m, N, 1 and m/s; `V`, `Vdot_design`, `Vdot_actual`,
/// `zeta_rate_error`, `residual`, `solve_us` (N,); `status` (N,) of str; `coordinates` and
/// `muscles` (name lists, the column order); `summary` (the CLI's summary.json). N is the
/// number of records: one per step plus the final state. The GIL is released during the run,
/// and Ctrl-C (a notebook's interrupt) stops it with `KeyboardInterrupt`.
///
/// Raises `ValueError` for bad input (the message names file and field), `RuntimeError`
/// when the run cannot be carried out and `MemoryError`, before it starts, when its records
/// would not fit in the memory available.
#[pyfunction]
#[pyo3(signature = (problem, resolver=None, seed=None, t_end=None, dt=None, motion=None, lowpass_hz=None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    resolver: Option<&str>,
    seed: Option<&Bound<'py, PyAny>>,
    t_end: Option<f64>,
    dt: Option<f64>,
    motion: Option<&Bound<'py, PyAny>>,
    lowpass_hz: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(problem, "problem")?;
    let resolver = resolver.map(|r| resolver_kind("resolver", r)).transpose()?;
    let seed = seed_arg(seed)?;
    let motion = motion_arg(motion, lowpass_hz)?;
    let (run, summary) = py.detach(|| {
        let clock = Instant::now();
        let p = problem_with_motion(&source, motion.as_deref(), lowpass_hz)?;
        let o = options(&p, resolver, seed, t_end, dt);
        let run = run_interruptible(&p, &o)?;
        let mut summary = summarise(&p, &run);
        // As the CLI's summary.json (no files written here).
        let total = clock.elapsed().as_secs_f64();
        summary.wall_split_s = Some(sinew::report::WallSplit {
            setup: total - run.wall_time_s,
            compute: run.wall_time_s - run.recording_wall_time_s,
            recording: run.recording_wall_time_s,
            total,
            ..Default::default()
        });
        Ok::<_, RunError>((run, summary))
    })?;
    run_dict(py, &run.trace, &summary)
}

/// Run each resolver on the same problem and seed (`sinew compare`).
///
/// `resolvers` default to `["pinv", "qp"]`, as on the command line.
/// Returns a dict: `problem`, `runs` and `activation_rows` (the CLI's compare.json: one
/// summary per resolver, in the order given; on a motion, the static-optimization row and the
/// `reference_sto` table with their RMS differences per muscle), `table` (the tables the CLI
/// prints) and `results` (one dict per resolver, as `simulate` returns, with the arrays).
/// `seed`, `t_end` and `dt` override the problem file's settings; `motion` and `lowpass_hz`
/// are as in `simulate` (`sinew compare --motion FILE --lowpass-hz F --reference-sto STO`).
#[pyfunction]
#[pyo3(signature = (problem, resolvers=None, seed=None, t_end=None, dt=None, motion=None, lowpass_hz=None, reference_sto=None))]
#[allow(clippy::too_many_arguments)]
fn compare<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    resolvers: Option<Vec<String>>,
    seed: Option<&Bound<'py, PyAny>>,
    t_end: Option<f64>,
    dt: Option<f64>,
    motion: Option<&Bound<'py, PyAny>>,
    lowpass_hz: Option<f64>,
    reference_sto: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(problem, "problem")?;
    let kinds: Vec<ResolverKind> = match resolvers {
        None => vec![ResolverKind::Pinv, ResolverKind::Qp],
        Some(names) => names.iter().map(|r| resolver_kind("resolvers", r)).collect::<PyResult<_>>()?,
    };
    if kinds.is_empty() {
        return Err(PyValueError::new_err("resolvers: name at least one resolver"));
    }
    let seed = seed_arg(seed)?;
    let motion = motion_arg(motion, lowpass_hz)?;
    // As `sinew::run::compare::compare`, one interruptible run per resolver.
    let (comparison, sims) = py.detach(|| {
        let p = problem_with_motion(&source, motion.as_deref(), lowpass_hz)?;
        let mut runs = Vec::new();
        let mut sims = Vec::new();
        for &kind in &kinds {
            let sim = run_interruptible(&p, &options(&p, Some(kind), seed, t_end, dt))?;
            runs.push(summarise(&p, &sim));
            sims.push(sim);
        }
        // On a motion, the static-optimization row and the `reference_sto` table.
        let tables = sinew::run::compare::motion_activation_tables(&p, reference_sto.as_deref())?;
        let mut cr = sinew::run::compare::ComparisonRuns {
            comparison: Comparison { problem: p.name.clone(), runs, activation_rows: Vec::new() },
            sims,
            tables: Vec::new(),
        };
        sinew::run::compare::add_activation_rows(&mut cr, &tables);
        Ok::<_, RunError>((cr.comparison, cr.sims))
    })?;
    let d = PyDict::new(py);
    d.set_item("problem", &comparison.problem)?;
    d.set_item("runs", to_py(py, &comparison.runs)?)?;
    d.set_item("activation_rows", to_py(py, &comparison.activation_rows)?)?;
    d.set_item(
        "table",
        sinew::output::compare::table(&comparison) + &sinew::output::compare::activation_rows_table(&comparison),
    )?;
    let results = PyList::empty(py);
    for (sim, summary) in sims.iter().zip(&comparison.runs) {
        results.append(run_dict(py, &sim.trace, summary)?)?;
    }
    d.set_item("results", results)?;
    Ok(d)
}

/// A state vector argument: one finite value per coordinate (`ValueError` naming it).
fn state_arg(name: &str, v: &[f64], n: usize, deg: bool) -> PyResult<Vec<f64>> {
    if v.len() != n {
        return Err(PyValueError::new_err(format!("{name}: got {} values, the model has {n} joints", v.len())));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}: value {} ({}) is not a finite number", i + 1, v[i])));
    }
    Ok(v.iter().map(|x| if deg { x.to_radians() } else { *x }).collect())
}

/// Model quantities at one state (`sinew inspect --json`).
///
/// `q` (rad) and `qd` (rad/s, default zeros) have one value per coordinate; with `deg=True`
/// they are read in degrees and deg/s. Returns the CLI's JSON object as Python data, its
/// vectors and matrix as numpy arrays: `q`, `qd` (n,), `coordinates` (names), `mass_matrix`
/// (n, n), `coriolis` = C(q, q̇) q̇ and `gravity` = g(q) (n,), `total_mass`,
/// `kinetic_energy`, `potential_energy`, `muscles` (per muscle: `name`, `length`,
/// `length_rate`, `moment_arms` = −∂L/∂q, `moment_arm_rates`, as in the CLI's JSON), plus
/// `moment_arms` (m, n) and `muscle_lengths` (m,) as arrays.
#[pyfunction]
#[pyo3(signature = (problem, q, qd=None, deg=false))]
fn inspect<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    q: Vec<f64>,
    qd: Option<Vec<f64>>,
    deg: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(problem, "problem")?;
    let p = py.detach(|| source.problem()).map_err(py_err)?;
    let n = p.model.dof();
    let q = state_arg("q", &q, n, deg)?;
    let qd = match qd {
        Some(v) => state_arg("qd", &v, n, deg)?,
        None => vec![0.0; n],
    };
    let inspection = Inspection::at(&p, &q, &qd);
    let d = to_py(py, &inspection)?.cast_into::<PyDict>()?;
    let np = py.import("numpy")?;
    for key in ["q", "qd", "mass_matrix", "coriolis", "gravity"] {
        let value = d.get_item(key)?.expect("an inspection field");
        d.set_item(key, np.call_method1("asarray", (value, "float64"))?)?;
    }
    let (m, n) = (inspection.muscles.len(), q.len());
    let arms: Vec<f64> = inspection.muscles.iter().flat_map(|mu| mu.moment_arms.iter().copied()).collect();
    d.set_item("moment_arms", PyArray1::from_vec(py, arms).reshape([m, n])?)?;
    d.set_item("muscle_lengths", PyArray1::from_vec(py, inspection.muscles.iter().map(|mu| mu.length).collect()))?;
    Ok(d)
}

/// Static optimization along a motion (`sinew static-opt`), in memory (nothing is written).
///
/// As OpenSim's StaticOptimization: at every frame of `motion` (low-passed at `lowpass_hz`
/// when given), inverse dynamics of the motion, then minimise Σ a² subject to Σᵢ rᵢⱼ Fᵢ = τⱼ
/// and a_min ≤ a ≤ 1. `reserves` (N·m, or N for a translation) adds a reserve actuator of that
/// optimal force on every coordinate, its control squared weighted by `reserve_weight`
/// (default 1).
///
/// Returns a dict: `t` (F,) in s (the motion's frames); `activation`, `force` (F, m) in 1 and
/// N; `torque` (F, n) the inverse-dynamics torque in N·m (or N); `torque_residual` (F,)
/// `max_j |Σᵢ rᵢⱼ Fᵢ + τ_r,j − τⱼ|` in N·m; `reserve_torque` (F, n) with reserves, else
/// `None`; `coordinates`, `muscles` (the column orders); `summary` (the CLI's summary.json).
/// Frames that fail are listed in `summary["failures"]` with their reason.
#[pyfunction]
#[pyo3(signature = (problem, motion, lowpass_hz=None, reserves=None, reserve_weight=None))]
fn static_opt<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    motion: &Bound<'py, PyAny>,
    lowpass_hz: Option<f64>,
    reserves: Option<f64>,
    reserve_weight: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use sinew::report::static_opt::StaticOptSummary;
    use sinew::static_opt::along::MotionStaticOptSettings;
    let source = Source::from_py(problem, "problem")?;
    let Some(motion) = motion_arg(Some(motion), lowpass_hz)? else {
        return Err(PyValueError::new_err("motion: static optimization needs a motion (a .mot/.sto path)"));
    };
    if reserves.is_none() && reserve_weight.is_some() {
        return Err(PyValueError::new_err("reserve_weight: applies to reserves; pass reserves= too"));
    }
    let (so, summary) = py.detach(|| {
        let p = problem_with_motion(&source, Some(&motion), lowpass_hz).map_err(py_err)?;
        let m = p.reference.motion().ok_or_else(|| PyValueError::new_err("motion: not a motion reference"))?;
        let settings = MotionStaticOptSettings::with_uniform_reserves(p.model.dof(), reserves, reserve_weight)
            .map_err(|sinew::error::FieldError { field, reason }| {
                let arg = if field.contains("weight") { "reserve_weight" } else { "reserves" };
                PyValueError::new_err(format!("{arg}: {reason} ({field})"))
            })?;
        let so = sinew::static_optimization(&p, &settings).map_err(py_err)?;
        let summary = StaticOptSummary::of(&p, m, &so);
        Ok::<_, PyErr>((so, summary))
    })?;
    let (n, m) = (so.coordinate_names.len(), so.muscle_names.len());
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, so.time.clone()))?;
    d.set_item("activation", rows_array(py, &so.activation, m)?)?;
    d.set_item("force", rows_array(py, &so.force, m)?)?;
    d.set_item("torque", rows_array(py, &so.torque, n)?)?;
    d.set_item("torque_residual", PyArray1::from_vec(py, so.torque_residual.clone()))?;
    if so.reserve_torque.is_empty() {
        d.set_item("reserve_torque", py.None())?;
    } else {
        d.set_item("reserve_torque", rows_array(py, &so.reserve_torque, n)?)?;
    }
    d.set_item("coordinates", PyList::new(py, &so.coordinate_names)?)?;
    d.set_item("muscles", PyList::new(py, &so.muscle_names)?)?;
    d.set_item("summary", to_py(py, &summary)?)?;
    Ok(d)
}

/// Run a what-if weighting study (`sinew study`), in memory (nothing is written).
///
/// `study` is a path to a study file or a dict of its JSON (a dict's `base` problem path is
/// relative to the working directory). `jobs`: worker threads (default: all cores). Returns a
/// dict: `report` (the CLI's study.json), `table` (the text table the CLI prints) and `rows`
/// (study.csv as a list of dicts, one per variant × seed × muscle: ready for
/// `pandas.DataFrame`).
#[pyfunction]
#[pyo3(signature = (study, jobs=None))]
fn run_study<'py>(py: Python<'py>, study: &Bound<'py, PyAny>, jobs: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(study, "study")?;
    let report = py
        .detach(|| {
            let study = source.study()?;
            // In memory: no files, no figures (the other fields keep their defaults).
            let cfg = RunConfig { jobs: jobs.unwrap_or(0), out_dir: None, ..RunConfig::default() };
            sinew::run::study::run_study(&study, &cfg)
        })
        .map_err(py_err)?;
    let d = PyDict::new(py);
    d.set_item("report", to_py(py, &report)?)?;
    d.set_item("table", sinew::output::study::table(&report))?;
    d.set_item("rows", to_py(py, &sinew::output::study::csv_rows(&report))?)?;
    Ok(d)
}

/// The compiled module `sinew._sinew` (re-exported by the package `sinew`).
#[pymodule]
fn _sinew(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RESOLVERS", ResolverKind::ALL.iter().map(|k| k.name()).collect::<Vec<_>>())?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(inspect, m)?)?;
    m.add_function(wrap_pyfunction!(run_study, m)?)?;
    m.add_function(wrap_pyfunction!(static_opt, m)?)?;
    Ok(())
}
