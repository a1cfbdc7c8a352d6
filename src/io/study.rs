//! Study files (JSON; unknown fields are errors): the definition of a what-if study — its
//! base problem, resolver, seeds and variants (per-muscle weights, recruitment, capacities,
//! limits, loads, and one-parameter grids). The runs layer validates a definition into a
//! study ([`crate::run::study::Study`]).
//!
//! Also the file form of one job of a study ([`JobFile`]): what a worker on another machine
//! with the study's files needs to run it ([`crate::run::study::StudyJob`] is the validated
//! form).

use crate::io::problem::ReferenceSpec;
use crate::model::LimitsPatch;
use crate::qp::QpBackend;
use crate::resolver::ResolverKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Name of the implicit baseline variant (added when no variant is unmodified).
pub const IMPLICIT_BASELINE: &str = "baseline";

/// A study file (JSON). Unknown fields are errors everywhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// Short name (default output folder `out/<name>/`).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The base problem file, relative to the study file.
    pub base: String,
    /// Resolver for every run (default `qp`).
    #[serde(default = "default_resolver")]
    pub resolver: ResolverKind,
    /// Override of the base problem's `resolver.qp.backend` (`clarabel` | `active_set`).
    #[serde(default)]
    pub qp_backend: Option<QpBackend>,
    /// Seeds of the random initial posture (default `[0]`): a list, or `{"count": N,
    /// "first": S}` for the N seeds S, S+1, …; every variant runs once per seed.
    #[serde(default = "default_seeds")]
    pub seeds: Seeds,
    /// Duration (s); default: the base problem's `simulation.t_end_s`.
    #[serde(default)]
    pub t_end_s: Option<f64>,
    /// Step (s); default: the base problem's `simulation.dt_s`.
    #[serde(default)]
    pub dt_s: Option<f64>,
    /// Name of the baseline variant; default: the first unmodified variant (an implicit
    /// `baseline` is added in front when no variant is unmodified).
    #[serde(default)]
    pub baseline: Option<String>,
    /// The variants, in order; a variant with a `grid` expands into one variant per value.
    pub variants: Vec<VariantSpec>,
    /// What each job runs (default `simulate`, the closed loop).
    #[serde(default, skip_serializing_if = "StudyMethod::is_simulate")]
    pub method: StudyMethod,
}

/// What each job of a study runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StudyMethod {
    /// The closed loop (`sinew simulate`), one run per variant and seed.
    #[default]
    Simulate,
    /// Static optimisation along the base problem's motion reference with its metabolic cost
    /// (`sinew static-opt`, Umberger 2010 where the muscles allow it): deterministic, so one
    /// seed is enough.
    StaticOpt,
}

impl StudyMethod {
    /// The default.
    pub(crate) fn is_simulate(&self) -> bool {
        *self == StudyMethod::Simulate
    }
}

fn default_resolver() -> ResolverKind {
    ResolverKind::Qp
}

fn default_seeds() -> Seeds {
    Seeds::List(vec![0])
}

/// Most jobs (variants × seeds) a study may have: its header lists every seed and the
/// runs keep one file per job, so a larger study is refused up front instead of running out
/// of memory or disk.
pub const MAX_STUDY_JOBS: usize = 10_000_000;

/// The seeds of a study: as listed, or `count` consecutive seeds from `first` (a list is
/// written back as a list, so a study file's fingerprint does not depend on this type).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seeds {
    /// The seeds as listed (`[0, 1, 2]`).
    List(Vec<u64>),
    /// `{"count": N, "first": S}`: the seeds S, S+1, …, S+N−1 (`first` defaults to 0).
    Count {
        /// How many seeds.
        count: usize,
        /// The first seed.
        first: u64,
    },
}

impl Seeds {
    /// The seeds in order, or why there are none (the field, relative to `seeds`, and the
    /// reason): an empty list, a count of 0 or above [`MAX_STUDY_JOBS`], or seeds past 2⁶⁴−1.
    pub(crate) fn expand(&self) -> Result<Vec<u64>, crate::error::FieldError> {
        use crate::error::FieldError;
        match self {
            Seeds::List(v) if v.is_empty() => Err(FieldError::new("", "give at least one seed")),
            Seeds::List(v) => Ok(v.clone()),
            Seeds::Count { count: 0, .. } => Err(FieldError::new("count", "give at least one seed")),
            Seeds::Count { count, .. } if *count > MAX_STUDY_JOBS => {
                Err(FieldError::new("count", format!("at most {MAX_STUDY_JOBS} seeds, got {count}")))
            }
            Seeds::Count { count, first } => match first.checked_add(*count as u64 - 1) {
                Some(_) => Ok((0..*count as u64).map(|k| first + k).collect()),
                None => Err(FieldError::new("first", format!("{first} + {count} seeds passes 2^64 − 1"))),
            },
        }
    }
}

