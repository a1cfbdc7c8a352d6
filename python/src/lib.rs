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
use sinew::io::study::JobFile;
use sinew::report::{summarise, RunSummary};
use sinew::run::compare::Comparison;
use sinew::run::inspect::Inspection;
use sinew::run::simulate::simulate_with;
use sinew::run::study::{
    canonical_record, run_study_job_until, RunConfig, RunRecord, Study, StudyJob, StudyObserver, StudyReport,
};
use sinew::sim::{Observer, SimOptions, Simulation, StepRecord, Trace, TraceRecorder};
use sinew::{Problem, ProblemSource, ResolverKind, SinewError};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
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

/// How often a long call looks for a pending signal (Ctrl-C, a notebook's interrupt).
const SIGNAL_CHECK_EVERY: Duration = Duration::from_millis(100);

/// Run `work` without the GIL on a helper thread while the calling thread runs the
/// interpreter's signal handlers every [`SIGNAL_CHECK_EVERY`]. An exception a handler raises
/// (`KeyboardInterrupt`) sets the flag `work` watches (at every record, frame or job, so it
/// returns promptly) and is raised in place of `work`'s result; so is one still pending when
/// `work` ends. Signal handlers run only on the main thread: elsewhere (a worker thread of an
/// executor) nothing interrupts.
fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> T + Send) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let (result, interrupt) = py.detach(|| {
        std::thread::scope(|s| {
            let (done, finished) = std::sync::mpsc::channel::<()>();
            let stop = &stop;
            let worker = s.spawn(move || {
                let r = work(stop);
                let _ = done.send(());
                r
            });
            let mut interrupt: Option<PyErr> = None;
            let check = |interrupt: &mut Option<PyErr>| {
                if interrupt.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        *interrupt = Some(e);
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            };
            while let Err(RecvTimeoutError::Timeout) = finished.recv_timeout(SIGNAL_CHECK_EVERY) {
                check(&mut interrupt);
            }
            check(&mut interrupt);
            (worker.join(), interrupt)
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    result.map_err(|p| {
        let why = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()));
        PyRuntimeError::new_err(format!("sinew panicked: {}", why.unwrap_or_else(|| "unknown panic".into())))
    })
}

/// Records the trace in memory (as `sinew::sim::simulate` does), stopping the run at the next
/// record once `stop` is set.
struct Stoppable<'a> {
    recorder: TraceRecorder,
    stop: &'a AtomicBool,
}

impl Observer for Stoppable<'_> {
    fn start(&mut self, info: &sinew::sim::RunInfo) {
        self.recorder.start(info);
    }
    fn record(&mut self, rec: &StepRecord) -> sinew::Result<()> {
        if self.stop.load(Ordering::Relaxed) {
            return Err(SinewError::Infeasible { context: "sinew".into(), reason: "interrupted".into() });
        }
        self.recorder.record(rec)
    }
}

/// Why a run without the GIL ended early.
enum RunError {
    /// The library refused or failed.
    Sinew(SinewError),
    /// Stopped by [`interruptible`]'s flag (whose exception is raised instead).
    Stopped,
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
            RunError::Stopped => PyRuntimeError::new_err("interrupted"),
        }
    }
}

