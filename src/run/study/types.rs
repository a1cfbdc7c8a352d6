//! The study's shared data: run records (one per job, as `runs/` and part files hold them),
//! the study header every record is checked against, and the report the records aggregate
//! into. The other study files import these; none imports another's types.

use crate::io::study::GridPoint;
use crate::qp::QpBackend;
use crate::report::{Distribution, Tracking};
use crate::resolver::ResolverKind;
use serde::{Deserialize, Serialize};

/// Non-finite numbers are written as `null` and read back as NaN (JSON has no NaN).
pub(crate) mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};
    pub(crate) fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_none()
        }
    }
    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// The final state of one muscle: in one run, or (in a `RunChange` and as a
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
    /// Along a motion: the mean over the run's records of `a_i / Σ_j a_j` (activations below
    /// 0 counted as 0, as for the final share; fraction of 1). Absent for a posture target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_activation_share: Option<f64>,
    /// Along a motion: the largest `a_i / Σ_j a_j` over the run's records.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_activation_share: Option<f64>,
    /// A static-optimisation study: the time-averaged activation over the motion's frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_activation: Option<f64>,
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
            mean_activation_share: self.mean_activation_share.zip(other.mean_activation_share).map(|(a, b)| a - b),
            peak_activation_share: self.peak_activation_share.zip(other.peak_activation_share).map(|(a, b)| a - b),
            mean_activation: self.mean_activation.zip(other.mean_activation).map(|(a, b)| a - b),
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
    /// Per external load: work, peak forces ([`crate::report::loads::LoadSummary`]; empty without).
    pub loads: Vec<crate::report::loads::LoadSummary>,
    /// The actuators' report (peak, RMS, share of the generalized forces, residual/reserve
    /// verdicts; `None` without actuators).
    pub actuators: Option<crate::report::actuators::ActuatorReport>,
    /// The metabolic cost along the motion (a static-optimisation study; `None` otherwise).
    pub metabolics: Option<crate::report::metabolics::MetabolicsSummary>,
}

/// How a run ended.
// One record per job, never in a hot loop: the completed variant's size does not matter.
#[allow(clippy::large_enum_variant)]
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
    loads: Vec<crate::report::loads::LoadSummary>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    actuators: Option<crate::report::actuators::ActuatorReport>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    metabolics: Option<crate::report::metabolics::MetabolicsSummary>,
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
            actuators: None,
            metabolics: None,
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
                f.actuators = d.actuators;
                f.metabolics = d.metabolics;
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
                actuators: f.actuators,
                metabolics: f.metabolics,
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

/// How many muscles the "takes over" column names at most.
pub const TAKE_OVER_MAX: usize = 3;
/// A muscle is named as taking over only if its force rise is at least this fraction of the
/// largest rise.
pub const TAKE_OVER_MIN_FRAC: f64 = 0.1;

/// What reports and partial results record about the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyHeader {
    /// Study name.
    pub study: String,
    /// Study description.
    pub description: String,
    /// Fingerprint of the definition, base problem and its input files.
    pub fingerprint: String,
    /// Base problem name.
    pub problem: String,
    /// Base problem file as written in the study.
    pub base: String,
    /// Resolver.
    pub resolver: ResolverKind,
    /// QP back end (used when the resolver is `qp`).
    pub qp_backend: QpBackend,
    /// Duration (s).
    pub t_end_s: f64,
    /// Step (s).
    pub dt_s: f64,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Muscle names (file order).
    pub muscles: Vec<String>,
    /// Name of the baseline variant.
    pub baseline: String,
    /// The variants in job order.
    pub variants: Vec<VariantInfo>,
    /// Number of jobs (variants × seeds).
    pub total_jobs: usize,
}

/// A variant as recorded in reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantInfo {
    /// Name.
    pub name: String,
    /// Changes in words.
    pub changes: Vec<String>,
    /// Muscles whose settings differ from the base problem's.
    pub modified_muscles: Vec<String>,
    /// The implicit baseline.
    pub implicit: bool,
    /// Grid point, for grid variants.
    pub grid: Option<GridPoint>,
}

/// Mean, minimum and maximum of one quantity over seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    #[serde(with = "nan_as_null")]
    pub mean: f64,
    /// Smallest value.
    #[serde(with = "nan_as_null")]
    pub min: f64,
    /// Largest value.
    #[serde(with = "nan_as_null")]
    pub max: f64,
    /// Number of seeds.
    pub n: usize,
}

impl Spread {
    /// Of `values` (`None` when empty).
    pub fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        Some(Spread {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            n: values.len(),
        })
    }
}

