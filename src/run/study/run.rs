//! Jobs and running: the [`RunRecord`] of one job (its `runs/` file), [`run_job`],
//! [`run_study`] with its observer, shards and `--resume`.
//!
//! A run keeps no record in memory when it writes to a folder: each finished job is written
//! to `runs/` at once, and the report is then aggregated from those files one at a time
//! ([`run_study_stored`]), so memory does not grow with the number of jobs.

use super::aggregate::{check_record, summarise};
use super::report::StoredReport;
use super::setup::{Job, Study};
use super::shard::{part_file_name, write_part};
use super::store::{MemoryRecords, RecordStore, RunsDir};
use super::types::{Execution, MuscleValues, RunOutcome, RunRecord, RunResults, StudyHeader, StudyReport};
use crate::error::{Result, SinewError};
use crate::io::atomic::{ensure_dir, write_atomic};
use crate::io::parse_json;
use crate::io::study::StudyMethod;
use crate::problem::Problem;
use crate::sim::{Observer, RunInfo, SimOptions, StepRecord};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// A record serialised once and parsed back: reports are built from what the files hold. A
/// run whose numbers JSON cannot hold (NaN in a metric) becomes a failed run. The text is
/// what a `runs/` file holds (without its final newline).
pub fn canonical_record(r: RunRecord) -> (String, RunRecord) {
    let text = serde_json::to_string_pretty(&r).expect("run records serialise");
    match serde_json::from_str::<RunRecord>(&text) {
        Ok(back) => (text, back),
        Err(e) => {
            let failed = RunRecord {
                outcome: RunOutcome::Failed { reason: format!("results contain non-finite numbers ({e})") },
                ..r
            };
            let text = serde_json::to_string_pretty(&failed).expect("run records serialise");
            (text, failed)
        }
    }
}

/// The text of a panic payload.
fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "unknown panic".into())
}

/// A run stopped before it finished because its caller asked (Ctrl-C): not a result, so it
/// is never written or merged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunStop;

/// Activation shares `a_i / Σ_j a_j` over a run's records (activations below 0 as 0, as for
/// the final share): their sum and largest value per muscle.
struct ShareAcc {
    sum: Vec<f64>,
    peak: Vec<f64>,
    records: usize,
}

impl ShareAcc {
    fn new(m: usize) -> Self {
        ShareAcc { sum: vec![0.0; m], peak: vec![0.0; m], records: 0 }
    }
    fn add(&mut self, activation: &[f64]) {
        let total: f64 = activation.iter().map(|a| a.max(0.0)).sum();
        for ((s, p), a) in self.sum.iter_mut().zip(&mut self.peak).zip(activation) {
            let share = if total > 0.0 { a.max(0.0) / total } else { 0.0 };
            *s += share;
            *p = p.max(share);
        }
        self.records += 1;
    }
    /// (mean, peak) of muscle `i`.
    fn of(&self, i: usize) -> (f64, f64) {
        (self.sum[i] / self.records.max(1) as f64, self.peak[i])
    }
}

/// The run's summary builder, stopping the run when `stop` says so (checked every record);
/// along a motion also the activation shares over the records.
struct Stoppable<'a> {
    summary: crate::report::SummaryBuilder,
    shares: Option<ShareAcc>,
    stop: &'a (dyn Fn() -> bool + Sync),
    stopped: bool,
}

impl Observer for Stoppable<'_> {
    fn start(&mut self, info: &RunInfo) {
        Observer::start(&mut self.summary, info);
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if (self.stop)() {
            self.stopped = true;
            return Err(SinewError::Infeasible { context: "study job".into(), reason: "interrupted".into() });
        }
        if let Some(s) = &mut self.shares {
            s.add(rec.activation.as_slice());
        }
        Observer::record(&mut self.summary, rec)
    }
    fn finish(&mut self) {
        Observer::finish(&mut self.summary);
    }
    fn wants_so_distance(&self, index: usize) -> bool {
        Observer::wants_so_distance(&self.summary, index)
    }
    fn wants_records(&self) -> bool {
        Observer::wants_records(&self.summary)
    }
}