/// One run with the full trace in memory, like `sinew::sim::simulate` (and so the CLI),
/// stopped at the next record once `stop` is set: call inside [`interruptible`].
fn run_stoppable(p: &Problem, o: &SimOptions, stop: &AtomicBool) -> Result<Simulation, RunError> {
    // The records, and the arrays `run_dict` copies them into (one f64 per value and column,
    // the status strings): both are in memory at once.
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let recorder = TraceRecorder::with_extra_bytes_per_record(8 * (7 + 4 * n + 4 * m) + 48);
    let mut obs = Stoppable { recorder, stop };
    let result = simulate_with(p, o, &mut obs);
    if stop.load(Ordering::Relaxed) {
        return Err(RunError::Stopped);
    }
    let mut sim = result?;
    obs.recorder.trace.stats = sim.stats.clone();
    sim.trace = obs.recorder.trace;
    Ok(sim)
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
    // Along a motion `t_end` is the window's end (OpenSim's final time), already the run's length.
    if p.reference.motion().is_none() {
        o.t_end_s = t_end.unwrap_or(o.t_end_s);
    }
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

/// An optional path argument `name` (`None` or Python's `None`: absent); anything else that is
/// not a `str` or `os.PathLike` is a `TypeError` naming the argument.
fn optional_path(arg: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<PathBuf>> {
    match arg {
        Some(x) if !x.is_none() => Ok(Some(x.extract::<PathBuf>().map_err(|_| {
            PyTypeError::new_err(format!(
                "{name}: expected a path (str or os.PathLike), got {}",
                x.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
            ))
        })?)),
        _ => Ok(None),
    }
}

/// The `motion` argument (a path, or `None`) and its `lowpass_hz` (`ValueError` naming the
/// argument otherwise).
fn motion_arg(motion: Option<&Bound<'_, PyAny>>, lowpass_hz: Option<f64>) -> PyResult<Option<PathBuf>> {
    let path = optional_path(motion, "motion")?;
    if path.is_none() && lowpass_hz.is_some() {
        return Err(PyValueError::new_err("lowpass_hz: applies to a motion; pass motion= too"));
    }
    Ok(path)
}

/// The `motion` argument of a command that needs one (`what`: the command, for the error).
fn required_motion(motion: &Bound<'_, PyAny>, lowpass_hz: Option<f64>, what: &str) -> PyResult<PathBuf> {
    motion_arg(Some(motion), lowpass_hz)?
        .ok_or_else(|| PyValueError::new_err(format!("motion: {what} needs a motion (a .mot/.sto path)")))
}

/// The `external_loads` argument (an OpenSim ExternalLoads path, or `None`) and its
/// `loads_lowpass_hz`.
#[derive(Clone, Debug, Default)]
struct LoadsArg {
    xml: Option<PathBuf>,
    lowpass_hz: Option<f64>,
}

impl LoadsArg {
    fn from_py(external_loads: Option<&Bound<'_, PyAny>>, lowpass_hz: Option<f64>) -> PyResult<LoadsArg> {
        Ok(LoadsArg { xml: optional_path(external_loads, "external_loads")?, lowpass_hz })
    }
}

/// The problem of `source`, with the motion (if any) as its reference and the ExternalLoads
/// (if any) among its loads (`sinew simulate --motion FILE [--lowpass-hz F] [--external-loads
/// X.xml] [--loads-lowpass-hz F]`); along a motion, the window `(t_start, t_end)`.
fn problem_with_motion(
    source: &Source,
    motion: Option<&Path>,
    lowpass_hz: Option<f64>,
    loads: &LoadsArg,
    window: (Option<f64>, Option<f64>),
) -> sinew::Result<Problem> {
    source_with_motion(source, motion, lowpass_hz, loads, window)?.validate()
}

/// The OpenSim actuator files of `actuators=` (`--actuators`), appended to the problem's own,
/// and the `reserves=` shorthand (bad values name their argument).
fn actuator_patch(
    actuators: Option<Vec<PathBuf>>,
    reserves: Option<f64>,
    reserve_weight: Option<f64>,
) -> PyResult<sinew::io::problem::ActuatorPatch> {
    use sinew::io::problem::{ActuatorPatch, PatchError};
    ActuatorPatch::read(&actuators.unwrap_or_default(), false, reserves, reserve_weight).map_err(|e| match e {
        PatchError::File(e) => py_err(e),
        PatchError::Reserves(sinew::error::FieldError { field, reason }) => {
            let arg = if field.contains("weight") { "reserve_weight" } else { "reserves" };
            PyValueError::new_err(format!("{arg}: {reason} ({field})"))
        }
    })
}

/// [`problem_with_motion`] before its validation (for more patches, e.g. actuators).
fn source_with_motion(
    source: &Source,
    motion: Option<&Path>,
    lowpass_hz: Option<f64>,
    loads: &LoadsArg,
    window: (Option<f64>, Option<f64>),
) -> sinew::Result<ProblemSource> {
    let mut src = source.problem_source()?;
    if let Some(m) = motion {
        src = src.with_motion(m, lowpass_hz);
    }
    if loads.xml.is_some() || loads.lowpass_hz.is_some() {
        src = src.with_external_loads(loads.xml.as_deref(), loads.lowpass_hz);
    }
    if let (Some(file), true) =
        (sinew::io::problem::with_window(&src.file, window.0, window.1), window.0.is_some() || window.1.is_some())
    {
        src = ProblemSource { file, path: src.path };
    }
    Ok(src)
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
/// otherwise (`sinew simulate --motion FILE --lowpass-hz F`); `t_start` and `t_end` are then
/// OpenSim's initial and final time in the motion's clock (`--t-start`, `--t-end`). As the CLI,
/// a closed loop along a motion is prepared for it where nothing is chosen (the filters of the
/// motion and its loads; for an `.osim`, tracking gains and tolerances), listed in the
/// summary's `closed_loop`. `actuators` (a list of OpenSim actuator files, `--actuators`)
/// appends residual and reserve actuators to the problem's.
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
#[pyo3(signature = (problem, resolver=None, seed=None, t_end=None, dt=None, motion=None, lowpass_hz=None, external_loads=None, loads_lowpass_hz=None, actuators=None, metabolics=None, t_start=None))]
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
    external_loads: Option<&Bound<'py, PyAny>>,
    loads_lowpass_hz: Option<f64>,
    actuators: Option<Vec<PathBuf>>,
    metabolics: Option<&str>,
    t_start: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(problem, "problem")?;
    let request = sinew::report::metabolics::MetabolicsRequest::parse(metabolics, "metabolics")
        .map_err(|e| PyValueError::new_err(format!("{}: {}", e.field, e.reason)))?;
    let resolver = resolver.map(|r| resolver_kind("resolver", r)).transpose()?;
    let seed = seed_arg(seed)?;
    let motion = motion_arg(motion, lowpass_hz)?;
    let loads = LoadsArg::from_py(external_loads, loads_lowpass_hz)?;
    let patch = actuator_patch(actuators, None, None)?;
    let (run, summary) = interruptible(py, |stop| {
        let clock = Instant::now();
        // Prepared for a closed loop along its motion as `sinew simulate` does.
        let (source, closed_loop) =
            source_with_motion(&source, motion.as_deref(), lowpass_hz, &loads, (t_start, t_end))
                .and_then(|s| s.with_actuators(&patch))?
                .for_closed_loop();
        let p = source.validate()?;
        let o = options(&p, resolver, seed, t_end, dt);
        let run = run_stoppable(&p, &o, stop)?;
        let mut summary = summarise(&p, &run);
        summary.closed_loop = closed_loop.reported();
        // The run's metabolic cost, as `sinew simulate` computes it record by record.
        let (energy, _) = request.run(&p.model).map_err(|e| {
            RunError::Sinew(SinewError::Invalid { path: p.path.clone(), field: e.field, reason: e.reason })
        })?;
        summary.metabolics = energy.map(|mut e| {
            for r in &run.trace.steps {
                e.push(r.t, r.q.as_slice(), r.s.as_slice(), r.u.as_slice(), r.activation.as_slice());
            }
            e.finish();
            e.summary()
        });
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
    })??;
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
/// are as in `simulate` (`sinew compare --motion FILE --lowpass-hz F --reference-sto STO`),
/// the closed loop prepared along the motion as there (each summary's `closed_loop`).
#[pyfunction]
#[pyo3(signature = (problem, resolvers=None, seed=None, t_end=None, dt=None, motion=None, lowpass_hz=None, reference_sto=None, external_loads=None, loads_lowpass_hz=None, actuators=None))]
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
    external_loads: Option<&Bound<'py, PyAny>>,
    loads_lowpass_hz: Option<f64>,
    actuators: Option<Vec<PathBuf>>,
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
    let loads = LoadsArg::from_py(external_loads, loads_lowpass_hz)?;
    let patch = actuator_patch(actuators, None, None)?;
    // As `sinew::run::compare::compare`, one interruptible run per resolver.
    let (comparison, sims) = interruptible(py, |stop| {
        // Prepared for a closed loop along its motion as `sinew compare` does.
        let (source, closed_loop) = source_with_motion(&source, motion.as_deref(), lowpass_hz, &loads, (None, t_end))
            .and_then(|s| s.with_actuators(&patch))?
            .for_closed_loop();
        let p = source.validate()?;
        let mut runs = Vec::new();
        let mut sims = Vec::new();
        for &kind in &kinds {
            let sim = run_stoppable(&p, &options(&p, Some(kind), seed, t_end, dt), stop)?;
            let mut summary = summarise(&p, &sim);
            summary.closed_loop = closed_loop.reported();
            runs.push(summary);
            sims.push(sim);
        }
        // On a motion, the static-optimization row and the `reference_sto` table.
        let halt = || stop.load(Ordering::Relaxed);
        let tables = sinew::run::compare::motion_activation_tables_until(&p, reference_sto.as_deref(), &halt)?
            .ok_or(RunError::Stopped)?;
        let mut cr = sinew::run::compare::ComparisonRuns {
            comparison: Comparison { problem: p.name.clone(), runs, activation_rows: Vec::new() },
            sims,
            tables: Vec::new(),
        };
        sinew::run::compare::add_activation_rows(&mut cr, &tables);
        Ok::<_, RunError>((cr.comparison, cr.sims))
    })??;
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
fn state_arg(name: &str, v: &[f64], types: &[sinew::model::MotionType], deg: bool) -> PyResult<Vec<f64>> {
    let n = types.len();
    if v.len() != n {
        return Err(PyValueError::new_err(format!("{name}: got {} values, the model has {n} joints", v.len())));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}: value {} ({}) is not a finite number", i + 1, v[i])));
    }
    Ok(v.iter().zip(types).map(|(x, t)| if deg { t.from_display(*x) } else { *x }).collect())
}

/// Model quantities at one state (`sinew inspect --json`).
///
/// `q` (rad) and `qd` (rad/s, default zeros) have one value per coordinate; with `deg=True`
/// they are read in degrees and deg/s (translational coordinates stay in m and m/s). Returns the CLI's JSON object as Python data, its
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
    let types = p.model.tree.motion_types();
    let q = state_arg("q", &q, types, deg)?;
    let qd = match qd {
        Some(v) => state_arg("qd", &v, types, deg)?,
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
/// when given), inverse dynamics of the motion, then minimise Σ a² + Σ x² over the muscles'
/// activations a and the actuators' controls x subject to Σᵢ rᵢⱼ Fᵢ + (D f)ⱼ = τⱼ, a_min ≤ a ≤ 1
/// and the control bounds. The actuators are the problem's (an `.osim`'s ForceSet, a problem
/// file's `actuators`), then those of the OpenSim actuator files in `actuators` (a list of
/// paths, `--actuators`), then with `reserves` (N·m, or N for a translation) a reserve
/// actuator `<coordinate>_reserve` of that optimal force on every coordinate, its control
/// squared weighted by `reserve_weight` (default 1).
///
/// Returns a dict: `t` (F,) in s (the motion's frames); `activation`, `force` (F, m) in 1 and
/// N; `torque` (F, n) the inverse-dynamics torque in N·m (or N); `torque_residual` (F,)
/// `max_j |Σᵢ rᵢⱼ Fᵢ + (D f)ⱼ − τⱼ|` in N·m; with actuators `reserve_torque` (F, n) their
/// generalized force D f per coordinate, `actuator_control` and `actuator_force` (F, k) their
/// controls and actuations x·F_opt, else `None` for each; `coordinates`, `muscles`,
/// `actuators` (the column orders); `summary` (the CLI's summary.json). Frames that fail are
/// listed in `summary["failures"]` with their reason.
/// `metabolics` (`"umberger2010"`, the default, `"bhargava2004"` or `"none"`): the metabolic
/// rates of every frame (excitation = activation, rigid tendon) as `metabolics` (F, m + 1) in
/// W (each muscle, then the total with basal) and `summary["metabolics"]`; `None` when
/// `"none"`, or when the default's parameters are missing (with a `UserWarning`).
/// `step_interval` (every N-th frame and the last), `activation_exponent` (the cost Σ|x|^p)
/// and `use_muscle_physiology` are OpenSim's options (`--step-interval`,
/// `--activation-exponent`, `--no-muscle-physiology`). `joint_reactions` (`"all"` or a comma
/// list of `JOINT[:child|parent[:ground|child|parent|BODY]]`, `--joint-reactions`) adds the
/// joint reactions of the frames' forces as `joint_reactions` (F, 9 r: N, N·m, m per reaction)
/// with their column names in `joint_reaction_labels` and `summary["joint_reactions"]`; both
/// `None` without it.
#[pyfunction]
#[pyo3(signature = (problem, motion, lowpass_hz=None, reserves=None, reserve_weight=None, external_loads=None, loads_lowpass_hz=None, t_start=None, t_end=None, actuators=None, metabolics=None, step_interval=1, activation_exponent=2.0, use_muscle_physiology=true, joint_reactions=None))]
#[allow(clippy::too_many_arguments)]
fn static_opt<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    motion: &Bound<'py, PyAny>,
    lowpass_hz: Option<f64>,
    reserves: Option<f64>,
    reserve_weight: Option<f64>,
    external_loads: Option<&Bound<'py, PyAny>>,
    loads_lowpass_hz: Option<f64>,
    t_start: Option<f64>,
    t_end: Option<f64>,
    actuators: Option<Vec<PathBuf>>,
    metabolics: Option<&str>,
    step_interval: usize,
    activation_exponent: f64,
    use_muscle_physiology: bool,
    joint_reactions: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    use sinew::report::static_opt::StaticOptSummary;
    let settings = sinew::static_opt::along::MotionStaticOptSettings {
        step_interval,
        options: sinew::static_opt::FrameOptions { activation_exponent, use_muscle_physiology },
        ..Default::default()
    };
    settings.validate().map_err(|e| PyValueError::new_err(format!("{}: {}", e.field, e.reason)))?;
    let request = sinew::report::metabolics::MetabolicsRequest::parse(metabolics, "metabolics")
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let source = Source::from_py(problem, "problem")?;
    let motion = required_motion(motion, lowpass_hz, "static optimization")?;
    if reserves.is_none() && reserve_weight.is_some() {
        return Err(PyValueError::new_err("reserve_weight: applies to reserves; pass reserves= too"));
    }
    let loads = LoadsArg::from_py(external_loads, loads_lowpass_hz)?;
    let patch = actuator_patch(actuators, reserves, reserve_weight)?;
    let (so, summary, energy, note, reactions) = interruptible(py, |stop| {
        let p = source_with_motion(&source, Some(&motion), lowpass_hz, &loads, (t_start, t_end))
            .and_then(|s| s.with_actuators(&patch))
            .and_then(|s| s.validate())
            .map_err(py_err)?;
        let m = p.reference.motion().ok_or_else(|| PyValueError::new_err("motion: not a motion reference"))?;
        let requests = joint_reactions
            .map(|spec| sinew::dynamics::ReactionRequest::parse_list(spec, &p.model))
            .transpose()
            .map_err(|e| PyValueError::new_err(format!("joint_reactions: {e}")))?;
        let halt = || stop.load(Ordering::Relaxed);
        let so = sinew::run::static_opt::static_optimization_until(&p, &settings, &halt)
            .map_err(py_err)?
            .ok_or_else(|| PyRuntimeError::new_err("interrupted"))?;
        let mut summary = StaticOptSummary::of(&p, m, &so);
        let (energy, note) = request.static_opt(&p.model, &so).map_err(|e| PyValueError::new_err(e.to_string()))?;
        summary.metabolics = energy.as_ref().map(|t| t.summary());
        let reactions = requests
            .as_deref()
            .map(|r| sinew::run::joint_reaction::joint_reactions_of_static_opt(&p, &so, r))
            .transpose()
            .map_err(py_err)?;
        summary.joint_reactions =
            reactions.as_ref().map(|r| sinew::report::joint_reactions::JointReactionSummary::of(&p.model, r));
        Ok::<_, PyErr>((so, summary, energy, note, reactions))
    })??;
    let (n, m, k) = (so.coordinate_names.len(), so.muscle_names.len(), so.actuator_names.len());
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, so.time.clone()))?;
    d.set_item("activation", rows_array(py, &so.activation, m)?)?;
    d.set_item("force", rows_array(py, &so.force, m)?)?;
    d.set_item("torque", rows_array(py, &so.torque, n)?)?;
    d.set_item("torque_residual", PyArray1::from_vec(py, so.torque_residual.clone()))?;
    for (key, rows, width) in [
        ("reserve_torque", &so.actuator_torque, n),
        ("actuator_control", &so.actuator_control, k),
        ("actuator_force", &so.actuator_force, k),
    ] {
        if k == 0 {
            d.set_item(key, py.None())?;
        } else {
            d.set_item(key, rows_array(py, rows, width)?)?;
        }
    }
    d.set_item("coordinates", PyList::new(py, &so.coordinate_names)?)?;
    d.set_item("muscles", PyList::new(py, &so.muscle_names)?)?;
    d.set_item("actuators", PyList::new(py, &so.actuator_names)?)?;
    if let Some(note) = note {
        let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(py, &category, &std::ffi::CString::new(note).unwrap_or_default(), 1)?;
    }
    match &energy {
        Some(t) => d.set_item("metabolics", rows_array(py, &t.rows(), m + 1)?)?,
        None => d.set_item("metabolics", py.None())?,
    }
    match &reactions {
        Some(r) => {
            d.set_item("joint_reactions", rows_array(py, &r.values, r.labels.len())?)?;
            d.set_item("joint_reaction_labels", PyList::new(py, &r.labels)?)?;
        }
        None => {
            d.set_item("joint_reactions", py.None())?;
            d.set_item("joint_reaction_labels", py.None())?;
        }
    }
    d.set_item("summary", to_py(py, &summary)?)?;
    Ok(d)
}

