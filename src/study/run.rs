//! Jobs and running: the [`RunRecord`] of one job (its `runs/` file), [`run_job`],
//! [`run_study`] with its observer, shards and `--resume`.

use super::aggregate::{aggregate, check_record, Execution, StudyReport};
use super::file::{Job, Study};
use super::output::write_report;
use super::shard::{part_file_name, PartFile, PART_FORMAT};
use crate::error::{Result, SinewError};
use crate::output::{ensure_dir, write_atomic};
use crate::problem::parse_json;
use crate::report::{Distribution, Tracking};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Non-finite numbers are written as `null` and read back as NaN (JSON has no NaN).
pub(crate) mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_none()
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// The final state of one muscle: in one run, or (in a [`super::RunChange`] and as a
/// variant's `delta`) its change against the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleValues {
    /// Name.
    pub name: String,
    /// Estimated activation at `t_end`.
    #[serde(with = "nan_as_null")]
    pub final_activation: f64,
    /// Force at `t_end` (N).
    #[serde(with = "nan_as_null")]
    pub final_force_n: f64,
    /// Force at `t_end` / `F_max` (of this variant).
    #[serde(with = "nan_as_null")]
    pub final_force_frac: f64,
    /// Peak estimated activation.
    #[serde(with = "nan_as_null")]
    pub peak_activation: f64,
    /// `∫|u|dt / Σ_j ∫|u_j|dt` (fraction of 1).
    #[serde(with = "nan_as_null")]
    pub effort_share: f64,
    /// `a_i(t_end) / Σ_j a_j(t_end)` (fraction of 1).
    #[serde(with = "nan_as_null")]
    pub final_activation_share: f64,
}

impl MuscleValues {
    /// `self − other`, field by field (the name is `self`'s).
    pub fn minus(&self, other: &MuscleValues) -> MuscleValues {
        MuscleValues {
            name: self.name.clone(),
            final_activation: self.final_activation - other.final_activation,
            final_force_n: self.final_force_n - other.final_force_n,
            final_force_frac: self.final_force_frac - other.final_force_frac,
            peak_activation: self.peak_activation - other.peak_activation,
            effort_share: self.effort_share - other.effort_share,
            final_activation_share: self.final_activation_share - other.final_activation_share,
        }
    }
}

/// What a finished run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResults {
    /// Settled: every joint within 1° of the target from some time on until `t_end`.
    pub tracking_ok: bool,
    /// Tracking metrics.
    pub tracking: Tracking,
    /// Spread of the load.
    pub distribution: Distribution,
    /// Evaluations where the resolver saturated.
    pub saturated_evaluations: usize,
    /// Evaluations where the resolver failed.
    pub failed_evaluations: usize,
    /// Per muscle, in the study's muscle order.
    pub muscles: Vec<MuscleValues>,
    /// Per external load: work, peak forces ([`crate::loads::LoadSummary`]; empty without).
    pub loads: Vec<crate::loads::LoadSummary>,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RunOutcome {
    /// The run completed.
    Done(RunResults),
    /// The run could not be carried out (or panicked).
    Failed {
        /// Why, in words.
        reason: String,
    },
}

/// The record of one job: what `runs/` files and part files hold and what reports are built
/// from. On disk (JSON) it keeps the flat form `ok`, `reason`, `tracking_ok`, `tracking`,
/// `distribution`, `saturated_evaluations`, `failed_evaluations`, `muscles`; reading checks
/// that the fields agree with `ok`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "RecordFile", try_from = "RecordFile")]
pub struct RunRecord {
    /// Fingerprint of the study it belongs to.
    pub fingerprint: String,
    /// Job index.
    pub index: usize,
    /// Variant name.
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// Results, or why the run failed.
    pub outcome: RunOutcome,
    /// Wall time of the job (s) — a wall-clock field.
    pub wall_time_s: f64,
}