/// Run the variant `p` with the study's options `o` and `seed`: the results, or a failed
/// outcome with the reason (an error of the simulation, or a panic anywhere in it); `Err`
/// only when `stop` stopped it.
pub(crate) fn run_variant(
    p: &Problem,
    o: &SimOptions,
    seed: u64,
    stop: &(dyn Fn() -> bool + Sync),
) -> std::result::Result<RunOutcome, RunStop> {
    let mut stopped = false;
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut o = o.clone();
        o.seed = seed;
        // The summary is built as the run goes (no trace in memory, no per-record so_distance).
        // Along a motion the final frame is one moment of many: the shares over the motion too.
        let shares = p.reference.motion().map(|_| ShareAcc::new(p.model.n_muscles()));
        let mut obs = Stoppable { summary: crate::report::SummaryBuilder::new(p, &o), shares, stop, stopped: false };
        let run = crate::run::simulate::simulate_with(p, &o, &mut obs);
        stopped = obs.stopped;
        let s = obs.summary.finish(p, &run?);
        let motion = |i: usize| obs.shares.as_ref().map(|a| a.of(i));
        Ok::<_, SinewError>(RunOutcome::Done(RunResults {
            tracking_ok: s.tracking.settling_time_s.is_some(),
            saturated_evaluations: s.resolver_stats.saturated,
            failed_evaluations: s.resolver_stats.failed,
            muscles: s
                .muscles
                .iter()
                .enumerate()
                .map(|(i, m)| MuscleValues {
                    name: m.name.clone(),
                    final_activation: m.final_activation,
                    final_force_n: m.final_force_n,
                    final_force_frac: m.final_force_frac,
                    peak_activation: m.peak_activation,
                    effort_share: m.effort_share,
                    final_activation_share: m.final_activation_share,
                    mean_activation_share: motion(i).map(|(mean, _)| mean),
                    peak_activation_share: motion(i).map(|(_, peak)| peak),
                    mean_activation: None,
                })
                .collect(),
            tracking: s.tracking,
            distribution: s.distribution,
            loads: s.loads,
            actuators: s.actuators,
            metabolics: None,
        }))
    }));
    if stopped {
        return Err(RunStop);
    }
    Ok(match outcome {
        Ok(Ok(done)) => done,
        Ok(Err(e)) => RunOutcome::Failed { reason: e.to_string() },
        Err(p) => RunOutcome::Failed { reason: format!("the job panicked: {}", panic_message(p.as_ref())) },
    })
}