impl From<Vec<u64>> for Seeds {
    fn from(v: Vec<u64>) -> Self {
        Seeds::List(v)
    }
}

impl Serialize for Seeds {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        match self {
            Seeds::List(v) => v.serialize(s),
            Seeds::Count { count, first } => {
                let mut m = s.serialize_struct("Seeds", 2)?;
                m.serialize_field("count", count)?;
                m.serialize_field("first", first)?;
                m.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Seeds;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(r#"a list of seeds ([0, 1, 2]) or {"count": N, "first": S}"#)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Seeds, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<u64>()? {
                    v.push(x);
                }
                Ok(Seeds::List(v))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Seeds, A::Error> {
                use serde::de::Error;
                let (mut count, mut first) = (None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "count" if count.is_none() => count = Some(map.next_value::<usize>()?),
                        "first" if first.is_none() => first = Some(map.next_value::<u64>()?),
                        "count" | "first" => return Err(A::Error::duplicate_field("count or first")),
                        other => return Err(A::Error::unknown_field(other, &["count", "first"])),
                    }
                }
                let count = count.ok_or_else(|| A::Error::missing_field("count"))?;
                Ok(Seeds::Count { count, first: first.unwrap_or(0) })
            }
        }
        d.deserialize_any(V)
    }
}

impl Default for StudyFile {
    fn default() -> Self {
        StudyFile {
            name: String::new(),
            description: String::new(),
            base: String::new(),
            resolver: default_resolver(),
            qp_backend: None,
            seeds: default_seeds(),
            t_end_s: None,
            dt_s: None,
            baseline: None,
            variants: Vec::new(),
            method: StudyMethod::Simulate,
        }
    }
}

/// One variant: any combination of per-muscle changes (keys are muscle names, or `*` for
/// every muscle). With a `grid` it expands into one variant per grid value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    /// Name (required unless `grid` is given; grid variants are named `MUSCLE parameter=value`,
    /// prefixed by `name: ` when a name is given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Weights `w > 0` ("avoid this muscle"); replace the base problem's.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub weights: BTreeMap<String, f64>,
    /// Recruitment terms `c ≥ 0` ("recruit this muscle", QP only); replace the base problem's.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub recruitment: BTreeMap<String, f64>,
    /// Capacity scaling `0 < s ≤ 1` of `F_max` (weakness or injury).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub capacity: BTreeMap<String, f64>,
    /// Per-muscle activation, force and rate limits; they become the variant problem's
    /// `resolver.muscle_limits` entries (fields left out keep the base problem's value).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub limits: BTreeMap<String, LimitsPatch>,
    /// Sweep one parameter of one muscle over a list of values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<GridSpec>,
    /// External loads: each replaces the base problem's load of the same name, or is added
    /// (e.g. a `gravity_assist` with another `fraction`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub loads: Vec<crate::io::loads::LoadSpec>,
}

impl VariantSpec {
    /// An unmodified variant called `name` (add changes with the builder methods).
    pub fn new(name: &str) -> Self {
        VariantSpec { name: Some(name.to_string()), ..Default::default() }
    }
    /// Set the weight of `muscle`.
    pub fn weight(mut self, muscle: &str, w: f64) -> Self {
        self.weights.insert(muscle.to_string(), w);
        self
    }
    /// Set the recruitment term of `muscle`.
    pub fn recruit(mut self, muscle: &str, c: f64) -> Self {
        self.recruitment.insert(muscle.to_string(), c);
        self
    }
    /// Scale the capacity `F_max` of `muscle` by `s`.
    pub fn capacity(mut self, muscle: &str, s: f64) -> Self {
        self.capacity.insert(muscle.to_string(), s);
        self
    }
    /// Override limits of `muscle`.
    pub fn limits(mut self, muscle: &str, l: LimitsPatch) -> Self {
        self.limits.insert(muscle.to_string(), l);
        self
    }
    /// Whether the variant changes nothing (no name or grid counted).
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
            && self.recruitment.is_empty()
            && self.capacity.is_empty()
            && self.limits.is_empty()
            && self.loads.is_empty()
    }
    /// Sweep `parameter` of `muscle` over `values`.
    pub fn grid(mut self, muscle: &str, parameter: GridParameter, values: &[f64]) -> Self {
        self.grid = Some(GridSpec { muscle: muscle.to_string(), parameter, values: values.to_vec() });
        self
    }
}

/// A one-parameter sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// The muscle (or `*` for every muscle).
    pub muscle: String,
    /// The swept parameter.
    pub parameter: GridParameter,
    /// The values, one variant each.
    pub values: Vec<f64>,
}

