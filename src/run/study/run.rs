//! Jobs and running: the [`RunRecord`] of one job (its `runs/` file), [`run_job`],
//! [`run_study`] with its observer, shards and `--resume`.

use super::aggregate::{aggregate, check_record};
use super::setup::{Job, Study};
use super::shard::{part_file_name, PartFile, PART_FORMAT};
use super::types::{Execution, MuscleValues, RunOutcome, RunRecord, RunResults, StudyHeader, StudyReport};
use crate::error::{Result, SinewError};
use crate::io::atomic::{ensure_dir, write_atomic};
use crate::io::parse_json;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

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
        let s = crate::run::simulate::simulate_with(&v.problem, &o, &mut summary)
            .map(|run| summary.finish(&v.problem, &run))?;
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
    format!("{:04}-{}-seed-{}.json", job.index, slug(variant), job.seed)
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
    Ok(report)
}