impl RunRecord {
    /// The results, when the run completed.
    pub fn results(&self) -> Option<&RunResults> {
        match &self.outcome {
            RunOutcome::Done(r) => Some(r),
            RunOutcome::Failed { .. } => None,
        }
    }
    /// Whether the run completed.
    pub fn ok(&self) -> bool {
        self.results().is_some()
    }
    /// Why the run failed (`None` when it completed).
    pub fn reason(&self) -> Option<&str> {
        match &self.outcome {
            RunOutcome::Done(_) => None,
            RunOutcome::Failed { reason } => Some(reason),
        }
    }
    /// The values of muscle `name` (`None` when the run failed or lacks it).
    pub fn muscle(&self, name: &str) -> Option<&MuscleValues> {
        self.results()?.muscles.iter().find(|m| m.name == name)
    }
}

/// The JSON form of a [`RunRecord`] (the layout of `runs/` files).
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecordFile {
    fingerprint: String,
    index: usize,
    variant: String,
    seed: u64,
    ok: bool,
    reason: Option<String>,
    tracking_ok: Option<bool>,
    tracking: Option<Tracking>,
    distribution: Option<Distribution>,
    saturated_evaluations: Option<usize>,
    failed_evaluations: Option<usize>,
    muscles: Vec<MuscleValues>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    loads: Vec<crate::loads::LoadSummary>,
    wall_time_s: f64,
}

impl From<RunRecord> for RecordFile {
    fn from(r: RunRecord) -> Self {
        let mut f = RecordFile {
            fingerprint: r.fingerprint,
            index: r.index,
            variant: r.variant,
            seed: r.seed,
            ok: false,
            reason: None,
            tracking_ok: None,
            tracking: None,
            distribution: None,
            saturated_evaluations: None,
            failed_evaluations: None,
            muscles: vec![],
            loads: vec![],
            wall_time_s: r.wall_time_s,
        };
        match r.outcome {
            RunOutcome::Done(d) => {
                f.ok = true;
                f.tracking_ok = Some(d.tracking_ok);
                f.tracking = Some(d.tracking);
                f.distribution = Some(d.distribution);
                f.saturated_evaluations = Some(d.saturated_evaluations);
                f.failed_evaluations = Some(d.failed_evaluations);
                f.muscles = d.muscles;
                f.loads = d.loads;
            }
            RunOutcome::Failed { reason } => f.reason = Some(reason),
        }
        f
    }
}

impl TryFrom<RecordFile> for RunRecord {
    type Error = String;
    fn try_from(f: RecordFile) -> std::result::Result<Self, String> {
        let outcome = if f.ok {
            let missing = |what: &str| format!("`ok` is true but `{what}` is missing");
            if f.muscles.is_empty() {
                return Err("`ok` is true but `muscles` is empty".into());
            }
            RunOutcome::Done(RunResults {
                tracking_ok: f.tracking_ok.ok_or_else(|| missing("tracking_ok"))?,
                tracking: f.tracking.ok_or_else(|| missing("tracking"))?,
                distribution: f.distribution.ok_or_else(|| missing("distribution"))?,
                saturated_evaluations: f.saturated_evaluations.ok_or_else(|| missing("saturated_evaluations"))?,
                failed_evaluations: f.failed_evaluations.ok_or_else(|| missing("failed_evaluations"))?,
                muscles: f.muscles,
                loads: f.loads,
            })
        } else {
            RunOutcome::Failed { reason: f.reason.ok_or("`ok` is false but `reason` is missing")? }
        };
        Ok(RunRecord {
            fingerprint: f.fingerprint,
            index: f.index,
            variant: f.variant,
            seed: f.seed,
            outcome,
            wall_time_s: f.wall_time_s,
        })
    }
}