/// Stops a study when the interrupt flag is set.
struct Cancel<'a>(&'a AtomicBool);

impl StudyObserver for Cancel<'_> {
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// The dict of a study report: `report` (study.json), `table` (the CLI's text) and `rows`
/// (study.csv as a list of dicts).
fn report_dict<'py>(py: Python<'py>, report: &StudyReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("report", to_py(py, report)?)?;
    d.set_item("table", sinew::output::study::table(report))?;
    d.set_item("rows", to_py(py, &sinew::output::study::csv_rows(report))?)?;
    Ok(d)
}

/// Inverse dynamics along a motion (`sinew inverse-dynamics`), in memory (nothing is written).
///
/// As OpenSim's InverseDynamicsTool: at every frame of `motion` (low-passed at `lowpass_hz`
/// when given; frames from the last one at or before `t_start` to the last one at or before
/// `t_end`), τ = M q̈ + c + g − τ_ext with every external load (the problem's and an OpenSim
/// ExternalLoads file `external_loads`, its data low-passed at `loads_lowpass_hz` if given).
///
/// Returns a dict: `t` (F,) in s; `generalized_force` (F, n) in N·m (rotations) or N, columns
/// in `columns` (OpenSim's `<coordinate>_moment` / `_force`, in OpenSim's multibody-tree
/// order); `summary` (the CLI's summary.json, with the floating base's residuals).
#[pyfunction]
#[pyo3(signature = (problem, motion, lowpass_hz=None, external_loads=None, loads_lowpass_hz=None, t_start=None, t_end=None))]
#[allow(clippy::too_many_arguments)]
fn inverse_dynamics<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    motion: &Bound<'py, PyAny>,
    lowpass_hz: Option<f64>,
    external_loads: Option<&Bound<'py, PyAny>>,
    loads_lowpass_hz: Option<f64>,
    t_start: Option<f64>,
    t_end: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use sinew::report::inverse_dynamics::{columns, InverseDynamicsSummary};
    let source = Source::from_py(problem, "problem")?;
    let motion = required_motion(motion, lowpass_hz, "inverse dynamics")?;
    let loads = LoadsArg::from_py(external_loads, loads_lowpass_hz)?;
    let (id, summary, cols) = py.detach(|| {
        let p = problem_with_motion(&source, Some(&motion), lowpass_hz, &loads, (t_start, t_end)).map_err(py_err)?;
        let m = p.reference.motion().ok_or_else(|| PyValueError::new_err("motion: not a motion reference"))?;
        let id = sinew::run::inverse_dynamics::inverse_dynamics(&p).map_err(py_err)?;
        let summary = InverseDynamicsSummary::of(&p, m, &id);
        Ok::<_, PyErr>((id, summary, columns(&p.model)))
    })?;
    let rows: Vec<Vec<f64>> =
        id.generalized_force.iter().map(|row| cols.iter().map(|(c, _)| row[*c]).collect()).collect();
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, id.time.clone()))?;
    d.set_item("generalized_force", rows_array(py, &rows, cols.len())?)?;
    d.set_item("columns", PyList::new(py, cols.iter().map(|(_, l)| l.as_str()))?)?;
    d.set_item("summary", to_py(py, &summary)?)?;
    Ok(d)
}