/// One muscle of one variant, over seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantMuscle {
    /// Name.
    pub name: String,
    /// Mean final activation over the seeds that completed.
    #[serde(with = "nan_as_null")]
    pub final_activation: f64,
    /// Mean final force (N) over the seeds that completed.
    #[serde(with = "nan_as_null")]
    pub final_force_n: f64,
    /// Mean final force / F_max over the seeds that completed.
    #[serde(with = "nan_as_null")]
    pub final_force_frac: f64,
    /// Mean effort share over the seeds that completed.
    #[serde(with = "nan_as_null")]
    pub effort_share: f64,
    /// Mean final activation share over the seeds that completed.
    #[serde(with = "nan_as_null")]
    pub final_activation_share: f64,
    /// Final activation share over the seeds that completed: mean and min–max.
    pub share: Spread,
    /// Final activation share over the compared seeds (where this variant and the baseline
    /// both completed); `None` when there is none.
    pub compared_share: Option<Spread>,
    /// Change against the baseline: mean of the per-seed changes over the compared seeds
    /// (`None` when there is none).
    pub delta: Option<MuscleValues>,
    /// Along a motion: the share over the motion, per seed that completed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_share: Option<MotionShare>,
    /// A static-optimisation study: the mean over the seeds of the time-averaged activation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_activation: Option<f64>,
}

/// A muscle's activation share along a motion, over the seeds that completed: each run's mean
/// and peak over its records ([`MuscleValues::mean_activation_share`],
/// [`MuscleValues::peak_activation_share`]), their mean and min–max over seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionShare {
    /// The runs' mean shares over the motion.
    pub mean: Spread,
    /// The runs' peak shares over the motion.
    pub peak: Spread,
}

/// A muscle that takes over load: its rise in mean final force against the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeOver {
    /// Muscle.
    pub muscle: String,
    /// Δ final force (N), > 0.
    pub delta_force_n: f64,
}

/// One variant aggregated over seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantReport {
    /// Name.
    pub name: String,
    /// Changes in words.
    pub changes: Vec<String>,
    /// The baseline.
    pub is_baseline: bool,
    /// Grid point.
    pub grid: Option<GridPoint>,
    /// Runs of this variant present in the report.
    pub runs: usize,
    /// Runs that completed.
    pub ok: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Runs that settled within 1°.
    pub tracking_ok: usize,
    /// `seed N: reason` of each failed run.
    pub failures: Vec<String>,
    /// Seeds where this variant and the baseline both completed (the baseline: its completed
    /// seeds); comparisons are over these.
    pub compared_seeds: Vec<u64>,
    /// Per muscle (study order; empty when no run completed).
    pub muscles: Vec<VariantMuscle>,
    /// The muscles with the largest rise in final force against the baseline.
    pub takes_over: Vec<TakeOver>,
    /// A static-optimisation study: the time-averaged whole-body metabolic power (W), mean
    /// over the seeds that completed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metabolic_w: Option<f64>,
    /// Its change against the baseline (W), mean over the compared seeds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metabolic_change_w: Option<f64>,
    /// That change in percent of the baseline's power.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metabolic_change_pct: Option<f64>,
}

/// The change of one run against the baseline run with the same seed (both completed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunChange {
    /// Job index.
    pub index: usize,
    /// Variant.
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// Per muscle (study order): this run's values minus the baseline run's.
    pub muscles: Vec<MuscleValues>,
}

/// How a report's runs were obtained (not serialised; not part of the results).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Execution {
    /// Runs taken from `runs/` files (`--resume`).
    pub reused: usize,
    /// Runs simulated.
    pub simulated: usize,
    /// Worker threads used.
    pub threads: usize,
}

/// The report of a study (`study.json`; serialised as `ReportJson`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct StudyReport {
    /// The study.
    pub study: StudyHeader,
    /// Every job of the study is present.
    pub complete: bool,
    /// Jobs not in this report (other shards).
    pub missing_jobs: Vec<usize>,
    /// Per variant, aggregated over seeds.
    pub variants: Vec<VariantReport>,
    /// Per run, in job order: the records as in `runs/` (`study.json` lists them up to
    /// [`super::REPORT_RUNS_MAX_JOBS`] jobs).
    #[serde(default)]
    pub runs: Vec<RunRecord>,
    /// Per completed run whose baseline run (same seed) completed: the change per muscle.
    #[serde(default)]
    pub run_changes: Vec<RunChange>,
    /// Wall time of the study (s; for a merge the longest part) — a wall-clock field.
    pub wall_time_s: f64,
    /// How the runs were obtained (reused or simulated).
    #[serde(skip)]
    pub execution: Execution,
}

impl StudyReport {
    /// Number of runs that failed.
    pub fn failed_runs(&self) -> usize {
        self.runs.iter().filter(|r| !r.ok()).count()
    }
    /// The variant called `name`.
    pub fn variant(&self, name: &str) -> Option<&VariantReport> {
        self.variants.iter().find(|v| v.name == name)
    }
    /// The run of `variant` with `seed`.
    pub fn run(&self, variant: &str, seed: u64) -> Option<&RunRecord> {
        self.runs.iter().find(|r| r.variant == variant && r.seed == seed)
    }
    /// The change of the run of `variant` with `seed` against the baseline's run.
    pub fn run_change(&self, variant: &str, seed: u64) -> Option<&RunChange> {
        self.run_changes.iter().find(|r| r.variant == variant && r.seed == seed)
    }
    /// A copy with every wall-clock field set to zero and no `Execution` counts (to compare
    /// the results of two reports).
    pub fn without_wall_clock(&self) -> StudyReport {
        let mut r = self.clone();
        r.wall_time_s = 0.0;
        r.execution = Execution::default();
        for run in &mut r.runs {
            run.wall_time_s = 0.0;
        }
        r
    }
}
