//! Study files (JSON; unknown fields are errors): the definition of a what-if study — its
//! base problem, resolver, seeds and variants (per-muscle weights, recruitment, capacities,
//! limits, loads, and one-parameter grids). The runs layer validates a definition into a
//! study ([`crate::run::study::Study`]).

use crate::model::LimitsPatch;
use crate::qp::QpBackend;
use crate::resolver::ResolverKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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
    /// Seeds of the random initial posture (default `[0]`); every variant runs once per seed.
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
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
}

fn default_resolver() -> ResolverKind {
    ResolverKind::Qp
}

fn default_seeds() -> Vec<u64> {
    vec![0]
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