/// One job of a static-optimisation study ([`crate::io::study::StudyMethod::StaticOpt`]):
/// static optimisation of `p` along its motion reference (OpenSim's, every frame) and its
/// metabolic cost (the default request: Umberger 2010 where every muscle has what it needs).
/// The run's values: per muscle the last frame's activation and force, the peak activation,
/// the time-averaged activation and the shares of the summed activations (effort share, mean
/// and peak share over the frames); tracking is exact by construction (static optimisation
/// meets the motion's accelerations on every solved frame), `tracking_ok` says that every
/// frame solved, `saturated_evaluations` counts the frames that did not. Never panics.
pub(crate) fn run_static_opt_variant(p: &Problem) -> RunOutcome {
    let outcome =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> std::result::Result<RunResults, String> {
            let motion = p
                .reference
                .motion()
                .ok_or("a static-optimisation study needs a motion reference in its base problem")?;
            let so = crate::run::static_opt::static_optimization(
                p,
                &crate::static_opt::along::MotionStaticOptSettings::default(),
            )
            .map_err(|e| e.to_string())?;
            let (energy, _) = crate::report::metabolics::MetabolicsRequest::Default
                .static_opt(&p.model, &so)
                .map_err(|e| format!("{}: {}", e.field, e.reason))?;
            let summary = crate::report::static_opt::StaticOptSummary::of(p, motion, &so);
            let (frames, m) = (so.time.len(), p.model.n_muscles());
            let last = frames.saturating_sub(1);
            let time_mean = |f: &dyn Fn(usize) -> f64| -> f64 {
                if frames < 2 {
                    return (0..frames).map(f).sum::<f64>() / frames.max(1) as f64;
                }
                let span = so.time[last] - so.time[0];
                (1..frames).map(|k| 0.5 * (f(k - 1) + f(k)) * (so.time[k] - so.time[k - 1])).sum::<f64>() / span
            };
            let total_a: Vec<f64> = so.activation.iter().map(|row| row.iter().map(|a| a.max(0.0)).sum()).collect();
            let all: f64 = total_a.iter().sum();
            let final_sum = total_a.get(last).copied().unwrap_or(0.0);
            let muscles: Vec<MuscleValues> = (0..m)
                .map(|i| {
                    let a = |k: usize| so.activation[k][i].max(0.0);
                    let share = |k: usize| if total_a[k] > 0.0 { a(k) / total_a[k] } else { 0.0 };
                    let f_max = p.model.muscles[i].hill.f_max;
                    MuscleValues {
                        name: p.model.muscles[i].name.clone(),
                        final_activation: so.activation[last][i],
                        final_force_n: so.force[last][i],
                        final_force_frac: so.force[last][i] / f_max,
                        peak_activation: (0..frames).map(a).fold(0.0, f64::max),
                        effort_share: if all > 0.0 { (0..frames).map(a).sum::<f64>() / all } else { 0.0 },
                        final_activation_share: if final_sum > 0.0 { a(last) / final_sum } else { 0.0 },
                        mean_activation_share: Some((0..frames).map(share).sum::<f64>() / frames.max(1) as f64),
                        peak_activation_share: Some((0..frames).map(share).fold(0.0, f64::max)),
                        mean_activation: Some(time_mean(&|k| so.activation[k][i])),
                    }
                })
                .collect();
            let shares: Vec<f64> = muscles.iter().map(|x| x.final_activation_share).collect();
            let effort: Vec<f64> = muscles.iter().map(|x| x.effort_share).collect();
            let finals: Vec<f64> = muscles.iter().map(|x| x.final_activation.max(0.0)).collect();
            let n = p.model.dof();
            Ok(RunResults {
                tracking_ok: so.failures.is_empty(),
                tracking: crate::report::Tracking {
                    rms_error_deg: 0.0,
                    final_error_deg: 0.0,
                    settling_time_s: Some(0.0),
                    final_error_per_joint_deg: vec![0.0; n],
                    max_error_deg: 0.0,
                    rms_error_m: None,
                    final_error_m: None,
                    max_error_m: None,
                    rms_error_per_coordinate: Vec::new(),
                    max_error_per_coordinate: Vec::new(),
                    coordinates: Vec::new(),
                },
                distribution: crate::report::Distribution {
                    activation_share_entropy: crate::report::normalised_entropy(&shares),
                    activation_share_gini: crate::report::gini(&finals),
                    effort_share_entropy: crate::report::normalised_entropy(&effort),
                    force_distance_from_static_opt: Some(0.0),
                },
                saturated_evaluations: so.failures.len(),
                failed_evaluations: 0,
                muscles,
                loads: Vec::new(),
                actuators: summary.actuators,
                metabolics: energy.map(|t| t.summary()),
            })
        }));
    match outcome {
        Ok(Ok(done)) => RunOutcome::Done(done),
        Ok(Err(reason)) => RunOutcome::Failed { reason },
        Err(p) => RunOutcome::Failed { reason: format!("the job panicked: {}", panic_message(p.as_ref())) },
    }
}

/// Run one job. Never panics: an error of the simulation, and a panic anywhere in the job,
/// are a failed record with the reason.
pub fn run_job(study: &Study, job: &Job) -> RunRecord {
    run_job_until(study, job, &|| false).expect("a run nobody stops finishes")
}