/// Run a what-if weighting study (`sinew study`) in this process, on `jobs` threads (default:
/// all cores).
///
/// `study` is a path to a study file or a dict of its JSON (a dict's `base` problem path is
/// relative to the working directory). Without `out` nothing is written; with `out` (a
/// folder) each job's record goes to `out/runs/` as it finishes and the report to
/// `out/study.json` and `out/study.csv` (no figures), as `sinew study --out` writes them;
/// `resume` reuses the records already there (`--resume`), `retry_failed` runs failed ones
/// again (`--retry-failed`). Ctrl-C stops the study with `KeyboardInterrupt` (the finished
/// jobs' records stay in `out/runs/`).
///
/// Returns a dict: `report` (the CLI's study.json), `table` (the text table the CLI prints) and
/// `rows` (study.csv as a list of dicts, one per variant × seed × muscle: ready for
/// `pandas.DataFrame`). `sinew.run_study` (the package's) also runs a study on any executor.
#[pyfunction]
#[pyo3(signature = (study, jobs=None, out=None, resume=false, retry_failed=false))]
fn run_study<'py>(
    py: Python<'py>,
    study: &Bound<'py, PyAny>,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    resume: bool,
    retry_failed: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(study, "study")?;
    if out.is_none() && (resume || retry_failed) {
        return Err(PyValueError::new_err("resume: reuses the records in a folder; pass out= too"));
    }
    let report = interruptible(py, |stop| {
        let study = source.study()?;
        let cfg = RunConfig { jobs: jobs.unwrap_or(0), out_dir: out.clone(), resume, retry_failed, shard: None };
        let stored = sinew::run::study::run_study_stored(&study, &cfg, &Cancel(stop))?;
        if let Some(dir) = &out {
            sinew::output::study::write_report(dir, &stored, false)?;
        }
        stored.into_report()
    })?
    .map_err(py_err)?;
    report_dict(py, &report)
}

