//! What-if muscle-weighting studies (method.md §7): "what happens to the load sharing if this
//! muscle is weakened, protected or targeted?"
//!
//! A study is a base problem plus named **variants**; each variant changes per-muscle weights
//! `w` ("avoid"), recruitment terms `c` ("target"), the capacity `F_max` (weakness, injury) or
//! per-muscle limits. Every variant runs once per seed; the report gives per run and per
//! variant (mean over seeds, with the spread) the final activations, forces, effort and
//! activation shares and their change against the baseline variant over the seeds where both
//! completed.
//!
//! One concept per file:
//! * the study file ([`crate::io::study::StudyFile`]: JSON, unknown fields are errors; also
//!   built in code) and its validation (`setup.rs`) → [`Study`]: one [`Problem`](crate::Problem) per variant,
//!   validated once by [`Problem::from_parsed`](crate::Problem::from_parsed), the baseline,
//!   the job list, a fingerprint;
//! * jobs and running (`run.rs`): [`run_job`] gives one [`RunRecord`] (done with results, or
//!   failed with a reason; never a panic); [`run_study`] / [`run_study_with`] run every
//!   variant × seed job in parallel, optionally one shard, writing each record at once, and
//!   report to a [`StudyObserver`];
//! * jobs as data (`job.rs`): [`StudyJob`] (file form [`crate::io::study::JobFile`]) is one job
//!   a worker elsewhere runs without the study ([`run_study_job`]); its record is the study's
//!   own, byte for byte but the wall clock;
//! * records where they are (`store.rs`): a [`RecordStore`] gives records by job index from
//!   memory, a `runs/` folder (`RunsDir`) or a merge's `SpillFile`;
//! * aggregation (`aggregate.rs`): [`summarise`] reads a store one record at a time into the
//!   per-variant report (memory independent of the number of jobs); [`aggregate`] turns records
//!   in memory into the [`StudyReport`] (pure: no simulation, no files);
//! * reports (`report.rs`): a [`StoredReport`] (summary + store) and a [`StudyReport`] (all in
//!   memory) are both a `ReportView`, which the writers take (`ReportJson` is `study.json`);
//! * shards and merge (`shard.rs`): the part file (written from a store, read one job at a
//!   time), [`merge_parts`], and `Merger` / [`merge_records`] for records gathered from
//!   workers;
//! * the shared data (`types.rs`): records, the header, the report;
//! * output ([`crate::output::study`]): the table, the CSV, the figures and `write_report`.
//!
//! **Capacity scaling** by `s` multiplies the muscle's `F_max` in the problem file, so
//! everything that derives from `F_max` follows: the force limits
//! `Φ_min = force_min_frac·F_max`, `Φ_max = force_max_frac·F_max`, the activation estimate
//! `a = (Φ − F_PE)/(F_max f_L g(u))` (twice the activation for the same force at `s = ½`),
//! the parallel element, and the tendon stiffness `k = F_max/(ε L_slack)²` of the normalised
//! Hill model (the tendon still reaches the muscle's `F_max` at strain `ε`).
//!
//! **Jobs** are numbered `variant index × number of seeds + seed index` (variants in order,
//! seeds in order; `"seeds": {"count": N, "first": S}` is S, S+1, …). Shard `K/N` (0-based `K`, as Slurm's `SLURM_ARRAY_TASK_ID` with
//! `--array=0-(N-1)`) runs the jobs whose index ≡ K (mod N).
//!
//! **Determinism**: a job's record is serialised once, when it finishes, and parsed back;
//! `runs/` files and part files hold that text, and every report is built from records read
//! back, so a merged sharded run gives exactly the report of one full run (apart from the
//! wall-clock fields `wall_time_s`). This relies on JSON numbers round-tripping exactly
//! (serde_json's `float_roundtrip`).
//!
//! **Files read back** (study files, part files, `runs/` files) are parsed strictly: unknown
//! fields and text after the JSON value are errors naming the file and the field, and a part
//! or run record that does not fit its study (seeds, variants, baseline, muscles) is rejected
//! naming the field.

mod aggregate;
mod job;
mod report;
mod run;
mod setup;
mod shard;
mod store;
mod types;

pub use aggregate::{aggregate, check_header, check_record, run_change, summarise};
pub use job::{failed_record, run_study_job, run_study_job_until, StudyJob};
pub(crate) use report::{ReportJson, ReportParts, ReportView};
pub use report::{StoredReport, REPORT_RUNS_MAX_JOBS};
pub use run::{
    canonical_record, existing_records, run_file_name, run_job, run_study, run_study_stored, run_study_with,
    write_run_record, RunConfig, StudyObserver,
};
pub use setup::{base_fingerprint, Job, Study, Variant};
pub use shard::{merge_parts, merge_parts_stored, merge_records, parse_shard, part_file_name, PART_FORMAT};
pub use store::RecordStore;
pub use types::{
    MuscleValues, RunOutcome, RunRecord, RunResults, StudyHeader, StudyReport, VariantInfo, VariantReport,
    TAKE_OVER_MAX, TAKE_OVER_MIN_FRAC,
};
pub(crate) use types::{RunChange, Spread, VariantMuscle};