/// A record serialised once and parsed back: reports are built from what the files hold. A
/// run whose numbers JSON cannot hold (NaN in a metric) becomes a failed run.
pub(crate) fn canonical(r: RunRecord) -> (String, RunRecord) {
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

/// Run one job. Never panics: an error of the simulation, and a panic anywhere in the job,
/// are a failed record with the reason.
pub fn run_job(study: &Study, job: &Job) -> RunRecord {
    let clock = Instant::now();
    let v = &study.variants[job.variant];
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut o = study.options.clone();
        o.seed = job.seed;
        // The summary is built as the run goes (no trace in memory, no per-record so_distance).
        let mut summary = crate::report::SummaryBuilder::new(&v.problem, &o);
        let s = crate::sim::simulate_with(&v.problem, &o, &mut summary).map(|run| summary.finish(&v.problem, &run))?;
        Ok::<_, SinewError>(RunOutcome::Done(RunResults {
            tracking_ok: s.tracking.settling_time_s.is_some(),
            saturated_evaluations: s.resolver_stats.saturated,
            failed_evaluations: s.resolver_stats.failed,
            muscles: s
                .muscles
                .iter()
                .map(|m| MuscleValues {
                    name: m.name.clone(),
                    final_activation: m.final_activation,
                    final_force_n: m.final_force_n,
                    final_force_frac: m.final_force_frac,
                    peak_activation: m.peak_activation,
                    effort_share: m.effort_share,
                    final_activation_share: m.final_activation_share,
                })
                .collect(),
            tracking: s.tracking,
            distribution: s.distribution,
            loads: s.loads,
        }))
    }));
    let outcome = match outcome {
        Ok(Ok(done)) => done,
        Ok(Err(e)) => RunOutcome::Failed { reason: e.to_string() },
        Err(p) => RunOutcome::Failed { reason: format!("the job panicked: {}", panic_message(p.as_ref())) },
    };
    RunRecord {
        fingerprint: study.fingerprint.clone(),
        index: job.index,
        variant: v.name.clone(),
        seed: job.seed,
        outcome,
        wall_time_s: clock.elapsed().as_secs_f64(),
    }
}

/// Watches a study run. Every method has a do-nothing default; `()` observes nothing.
///
/// ```
/// use sinew::study::{RunRecord, StudyObserver};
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
}

impl StudyObserver for () {}

/// How to run a study.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// Threads (0 = all available cores).
    pub jobs: usize,
    /// Run only shard `(K, N)`: the jobs with index ≡ K (mod N), `0 ≤ K < N`.
    pub shard: Option<(usize, usize)>,
    /// Where to write results: `runs/` (each job as it finishes), then `study.json`,
    /// `study.csv` and figures — or, for a shard, `study-part-K-of-N.json`. `None`: nothing.
    pub out_dir: Option<PathBuf>,
    /// Reuse `runs/` records whose fingerprint matches instead of running them again
    /// (a damaged `runs/` file of this study is an error naming the file and field).
    pub resume: bool,
    /// Write the PNG figures (full runs only; needs the `plots` feature).
    pub plots: bool,
}

impl RunConfig {
    /// Worker threads used for `n` jobs.
    pub fn threads(&self, n: usize) -> usize {
        let t = if self.jobs == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { self.jobs };
        t.clamp(1, n.max(1))
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig { jobs: 0, shard: None, out_dir: None, resume: false, plots: true }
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
    format!("{:04}-{}-seed-{}.json", job.index, slug(variant), job.seed)
}

/// The record in `path` if it belongs to this study and can be reused; `None` when there is
/// no file or it belongs to another study (fingerprint differs); an error naming the file and
/// field when it is damaged.
fn reusable(study: &Study, header: &super::StudyHeader, job: &Job, path: &Path) -> Result<Option<RunRecord>> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(None) };
    let rec: RunRecord = parse_json(&text, path)?;
    if rec.fingerprint != study.fingerprint {
        return Ok(None);
    }
    let inv = |field: String, reason: String| SinewError::Invalid { path: path.to_path_buf(), field, reason };
    let rec = check_record(header, rec).map_err(|(f, r)| inv(f, r))?;
    if rec.index != job.index {
        return Err(inv("index".into(), format!("is {}, the file name says job {}", rec.index, job.index)));
    }
    Ok(Some(rec))
}