/// JSON text of a Python value (numpy values inside converted).
fn json_text(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("default", wrap_pyfunction!(json_default, py)?)?;
    py.import("json")?.call_method("dumps", (obj,), Some(&kwargs))?.extract()
}

/// A job dict (from `study_jobs`) as a checked job; `ValueError` naming the field otherwise.
fn job_arg(job: &Bound<'_, PyAny>) -> PyResult<StudyJob> {
    if !job.is_instance_of::<PyDict>() {
        let type_name = job.get_type().name()?;
        return Err(PyTypeError::new_err(format!("job: expected a dict from sinew.study_jobs, got {type_name}")));
    }
    let path = Path::new("<job>");
    let file: JobFile = sinew::io::parse_json(&json_text(job)?, path).map_err(py_err)?;
    StudyJob::try_from(file).map_err(|e| py_err(e.in_file(path)))
}

/// Record dicts (as `run_job` returns them) as records; `ValueError` naming `NAME[i]` and the
/// field of the first that is not one.
fn records_arg(records: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<RunRecord>> {
    let mut out = Vec::new();
    for (i, r) in records.try_iter()?.enumerate() {
        let r = r?;
        let at = format!("{name}[{i}]");
        let parsed =
            sinew::io::parse_json::<RunRecord>(&json_text(&r)?, Path::new("<records>")).map_err(|e| match e {
                SinewError::Parse { path, field, reason } => {
                    let field = if field == "." { at.clone() } else { format!("{at}.{field}") };
                    py_err(SinewError::Parse { path, field, reason })
                }
                other => py_err(other),
            })?;
        out.push(parsed);
    }
    Ok(out)
}

/// A serde value as Python data through JSON text made once for a whole list.
fn list_to_py<'py, T: serde::Serialize>(py: Python<'py>, items: &[T]) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, &items)
}