/// [`run_job`], stopped early when `stop` says so.
pub(crate) fn run_job_until(
    study: &Study,
    job: &Job,
    stop: &(dyn Fn() -> bool + Sync),
) -> std::result::Result<RunRecord, RunStop> {
    let clock = Instant::now();
    let v = &study.variants[job.variant];
    let outcome = match study.definition.method {
        StudyMethod::Simulate => run_variant(&v.problem, &study.options, job.seed, stop)?,
        StudyMethod::StaticOpt => run_static_opt_variant(&v.problem),
    };
    Ok(RunRecord {
        fingerprint: study.fingerprint.clone(),
        index: job.index,
        variant: v.name.clone(),
        seed: job.seed,
        outcome,
        wall_time_s: clock.elapsed().as_secs_f64(),
    })
}

/// Watches a study run. Every method has a do-nothing default; `()` observes nothing.
///
/// ```
/// use sinew::run::study::{RunRecord, StudyObserver};
/// use std::sync::atomic::{AtomicUsize, Ordering};
///
/// /// Counts the failed runs as they finish.
/// struct Failures(AtomicUsize);
///
/// impl StudyObserver for Failures {
///     fn job_finished(&self, _done: usize, _total: usize, record: &RunRecord) {
///         if !record.ok() {
///             self.0.fetch_add(1, Ordering::Relaxed);
///         }
///     }
/// }
/// let f = Failures(AtomicUsize::new(0));
/// let _: &dyn StudyObserver = &f; // pass it to `run_study_with`
/// ```
pub trait StudyObserver: Sync {
    /// A job finished (simulated, not reused): `done` of `total` jobs to simulate are done.
    /// Called from worker threads, in completion order.
    fn job_finished(&self, done: usize, total: usize, record: &RunRecord) {
        let _ = (done, total, record);
    }
    /// Whether to stop the study (e.g. Ctrl-C in Python): asked before each job and at every
    /// record of the running ones. A stopped job writes nothing; the study then ends with an
    /// error, the finished jobs' records kept in `runs/` for `--resume`.
    fn cancelled(&self) -> bool {
        false
    }
}

impl StudyObserver for () {}

/// How to run a study.
#[derive(Clone, Debug, Default)]
pub struct RunConfig {
    /// Threads (0 = all available cores).
    pub jobs: usize,
    /// Run only shard `(K, N)`: the jobs with index ≡ K (mod N), `0 ≤ K < N`.
    pub shard: Option<(usize, usize)>,
    /// Where to write results: `runs/` (each job as it finishes) and, for a shard,
    /// `study-part-K-of-N.json` (the report of a full run is written by
    /// [`crate::output::study::write_report`]). `None`: nothing.
    pub out_dir: Option<PathBuf>,
    /// Reuse `runs/` records whose fingerprint matches instead of running them again
    /// (a damaged `runs/` file of this study is an error naming the file and field).
    pub resume: bool,
    /// With `resume`, run the jobs whose record is a failed run again (a worker that died, a
    /// run stopped by a limit since raised) instead of reusing them.
    pub retry_failed: bool,
}

impl RunConfig {
    /// Worker threads used for `n` jobs.
    pub fn threads(&self, n: usize) -> usize {
        let t = if self.jobs == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { self.jobs };
        t.clamp(1, n.max(1))
    }
}