/// Run `study` as configured; see [`RunConfig`]. Failed runs are results, not errors; errors
/// are bad configuration, damaged `runs/` files (with `resume`) and files that cannot be
/// written.
pub fn run_study(study: &Study, cfg: &RunConfig) -> Result<StudyReport> {
    run_study_with(study, cfg, &())
}

/// [`run_study`] reporting each finished job to `observer`.
pub fn run_study_with(study: &Study, cfg: &RunConfig, observer: &dyn StudyObserver) -> Result<StudyReport> {
    let clock = Instant::now();
    let header = study.header();
    let all = study.jobs();
    let mine: Vec<Job> = match cfg.shard {
        None => all,
        Some((k, n)) => {
            if n == 0 || k >= n {
                return Err(SinewError::Invalid {
                    path: study.path.clone(),
                    field: "--shard".into(),
                    reason: format!("need 0 ≤ K < N, got {k}/{n}"),
                });
            }
            all.into_iter().filter(|j| j.index % n == k).collect()
        }
    };
    let runs_dir = cfg.out_dir.as_ref().map(|d| d.join("runs"));
    if let Some(d) = &runs_dir {
        ensure_dir(d)?;
    }
    let path_of = |j: &Job| runs_dir.as_ref().map(|d| d.join(run_file_name(j, &study.variants[j.variant].name)));
    let mut records: Vec<Option<RunRecord>> = vec![None; mine.len()];
    if cfg.resume {
        for (slot, j) in records.iter_mut().zip(&mine) {
            if let Some(p) = path_of(j) {
                *slot = reusable(study, &header, j, &p)?;
            }
        }
    }
    let reused = records.iter().filter(|r| r.is_some()).count();
    let todo: Vec<usize> = (0..mine.len()).filter(|&k| records[k].is_none()).collect();
    let threads = if cfg!(feature = "parallel") { cfg.threads(todo.len()) } else { 1 };
    let finished = AtomicUsize::new(0);
    let one = |k: usize| {
        let j = &mine[k];
        let (text, rec) = canonical(run_job(study, j));
        // Write at once, so that nothing finished is lost if the study stops.
        let w = match path_of(j) {
            Some(p) => write_atomic(&p, (text + "\n").as_bytes()),
            None => Ok(()),
        };
        let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
        observer.job_finished(done, todo.len(), &rec);
        (k, rec, w)
    };
    // With the `parallel` feature the jobs run on a thread pool; without it, one by one.
    #[cfg(feature = "parallel")]
    let fresh: Vec<(usize, RunRecord, Result<()>)> = {
        let pool =
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| SinewError::Infeasible {
                context: format!("study {}", study.definition.name),
                reason: format!("cannot start {threads} worker threads: {e}"),
            })?;
        pool.install(|| {
            use rayon::prelude::*;
            todo.par_iter().map(|&k| one(k)).collect()
        })
    };
    #[cfg(not(feature = "parallel"))]
    let fresh: Vec<(usize, RunRecord, Result<()>)> = todo.iter().map(|&k| one(k)).collect();
    for (k, rec, w) in fresh {
        w?;
        records[k] = Some(rec);
    }
    let records: Vec<RunRecord> = records.into_iter().flatten().collect();
    let wall = clock.elapsed().as_secs_f64();
    if let (Some(dir), Some((k, n))) = (&cfg.out_dir, cfg.shard) {
        let part = PartFile {
            format: PART_FORMAT.to_string(),
            shard: (k, n),
            wall_time_s: wall,
            header: header.clone(),
            jobs: records.clone(),
        };
        let text = serde_json::to_string_pretty(&part).expect("part files serialise");
        write_atomic(&dir.join(part_file_name(k, n)), (text + "\n").as_bytes())?;
    }
    let mut report = aggregate(header, records, wall);
    report.execution = Execution { reused, simulated: todo.len(), threads };
    if let (Some(dir), None) = (&cfg.out_dir, cfg.shard) {
        write_report(dir, &report, cfg.plots)?;
    }
    Ok(report)
}