/// The jobs of a study as data, for any executor: a list of dicts, each self-contained and
/// JSON-serialisable (`format`, `study`, `fingerprint`, `index`, `variant`, `seed`, the base
/// problem's absolute path and fingerprint, the study's run settings and the variant as a
/// per-muscle `patch`). A worker with the same files runs one with `sinew.run_job(job)`.
///
/// `done`: records (from `run_job`, `read_records`, …); the jobs that have one are left out,
/// so `study_jobs(study, done=[r for r in records if r["ok"]])` is what remains to run.
/// Records of other studies in `done` are passed over; a damaged one is a `ValueError`.
#[pyfunction]
#[pyo3(signature = (study, done=None))]
fn study_jobs<'py>(
    py: Python<'py>,
    study: &Bound<'py, PyAny>,
    done: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let source = Source::from_py(study, "study")?;
    let done = match done {
        Some(d) if !d.is_none() => records_arg(d, "done")?,
        _ => Vec::new(),
    };
    let jobs = py.detach(|| {
        let study = source.study()?;
        let mut have = vec![false; study.total_jobs()];
        for r in done.iter().filter(|r| r.fingerprint == study.fingerprint) {
            if let Some(slot) = have.get_mut(r.index) {
                *slot = true;
            }
        }
        (0..study.total_jobs())
            .filter(|&i| !have[i])
            .map(|i| study.study_job(&study.job(i)).map(JobFile::from))
            .collect::<sinew::Result<Vec<JobFile>>>()
    });
    list_to_py(py, &jobs.map_err(py_err)?)
}