fn slug(s: &str) -> String {
    let mut out = String::new();
    for ch in s.chars() {
        if ch.is_ascii_alphanumeric() {
            out.push(ch.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    let t = out.trim_matches('-');
    if t.is_empty() {
        "variant".into()
    } else {
        t.chars().take(60).collect()
    }
}

/// File name of a job's record in `DIR/runs/`.
pub fn run_file_name(job: &Job, variant: &str) -> String {
    run_file_name_of(job.index, variant, job.seed)
}

/// File name of the record of job `index` (`variant`, `seed`) in `DIR/runs/`.
pub(crate) fn run_file_name_of(index: usize, variant: &str, seed: u64) -> String {
    format!("{index:04}-{}-seed-{seed}.json", slug(variant))
}

/// The record in `path` if it belongs to this study and can be reused; `None` when there is
/// no file or it belongs to another study (fingerprint differs); an error naming the file and
/// field when it is damaged.
fn reusable(study: &Study, header: &StudyHeader, job: &Job, path: &Path) -> Result<Option<RunRecord>> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(None) };
    let rec: RunRecord = parse_json(&text, path)?;
    if rec.fingerprint != study.fingerprint {
        return Ok(None);
    }
    let inv = |field: String, reason: String| SinewError::Invalid { path: path.to_path_buf(), field, reason };
    let rec = check_record(header, rec).map_err(|e| e.in_file(path))?;
    if rec.index != job.index {
        return Err(inv("index".into(), format!("is {}, the file name says job {}", rec.index, job.index)));
    }
    Ok(Some(rec))
}

/// The records of `study` in `DIR/runs/` (`dir` is `DIR`), in job order: what `--resume`
/// would reuse (files of other studies are passed over; a damaged file of this study is an
/// error naming it and the field).
pub fn existing_records(study: &Study, dir: &Path) -> Result<Vec<RunRecord>> {
    let header = study.header();
    let runs = RunsDir { dir: dir.join("runs"), header, shard: None };
    let mut out = Vec::new();
    for i in 0..study.total_jobs() {
        if let Some(r) = reusable(study, &runs.header, &study.job(i), &runs.path(i))? {
            out.push(r);
        }
    }
    Ok(out)
}

/// Write `record` (checked against `study`) to its file in `DIR/runs/` (atomically), as a
/// study run does when the job finishes; returns the file.
pub fn write_run_record(study: &Study, dir: &Path, record: RunRecord) -> Result<PathBuf> {
    let header = study.header();
    let record = check_record(&header, record).map_err(|e| e.in_file(Path::new("<record>")))?;
    let runs = RunsDir { dir: dir.join("runs"), header, shard: None };
    ensure_dir(&runs.dir)?;
    let path = runs.path(record.index);
    let (text, _) = canonical_record(record);
    write_atomic(&path, (text + "\n").as_bytes())?;
    Ok(path)
}

/// Run `study` as configured; see [`RunConfig`]. Failed runs are results, not errors; errors
/// are bad configuration, damaged `runs/` files (with `resume`) and files that cannot be
/// written. The report holds every record in memory; [`run_study_stored`] reads them from
/// `runs/` instead.
pub fn run_study(study: &Study, cfg: &RunConfig) -> Result<StudyReport> {
    run_study_with(study, cfg, &())
}

/// [`run_study`] reporting each finished job to `observer`.
pub fn run_study_with(study: &Study, cfg: &RunConfig, observer: &dyn StudyObserver) -> Result<StudyReport> {
    run_study_stored(study, cfg, observer)?.into_report()
}

/// Where the records of a run go.
enum Sink {
    /// `DIR/runs/`, one file per job, written as it finishes.
    Dir(Box<RunsDir>),
    /// Memory (no output folder).
    Memory(Mutex<Vec<Option<RunRecord>>>),
}

impl Sink {
    fn put(&self, text: String, rec: RunRecord) -> Result<RunRecord> {
        match self {
            Sink::Dir(d) => {
                write_atomic(&d.path(rec.index), (text + "\n").as_bytes())?;
                Ok(rec)
            }
            Sink::Memory(m) => {
                let i = rec.index;
                m.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(rec.clone());
                Ok(rec)
            }
        }
    }
    fn into_store(self) -> Box<dyn RecordStore> {
        match self {
            Sink::Dir(d) => d,
            Sink::Memory(m) => Box::new(MemoryRecords(m.into_inner().unwrap_or_else(|e| e.into_inner()))),
        }
    }
}

/// The jobs of `cfg`'s shard not to run again: reusable `runs/` records (`resume`).
fn reused_jobs(study: &Study, cfg: &RunConfig, sink: &Sink, mine: &[usize]) -> Result<Vec<bool>> {
    let mut reused = vec![false; mine.len()];
    if let (true, Sink::Dir(d)) = (cfg.resume, sink) {
        for (slot, &i) in reused.iter_mut().zip(mine) {
            let job = study.job(i);
            *slot = reusable(study, &d.header, &job, &d.path(i))?.is_some_and(|r| r.ok() || !cfg.retry_failed);
        }
    }
    Ok(reused)
}

/// [`run_study_with`], the records left where the run put them: in `DIR/runs/` (read back
/// one at a time for the report and the part file; memory does not grow with the number of
/// jobs), or in memory without an output folder.
pub fn run_study_stored(study: &Study, cfg: &RunConfig, observer: &dyn StudyObserver) -> Result<StoredReport> {
    let clock = Instant::now();
    let header = study.header();
    let total = study.total_jobs();
    let mine: Vec<usize> = match cfg.shard {
        None => (0..total).collect(),
        Some((k, n)) => {
            if n == 0 || k >= n {
                return Err(SinewError::Invalid {
                    path: study.path.clone(),
                    field: "--shard".into(),
                    reason: format!("need 0 ≤ K < N, got {k}/{n}"),
                });
            }
            (k..total).step_by(n).collect()
        }
    };
    let sink = match &cfg.out_dir {
        Some(d) => {
            let dir = d.join("runs");
            ensure_dir(&dir)?;
            Sink::Dir(Box::new(RunsDir { dir, header: header.clone(), shard: cfg.shard }))
        }
        None => Sink::Memory(Mutex::new(vec![None; total])),
    };
    let reused_flags = reused_jobs(study, cfg, &sink, &mine)?;
    let reused = reused_flags.iter().filter(|&&r| r).count();
    let todo: Vec<usize> = mine.iter().zip(&reused_flags).filter(|(_, &r)| !r).map(|(&i, _)| i).collect();
    let threads = if cfg!(feature = "parallel") { cfg.threads(todo.len()) } else { 1 };
    let finished = AtomicUsize::new(0);
    let halt = AtomicBool::new(false);
    let first_error: Mutex<Option<SinewError>> = Mutex::new(None);
    let stop = || observer.cancelled();
    let one = |&i: &usize| {
        if halt.load(Ordering::Relaxed) || observer.cancelled() {
            halt.store(true, Ordering::Relaxed);
            return;
        }
        let Ok(rec) = run_job_until(study, &study.job(i), &stop) else {
            halt.store(true, Ordering::Relaxed);
            return;
        };
        // Written at once, so that nothing finished is lost if the study stops.
        let (text, rec) = canonical_record(rec);
        match sink.put(text, rec) {
            Ok(rec) => {
                let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
                observer.job_finished(done, todo.len(), &rec);
            }
            Err(e) => {
                first_error.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert(e);
                halt.store(true, Ordering::Relaxed);
            }
        }
    };
    // With the `parallel` feature the jobs run on a thread pool; without it, one by one.
    #[cfg(feature = "parallel")]
    {
        let pool =
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| SinewError::Infeasible {
                context: format!("study {}", study.definition.name),
                reason: format!("cannot start {threads} worker threads: {e}"),
            })?;
        pool.install(|| {
            use rayon::prelude::*;
            todo.par_iter().for_each(one)
        });
    }
    #[cfg(not(feature = "parallel"))]
    todo.iter().for_each(one);
    if let Some(e) = first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    if halt.load(Ordering::Relaxed) {
        return Err(SinewError::Infeasible {
            context: format!("study {}", study.definition.name),
            reason: format!(
                "interrupted after {} of {} jobs (their records are kept; --resume reuses them)",
                finished.load(Ordering::Relaxed),
                todo.len()
            ),
        });
    }
    let store = sink.into_store();
    let wall = clock.elapsed().as_secs_f64();
    if let (Some(dir), Some((k, n))) = (&cfg.out_dir, cfg.shard) {
        write_part(&dir.join(part_file_name(k, n)), (k, n), wall, &header, store.as_ref())?;
    }
    let mut summary = summarise(header, store.as_ref(), wall)?;
    summary.execution = Execution { reused, simulated: todo.len(), threads };
    Ok(StoredReport { summary, store })
}