/// What a grid sweeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GridParameter {
    /// Weight `w`.
    Weight,
    /// Recruitment term `c`.
    Recruitment,
    /// Capacity scaling `s` of `F_max`.
    Capacity,
    /// Minimum activation.
    AMin,
    /// Maximum activation.
    AMax,
    /// `Φ_min / F_max`.
    ForceMinFrac,
    /// `Φ_max / F_max`.
    ForceMaxFrac,
    /// Maximum lengthening rate (`L_opt`/s).
    LengtheningMaxPerLOpt,
}

/// The limit parameters, in the order of [`LimitsPatch`]'s fields.
const LIMIT_PARAMETERS: [GridParameter; 5] = [
    GridParameter::AMin,
    GridParameter::AMax,
    GridParameter::ForceMinFrac,
    GridParameter::ForceMaxFrac,
    GridParameter::LengtheningMaxPerLOpt,
];

impl GridParameter {
    /// The name as in study files.
    pub fn name(self) -> &'static str {
        match self {
            GridParameter::Weight => "weight",
            GridParameter::Recruitment => "recruitment",
            GridParameter::Capacity => "capacity",
            GridParameter::AMin => "a_min",
            GridParameter::AMax => "a_max",
            GridParameter::ForceMinFrac => "force_min_frac",
            GridParameter::ForceMaxFrac => "force_max_frac",
            GridParameter::LengtheningMaxPerLOpt => "lengthening_max_per_l_opt",
        }
    }

    /// The field of a limits patch this parameter sets (`None` for weight, recruitment and
    /// capacity).
    pub(crate) fn limit_field(self, p: &mut LimitsPatch) -> Option<&mut Option<f64>> {
        match self {
            GridParameter::AMin => Some(&mut p.a_min),
            GridParameter::AMax => Some(&mut p.a_max),
            GridParameter::ForceMinFrac => Some(&mut p.force_min_frac),
            GridParameter::ForceMaxFrac => Some(&mut p.force_max_frac),
            GridParameter::LengtheningMaxPerLOpt => Some(&mut p.lengthening_max_per_l_opt),
            _ => None,
        }
    }
}

/// The values a limits patch sets, as (parameter, value), in field order.
pub(crate) fn patch_values(p: &LimitsPatch) -> Vec<(GridParameter, f64)> {
    let mut p = p.clone();
    LIMIT_PARAMETERS.iter().filter_map(|&q| q.limit_field(&mut p).and_then(|v| v.map(|x| (q, x)))).collect()
}

/// One point of a grid sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// Which sweep (index of the grid among the study's grids).
    pub sweep: usize,
    /// The muscle (or `*`).
    pub muscle: String,
    /// The swept parameter.
    pub parameter: GridParameter,
    /// The value of this variant.
    pub value: f64,
}

/// The `format` of job files.
pub const JOB_FORMAT: &str = "sinew-study-job";

/// The settings a study applies to its base problem before any variant: the resolver, the
/// QP back end, duration and step (the study file's fields of the same names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyRunSettings {
    /// Resolver of every run.
    pub resolver: ResolverKind,
    /// Override of the base problem's `resolver.qp.backend`.
    #[serde(default)]
    pub qp_backend: Option<QpBackend>,
    /// Duration (s); `None`: the base problem's.
    #[serde(default)]
    pub t_end_s: Option<f64>,
    /// Step (s); `None`: the base problem's.
    #[serde(default)]
    pub dt_s: Option<f64>,
    /// What the job runs.
    #[serde(default, skip_serializing_if = "StudyMethod::is_simulate")]
    pub method: StudyMethod,
}

impl StudyFile {
    /// The settings this study applies to its base problem.
    pub(crate) fn run_settings(&self) -> StudyRunSettings {
        StudyRunSettings {
            resolver: self.resolver,
            qp_backend: self.qp_backend,
            t_end_s: self.t_end_s,
            dt_s: self.dt_s,
            method: self.method,
        }
    }
}

/// One job of a study as a file (JSON; unknown fields are errors): the variant as a patch of
/// the base problem, the seed, and the fingerprints that tie it to its study. A worker with
/// the same files runs it; it checks the base problem it reads against `base_fingerprint`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobFile {
    /// Always [`JOB_FORMAT`].
    pub format: String,
    /// Name of the study.
    pub study: String,
    /// Fingerprint of the study (its records carry it).
    pub fingerprint: String,
    /// Job index (`variant × number of seeds + seed position`).
    pub index: usize,
    /// Variant name.
    pub variant: String,
    /// Seed of the random initial posture.
    pub seed: u64,
    /// The base problem file (absolute path).
    pub base: PathBuf,
    /// The base problem's reference when the study replaced it (`sinew study --motion`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceSpec>,
    /// Fingerprint of the base problem's file form (with `reference`), the bytes of every file
    /// it reads and the sinew version.
    pub base_fingerprint: String,
    /// What the study sets on the base problem.
    pub run: StudyRunSettings,
    /// The variant's changes, muscle by muscle (no `*`, no grid, no name).
    pub patch: VariantSpec,
}