/// Run one job (a dict from `study_jobs`) and return its record: the dict a `runs/` file or a
/// part file of `sinew study` holds for that job (the same values; serialised by sinew, the
/// same bytes but `wall_time_s`). Never raises for a run that fails: the record says
/// `"ok": false` and why (also when this worker's base problem is not the study's: its
/// fingerprint differs). A damaged job is a `ValueError`. Ctrl-C stops it with
/// `KeyboardInterrupt`. The GIL is released while it runs.
#[pyfunction]
fn run_job<'py>(py: Python<'py>, job: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let job = job_arg(job)?;
    let text = interruptible(py, |stop| {
        let halt = || stop.load(Ordering::Relaxed);
        run_study_job_until(&job, &halt).ok().map(|r| canonical_record(r).0)
    })?
    .ok_or_else(|| PyRuntimeError::new_err("interrupted"))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The failed record of `job` with `reason` (e.g. the exception of a worker that died), as
/// `run_job` would return for a run that failed: it merges as a failed run, and
/// `study_jobs(study, done=[ok records])` gives the job again.
#[pyfunction]
fn failed_record<'py>(py: Python<'py>, job: &Bound<'py, PyAny>, reason: &str) -> PyResult<Bound<'py, PyAny>> {
    let job = job_arg(job)?;
    let (text, _) = canonical_record(sinew::run::study::failed_record(&job, reason));
    py.import("json")?.call_method1("loads", (text,))
}

/// Merge records gathered from workers into the study's report, with the checks of
/// `sinew study-merge`: every record must be one of the study's jobs (fingerprint, index,
/// variant, seed, muscles), none may come twice and none may be missing; otherwise a
/// `ValueError` names the record (`records[i]`, its position) and the field. With `out`
/// (a folder) the report is also written to `out/study.json` and `out/study.csv` (no
/// figures). `wall_time_s` is the report's wall clock (default 0). Returns the dict of
/// `run_study`; the report equals `sinew study`'s but for the wall-clock fields.
#[pyfunction]
#[pyo3(signature = (study, records, out=None, wall_time_s=None))]
fn merge_records<'py>(
    py: Python<'py>,
    study: &Bound<'py, PyAny>,
    records: &Bound<'py, PyAny>,
    out: Option<PathBuf>,
    wall_time_s: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let source = Source::from_py(study, "study")?;
    let records = records_arg(records, "records")?;
    let report = interruptible(py, |_| {
        let study = source.study()?;
        let stored = sinew::run::study::merge_records(
            study.header(),
            records,
            Path::new("<records>"),
            wall_time_s.unwrap_or(0.0),
        )?;
        if let Some(dir) = &out {
            sinew::output::study::write_report(dir, &stored, false)?;
        }
        stored.into_report()
    })?
    .map_err(py_err)?;
    report_dict(py, &report)
}

/// The records of `study` in `out/runs/` (a folder of `sinew study --out out`, or of
/// `run_study(..., out=out)`), in job order: what a resume reuses. Files of other studies are
/// passed over; a damaged file of this study is a `ValueError` naming it.
#[pyfunction]
fn read_records<'py>(py: Python<'py>, study: &Bound<'py, PyAny>, out: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let source = Source::from_py(study, "study")?;
    let records = py.detach(|| sinew::run::study::existing_records(&source.study()?, &out)).map_err(py_err)?;
    list_to_py(py, &records)
}

/// Write `record` (a dict from `run_job`) to its file in `out/runs/`, atomically, as
/// `sinew study` does when a job finishes (a half-written file is never left behind);
/// returns the file's path. A record that is not one of the study's jobs is a `ValueError`.
#[pyfunction]
fn write_record(
    py: Python<'_>,
    study: &Bound<'_, PyAny>,
    out: PathBuf,
    record: &Bound<'_, PyAny>,
) -> PyResult<PathBuf> {
    let source = Source::from_py(study, "study")?;
    let record = records_arg(PyList::new(py, [record])?.as_any(), "record")?.remove(0);
    py.detach(|| sinew::run::study::write_run_record(&source.study()?, &out, record)).map_err(py_err)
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
    m.add_function(wrap_pyfunction!(inverse_dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(study_jobs, m)?)?;
    m.add_function(wrap_pyfunction!(run_job, m)?)?;
    m.add_function(wrap_pyfunction!(failed_record, m)?)?;
    m.add_function(wrap_pyfunction!(merge_records, m)?)?;
    m.add_function(wrap_pyfunction!(read_records, m)?)?;
    m.add_function(wrap_pyfunction!(write_record, m)?)?;
    // Load numpy's C API now: loaded on first use, an interrupt pending at that moment would
    // make the import fail and the numpy crate panic (a `PanicException`, not a
    // `KeyboardInterrupt`).
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    Ok(())
}
