//! What-if muscle-weighting studies (method.md §7): "what happens to the load sharing if this
//! muscle is weakened, protected or targeted?"
//!
//! A study is a base problem plus named **variants**; each variant changes per-muscle weights
//! `w` ("avoid"), recruitment terms `c` ("target"), the capacity `F_max` (weakness, injury) or
//! per-muscle limits. Every variant runs once per seed; the report gives per run and per
//! variant (mean over seeds) the final activations, forces, effort and activation shares and
//! their change against the baseline variant (same seed).
//!
//! * [`StudyFile`]: the definition (JSON, unknown fields are errors) — also built in code.
//! * [`Study`]: the validated study: one [`Problem`] per variant, the baseline, a fingerprint.
//! * [`run_study`]: runs every variant × seed job (in parallel, optionally one shard of the
//!   job list), writing each finished job's result at once, and returns a [`StudyReport`].
//! * [`merge_parts`]: joins the partial results of sharded runs into the report one full run
//!   gives.
//!
//! **Capacity scaling** by `s` multiplies the muscle's `F_max` in the problem file and
//! re-validates it, so everything that derives from `F_max` follows: the force limits
//! `Φ_min = force_min_frac·F_max`, `Φ_max = force_max_frac·F_max`, the activation estimate
//! `a = (Φ − F_PE)/(F_max f_L g(u))` (twice the activation for the same force at `s = ½`),
//! the parallel element, and the tendon stiffness `k = F_max/(ε L_slack)²` of the normalised
//! Hill model (the tendon still reaches the muscle's `F_max` at strain `ε`).
//!
//! **Jobs** are numbered `variant index × number of seeds + seed index` (variants in order,
//! seeds in order). Shard `K/N` (0-based `K`, as Slurm's `SLURM_ARRAY_TASK_ID` with
//! `--array=0-(N-1)`) runs the jobs whose index ≡ K (mod N).
//!
//! **Determinism**: a job's result is serialised once, when it finishes; that text is what
//! `runs/` files and partial results hold, and every report is built from that text parsed
//! back, so a merged sharded run gives exactly the report of one full run (apart from the
//! wall-clock fields `wall_time_s`).

use crate::error::{Result, SinewError};
use crate::output::{ensure_dir, write_atomic, write_json};
use crate::plot::{grouped_bars, line_panels, LineStyle, Panel, PlotError, Series};
use crate::problem::{parse_json, read_text, Problem};
use crate::progress::Progress;
use crate::report::{summarise, Distribution, Tracking};
use crate::resolver::qp::QpBackend;
use crate::resolver::ResolverKind;
use crate::sim::{simulate, SimOptions};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// Key that applies a per-muscle setting to every muscle (named keys override it).
pub const ALL_MUSCLES: &str = "*";
/// Name of the implicit baseline variant (added when no variant is unmodified).
pub const IMPLICIT_BASELINE: &str = "baseline";
/// How many muscles the "takes over" column names at most.
pub const TAKE_OVER_MAX: usize = 3;
/// A muscle is named as taking over only if its force rise is at least this fraction of the
/// largest rise.
pub const TAKE_OVER_MIN_FRAC: f64 = 0.1;

// ---------------------------------------------------------------------------------------------
// The definition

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
    /// Per-muscle activation, force and rate limits (override the base problem's global ones).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub limits: BTreeMap<String, LimitsOverride>,
    /// Sweep one parameter of one muscle over a list of values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<GridSpec>,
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
    pub fn limits(mut self, muscle: &str, l: LimitsOverride) -> Self {
        self.limits.insert(muscle.to_string(), l);
        self
    }
    /// Sweep `parameter` of `muscle` over `values`.
    pub fn grid(mut self, muscle: &str, parameter: GridParameter, values: &[f64]) -> Self {
        self.grid = Some(GridSpec { muscle: muscle.to_string(), parameter, values: values.to_vec() });
        self
    }
}

/// Per-muscle limits; fields left out keep the base problem's value (same rules as the problem
/// file's `resolver.limits`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsOverride {
    /// Minimum activation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_min: Option<f64>,
    /// Maximum activation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a_max: Option<f64>,
    /// `Φ_min / F_max`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_min_frac: Option<f64>,
    /// `Φ_max / F_max`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_max_frac: Option<f64>,
    /// Maximum lengthening rate in `L_opt` per second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lengthening_max_per_l_opt: Option<f64>,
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
}

// ---------------------------------------------------------------------------------------------
// The validated study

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

/// A validated variant.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Unique name.
    pub name: String,
    /// The base problem with the changes applied, validated.
    pub problem: Problem,
    /// The changes in words (e.g. `SUPSP capacity ×0.4`).
    pub changes: Vec<String>,
    /// Muscles (file order) whose settings differ from the base problem's.
    pub modified_muscles: Vec<usize>,
    /// The implicit baseline added by the study.
    pub implicit: bool,
    /// The grid point, for grid variants.
    pub grid: Option<GridPoint>,
}

impl Variant {
    /// Whether the variant's settings equal the base problem's.
    pub fn is_modified(&self) -> bool {
        !self.modified_muscles.is_empty()
    }
}

/// A validated study.
#[derive(Clone, Debug)]
pub struct Study {
    /// The study file (`<memory>` when built in code); names it in errors.
    pub path: PathBuf,
    /// The definition.
    pub definition: StudyFile,
    /// The base problem (with the study's resolver, QP back end, duration and step).
    pub base: Problem,
    /// Expanded variants, in job order.
    pub variants: Vec<Variant>,
    /// Index of the baseline variant.
    pub baseline: usize,
    /// Fingerprint of the definition and the base problem (16 hex digits).
    pub fingerprint: String,
    /// Options of every run (the seed is set per job).
    pub options: SimOptions,
}

/// One job of a study: a variant and a seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Job {
    /// Index in the job list.
    pub index: usize,
    /// Variant index.
    pub variant: usize,
    /// The seed.
    pub seed: u64,
}

struct Cx<'a> {
    path: &'a Path,
}

impl Cx<'_> {
    fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> SinewError {
        SinewError::Invalid { path: self.path.to_path_buf(), field: field.into(), reason: reason.into() }
    }
}

/// Per-muscle changes of one expanded variant, by muscle index.
#[derive(Default, Clone)]
struct Changes {
    weights: BTreeMap<usize, f64>,
    recruitment: BTreeMap<usize, f64>,
    capacity: BTreeMap<usize, f64>,
    /// Per muscle: (field name, value, field path for errors).
    limits: BTreeMap<usize, Vec<(GridParameter, f64, String)>>,
}

fn check_value(cx: &Cx, field: &str, param: GridParameter, x: f64) -> Result<()> {
    let ok = match param {
        GridParameter::Weight => x.is_finite() && x > 0.0,
        GridParameter::Recruitment => x.is_finite() && x >= 0.0,
        GridParameter::Capacity => x.is_finite() && x > 0.0 && x <= 1.0,
        GridParameter::AMin | GridParameter::AMax | GridParameter::ForceMinFrac | GridParameter::ForceMaxFrac => {
            x.is_finite() && x >= 0.0
        }
        GridParameter::LengtheningMaxPerLOpt => x.is_finite() && x > 0.0,
    };
    if ok {
        return Ok(());
    }
    let rule = match param {
        GridParameter::Weight => "weights must be positive and finite",
        GridParameter::Recruitment => "recruitment terms must be finite and ≥ 0",
        GridParameter::Capacity => "capacity scaling must be in (0, 1]",
        GridParameter::LengtheningMaxPerLOpt => "must be positive and finite",
        _ => "must be finite and ≥ 0",
    };
    Err(cx.err(field, format!("{rule}, got {x}")))
}

/// Muscle indices a key names (`*` = all), or an error naming the field.
fn muscles_of(cx: &Cx, p: &Problem, field: &str, name: &str) -> Result<Vec<usize>> {
    if name == ALL_MUSCLES {
        return Ok((0..p.model.n_muscles()).collect());
    }
    match p.model.muscle_index(name) {
        Some(i) => Ok(vec![i]),
        None => Err(cx.err(
            field,
            format!(
                "unknown muscle `{name}` (known: {}, or `*` for all)",
                p.model.muscles.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        )),
    }
}

/// Insert per-muscle values: `*` first, then named keys (which override it).
fn collect_map(
    cx: &Cx,
    p: &Problem,
    field: &str,
    param: GridParameter,
    map: &BTreeMap<String, f64>,
    into: &mut BTreeMap<usize, f64>,
) -> Result<()> {
    let ordered = map.iter().filter(|(k, _)| *k == ALL_MUSCLES).chain(map.iter().filter(|(k, _)| *k != ALL_MUSCLES));
    for (name, &x) in ordered {
        let f = format!("{field}.{name}");
        check_value(cx, &f, param, x)?;
        for i in muscles_of(cx, p, &f, name)? {
            into.insert(i, x);
        }
    }
    Ok(())
}

fn fmt_value(x: f64) -> String {
    format!("{x}")
}

impl Study {
    /// Load and validate a study file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Study> {
        let path = path.as_ref();
        let text = read_text(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parse and validate study JSON; `path` names it in errors and anchors the base problem.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Study> {
        let def: StudyFile = parse_json(text, path)?;
        Self::new(def, path)
    }

    /// Validate a definition built in code. `path` names it in errors; the base problem is
    /// found relative to `path`'s folder (the working directory for e.g. `<memory>`).
    pub fn new(def: StudyFile, path: &Path) -> Result<Study> {
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let base_path = dir.join(&def.base);
        if def.base.trim().is_empty() {
            return Err(Cx { path }.err("base", "name the base problem file"));
        }
        let base = Problem::from_file(&base_path).map_err(|e| match e {
            SinewError::Io { .. } => Cx { path }.err("base", format!("cannot load the base problem: {e}")),
            other => other,
        })?;
        Self::with_base(def, base, path)
    }

    /// Validate a definition against an already loaded base problem (`def.base` is then only
    /// recorded).
    pub fn with_base(def: StudyFile, base: Problem, path: &Path) -> Result<Study> {
        let cx = Cx { path };
        if def.name.trim().is_empty() {
            return Err(cx.err("name", "must not be empty"));
        }
        if def.seeds.is_empty() {
            return Err(cx.err("seeds", "give at least one seed"));
        }
        for (k, s) in def.seeds.iter().enumerate() {
            if def.seeds[..k].contains(s) {
                return Err(cx.err(format!("seeds[{k}]"), format!("duplicate seed {s}")));
            }
        }
        if def.variants.is_empty() {
            return Err(cx.err("variants", "give at least one variant"));
        }
        // The base problem with the study's run settings, re-validated.
        let fingerprint = fingerprint(&def, &base);
        let mut file = base.file.clone();
        if let Some(b) = def.qp_backend {
            file.resolver.qp.backend = b;
        }
        file.resolver.kind = def.resolver;
        for (field, v) in [("t_end_s", def.t_end_s), ("dt_s", def.dt_s)] {
            if let Some(x) = v {
                if !(x.is_finite() && x > 0.0) {
                    return Err(cx.err(field, format!("must be positive and finite, got {x}")));
                }
            }
        }
        file.simulation.t_end_s = def.t_end_s.unwrap_or(file.simulation.t_end_s);
        file.simulation.dt_s = def.dt_s.unwrap_or(file.simulation.dt_s);
        if file.simulation.dt_s > file.simulation.t_end_s {
            return Err(cx.err(
                "dt_s",
                format!(
                    "must not exceed t_end_s (dt_s = {}, t_end_s = {})",
                    file.simulation.dt_s, file.simulation.t_end_s
                ),
            ));
        }
        let base = Problem::from_parsed(file, &base.path)?;
        let mut options = SimOptions::from_problem(&base);
        options.resolver = def.resolver;

        // Expand and validate the variants.
        let mut variants = Vec::new();
        let mut sweeps = 0;
        for (vi, spec) in def.variants.iter().enumerate() {
            let f = format!("variants[{vi}]");
            let mut common = Changes::default();
            collect_map(
                &cx,
                &base,
                &format!("{f}.weights"),
                GridParameter::Weight,
                &spec.weights,
                &mut common.weights,
            )?;
            collect_map(
                &cx,
                &base,
                &format!("{f}.recruitment"),
                GridParameter::Recruitment,
                &spec.recruitment,
                &mut common.recruitment,
            )?;
            collect_map(
                &cx,
                &base,
                &format!("{f}.capacity"),
                GridParameter::Capacity,
                &spec.capacity,
                &mut common.capacity,
            )?;
            let ordered = spec
                .limits
                .iter()
                .filter(|(k, _)| *k == ALL_MUSCLES)
                .chain(spec.limits.iter().filter(|(k, _)| *k != ALL_MUSCLES));
            for (name, lo) in ordered {
                let lf = format!("{f}.limits.{name}");
                let fields = [
                    (GridParameter::AMin, lo.a_min),
                    (GridParameter::AMax, lo.a_max),
                    (GridParameter::ForceMinFrac, lo.force_min_frac),
                    (GridParameter::ForceMaxFrac, lo.force_max_frac),
                    (GridParameter::LengtheningMaxPerLOpt, lo.lengthening_max_per_l_opt),
                ];
                if fields.iter().all(|(_, v)| v.is_none()) {
                    return Err(cx.err(
                        &lf,
                        "set at least one of a_min, a_max, force_min_frac, force_max_frac, lengthening_max_per_l_opt",
                    ));
                }
                let idx = muscles_of(&cx, &base, &lf, name)?;
                for (param, v) in fields {
                    if let Some(x) = v {
                        let ff = format!("{lf}.{}", param.name());
                        check_value(&cx, &ff, param, x)?;
                        for &i in &idx {
                            let e = common.limits.entry(i).or_default();
                            e.retain(|(p, _, _)| *p != param);
                            e.push((param, x, ff.clone()));
                        }
                    }
                }
            }
            match &spec.grid {
                None => {
                    let name = match &spec.name {
                        Some(n) => n.clone(),
                        None => return Err(cx.err(format!("{f}.name"), "a variant without a grid needs a name")),
                    };
                    variants.push(build_variant(&cx, &base, name, &f, &common, None)?);
                }
                Some(g) => {
                    let gf = format!("{f}.grid");
                    if g.values.is_empty() {
                        return Err(cx.err(format!("{gf}.values"), "give at least one value"));
                    }
                    let idx = muscles_of(&cx, &base, &format!("{gf}.muscle"), &g.muscle)?;
                    let also_set = match g.parameter {
                        GridParameter::Weight => spec.weights.contains_key(&g.muscle),
                        GridParameter::Recruitment => spec.recruitment.contains_key(&g.muscle),
                        GridParameter::Capacity => spec.capacity.contains_key(&g.muscle),
                        p => spec.limits.get(&g.muscle).is_some_and(|l| {
                            [
                                (GridParameter::AMin, l.a_min),
                                (GridParameter::AMax, l.a_max),
                                (GridParameter::ForceMinFrac, l.force_min_frac),
                                (GridParameter::ForceMaxFrac, l.force_max_frac),
                                (GridParameter::LengtheningMaxPerLOpt, l.lengthening_max_per_l_opt),
                            ]
                            .iter()
                            .any(|(q, v)| *q == p && v.is_some())
                        }),
                    };
                    if also_set {
                        return Err(cx.err(
                            &gf,
                            format!("`{}` of `{}` is both swept and set in the variant", g.parameter.name(), g.muscle),
                        ));
                    }
                    let label = if g.muscle == ALL_MUSCLES { "all muscles" } else { g.muscle.as_str() };
                    for (k, &x) in g.values.iter().enumerate() {
                        let vf = format!("{gf}.values[{k}]");
                        check_value(&cx, &vf, g.parameter, x)?;
                        let mut ch = common.clone();
                        for &i in &idx {
                            match g.parameter {
                                GridParameter::Weight => {
                                    ch.weights.insert(i, x);
                                }
                                GridParameter::Recruitment => {
                                    ch.recruitment.insert(i, x);
                                }
                                GridParameter::Capacity => {
                                    ch.capacity.insert(i, x);
                                }
                                p => {
                                    let e = ch.limits.entry(i).or_default();
                                    e.retain(|(q, _, _)| *q != p);
                                    e.push((p, x, vf.clone()));
                                }
                            }
                        }
                        let point = format!("{label} {}={}", g.parameter.name(), fmt_value(x));
                        let name = match &spec.name {
                            Some(n) => format!("{n}: {point}"),
                            None => point,
                        };
                        let gp =
                            GridPoint { sweep: sweeps, muscle: g.muscle.clone(), parameter: g.parameter, value: x };
                        variants.push(build_variant(&cx, &base, name, &vf, &ch, Some(gp))?);
                    }
                    sweeps += 1;
                }
            }
        }
        for (k, v) in variants.iter().enumerate() {
            if v.name.trim().is_empty() {
                return Err(cx.err("variants", format!("variant {k} has an empty name")));
            }
            if variants[..k].iter().any(|u| u.name == v.name) {
                return Err(cx.err("variants", format!("duplicate variant name `{}`", v.name)));
            }
        }
        let baseline = match &def.baseline {
            Some(b) => variants.iter().position(|v| &v.name == b).ok_or_else(|| {
                cx.err(
                    "baseline",
                    format!(
                        "no variant is called `{b}` (variants: {})",
                        variants.iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                )
            })?,
            None => match variants.iter().position(|v| !v.is_modified()) {
                Some(k) => k,
                None => {
                    if variants.iter().any(|v| v.name == IMPLICIT_BASELINE) {
                        return Err(cx.err(
                            "baseline",
                            "no variant is unmodified and one is called `baseline`: name the baseline variant",
                        ));
                    }
                    variants.insert(
                        0,
                        Variant {
                            name: IMPLICIT_BASELINE.to_string(),
                            problem: base.clone(),
                            changes: vec!["implicit: the base problem unchanged".into()],
                            modified_muscles: vec![],
                            implicit: true,
                            grid: None,
                        },
                    );
                    0
                }
            },
        };
        Ok(Study { path: path.to_path_buf(), definition: def, base, variants, baseline, fingerprint, options })
    }

    /// The job list: variants in order × seeds in order.
    pub fn jobs(&self) -> Vec<Job> {
        let seeds = &self.definition.seeds;
        (0..self.variants.len())
            .flat_map(|v| seeds.iter().enumerate().map(move |(k, &s)| (v, k, s)))
            .map(|(v, k, seed)| Job { index: v * seeds.len() + k, variant: v, seed })
            .collect()
    }

    /// The variant called `name`.
    pub fn variant(&self, name: &str) -> Option<&Variant> {
        self.variants.iter().find(|v| v.name == name)
    }

    /// What the report records about the study (everything but results).
    pub fn header(&self) -> StudyHeader {
        StudyHeader {
            study: self.definition.name.clone(),
            description: self.definition.description.clone(),
            fingerprint: self.fingerprint.clone(),
            problem: self.base.name.clone(),
            base: self.definition.base.clone(),
            resolver: self.options.resolver,
            qp_backend: self.base.resolver.qp.backend,
            t_end_s: self.options.t_end_s,
            dt_s: self.options.dt_s,
            seeds: self.definition.seeds.clone(),
            muscles: self.base.model.muscles.iter().map(|m| m.name.clone()).collect(),
            baseline: self.variants[self.baseline].name.clone(),
            variants: self
                .variants
                .iter()
                .map(|v| VariantInfo {
                    name: v.name.clone(),
                    changes: v.changes.clone(),
                    modified_muscles: v
                        .modified_muscles
                        .iter()
                        .map(|&i| self.base.model.muscles[i].name.clone())
                        .collect(),
                    implicit: v.implicit,
                    grid: v.grid.clone(),
                })
                .collect(),
            total_jobs: self.variants.len() * self.definition.seeds.len(),
        }
    }
}

/// Apply `ch` to the base problem and re-validate; describe the changes.
fn build_variant(
    cx: &Cx,
    base: &Problem,
    name: String,
    field: &str,
    ch: &Changes,
    grid: Option<GridPoint>,
) -> Result<Variant> {
    let names: Vec<&str> = base.model.muscles.iter().map(|m| m.name.as_str()).collect();
    let mut file = base.file.clone();
    let mut changes = Vec::new();
    for (&i, &w) in &ch.weights {
        file.resolver.weights.insert(names[i].to_string(), w);
        changes.push(format!("{} weight {}", names[i], fmt_value(w)));
    }
    for (&i, &c) in &ch.recruitment {
        file.resolver.recruitment.insert(names[i].to_string(), c);
        changes.push(format!("{} recruitment {}", names[i], fmt_value(c)));
    }
    for (&i, &s) in &ch.capacity {
        file.muscles[i].f_max *= s;
        changes.push(format!("{} capacity ×{}", names[i], fmt_value(s)));
    }
    let mut problem = Problem::from_parsed(file, &base.path)
        .map_err(|e| cx.err(field, format!("the variant's problem is invalid: {e}")))?;
    for (&i, list) in &ch.limits {
        let l = &mut problem.limits[i];
        for (param, x, _) in list {
            match param {
                GridParameter::AMin => l.a_min = *x,
                GridParameter::AMax => l.a_max = *x,
                GridParameter::ForceMinFrac => l.force_min_frac = *x,
                GridParameter::ForceMaxFrac => l.force_max_frac = *x,
                GridParameter::LengtheningMaxPerLOpt => l.lengthening_max_per_l_opt = *x,
                _ => unreachable!("only limits are stored here"),
            }
            changes.push(format!("{} {} {}", names[i], param.name(), fmt_value(*x)));
        }
        let path_of = |p: GridParameter| list.iter().find(|(q, _, _)| *q == p).map(|(_, _, f)| f.clone());
        if l.a_min >= l.a_max {
            let f = path_of(GridParameter::AMax).or_else(|| path_of(GridParameter::AMin)).unwrap_or(field.to_string());
            return Err(cx.err(
                f,
                format!("need 0 ≤ a_min < a_max for `{}`, got a_min = {}, a_max = {}", names[i], l.a_min, l.a_max),
            ));
        }
        if l.force_min_frac >= l.force_max_frac {
            let f = path_of(GridParameter::ForceMaxFrac)
                .or_else(|| path_of(GridParameter::ForceMinFrac))
                .unwrap_or(field.to_string());
            return Err(cx.err(
                f,
                format!(
                    "need 0 ≤ force_min_frac < force_max_frac for `{}`, got {} and {}",
                    names[i], l.force_min_frac, l.force_max_frac
                ),
            ));
        }
    }
    let modified_muscles: Vec<usize> = (0..names.len())
        .filter(|&i| {
            problem.weights[i] != base.weights[i]
                || problem.recruitment[i] != base.recruitment[i]
                || problem.limits[i] != base.limits[i]
                || problem.model.muscles[i].hill != base.model.muscles[i].hill
        })
        .collect();
    Ok(Variant { name, problem, changes, modified_muscles, implicit: false, grid })
}

/// FNV-1a (64 bit) of the definition, the base problem and the sinew version.
fn fingerprint(def: &StudyFile, base: &Problem) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let def_text = serde_json::to_string(def).expect("study definitions serialise");
    let base_text = serde_json::to_string(&base.file).expect("problem files serialise");
    for part in [def_text.as_bytes(), b"\n", base_text.as_bytes(), b"\n", env!("CARGO_PKG_VERSION").as_bytes()] {
        for &b in part {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// Parse `K/N` (0-based `K < N`), as in `--shard $SLURM_ARRAY_TASK_ID/4`.
pub fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("expected K/N with 0 ≤ K < N (0-based, e.g. `--shard $SLURM_ARRAY_TASK_ID/4`), got `{s}`");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

// ---------------------------------------------------------------------------------------------
// Results

/// What reports and partial results record about the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyHeader {
    /// Study name.
    pub study: String,
    /// Study description.
    pub description: String,
    /// Fingerprint of the definition and base problem.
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

/// Non-finite numbers are written as `null` and read back as NaN (JSON has no NaN).
mod nan_as_null {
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

/// The final state of one muscle in one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MuscleResult {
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
    /// `∫|u|dt / Σ_j ∫|u_j|dt`.
    #[serde(with = "nan_as_null")]
    pub effort_share: f64,
    /// `a_i(t_end) / Σ_j a_j(t_end)`.
    #[serde(with = "nan_as_null")]
    pub final_activation_share: f64,
}

/// The result of one job, as written to `runs/` and into partial results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    /// Fingerprint of the study it belongs to.
    pub fingerprint: String,
    /// Job index.
    pub index: usize,
    /// Variant name.
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// The run completed.
    pub ok: bool,
    /// Why it failed.
    pub reason: Option<String>,
    /// Settled: every joint within 1° of the target from some time on until `t_end`.
    pub tracking_ok: Option<bool>,
    /// Tracking metrics.
    pub tracking: Option<Tracking>,
    /// Spread of the load.
    pub distribution: Option<Distribution>,
    /// Evaluations where the resolver saturated.
    pub saturated_evaluations: Option<usize>,
    /// Evaluations where the resolver failed.
    pub failed_evaluations: Option<usize>,
    /// Per muscle (empty when the run failed).
    pub muscles: Vec<MuscleResult>,
    /// Wall time of the job (s).
    pub wall_time_s: f64,
}

/// A finished job: its result and the text it was serialised to once.
#[derive(Clone, Debug)]
struct Done {
    text: String,
    result: JobResult,
}

impl Done {
    /// Serialise once and parse back (so every report is built from the stored text).
    fn new(r: JobResult) -> Done {
        let text = serde_json::to_string_pretty(&r).expect("job results serialise");
        match serde_json::from_str::<JobResult>(&text) {
            Ok(result) => Done { text, result },
            Err(e) => {
                // A non-finite number in a metric the JSON cannot hold: record the failure.
                let failed = JobResult {
                    ok: false,
                    reason: Some(format!("results contain non-finite numbers ({e})")),
                    tracking_ok: None,
                    tracking: None,
                    distribution: None,
                    saturated_evaluations: None,
                    failed_evaluations: None,
                    muscles: vec![],
                    ..r
                };
                Done::new(failed)
            }
        }
    }

    fn from_text(text: String) -> std::result::Result<Done, serde_json::Error> {
        let result = serde_json::from_str(&text)?;
        Ok(Done { text, result })
    }
}

/// Run one job (never panics; failures are results).
pub fn run_job(study: &Study, job: &Job) -> JobResult {
    let v = &study.variants[job.variant];
    let clock = Instant::now();
    let mut o = study.options.clone();
    o.seed = job.seed;
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        simulate(&v.problem, &o).map(|run| summarise(&v.problem, &run))
    }));
    let mut r = JobResult {
        fingerprint: study.fingerprint.clone(),
        index: job.index,
        variant: v.name.clone(),
        seed: job.seed,
        ok: false,
        reason: None,
        tracking_ok: None,
        tracking: None,
        distribution: None,
        saturated_evaluations: None,
        failed_evaluations: None,
        muscles: vec![],
        wall_time_s: 0.0,
    };
    match outcome {
        Ok(Ok(s)) => {
            r.ok = true;
            r.tracking_ok = Some(s.tracking.settling_time_s.is_some());
            r.saturated_evaluations = Some(s.resolver_stats.saturated);
            r.failed_evaluations = Some(s.resolver_stats.failed);
            r.muscles = s
                .muscles
                .iter()
                .map(|m| MuscleResult {
                    name: m.name.clone(),
                    final_activation: m.final_activation,
                    final_force_n: m.final_force_n,
                    final_force_frac: m.final_force_frac,
                    peak_activation: m.peak_activation,
                    effort_share: m.effort_share,
                    final_activation_share: m.final_activation_share,
                })
                .collect();
            r.tracking = Some(s.tracking);
            r.distribution = Some(s.distribution);
        }
        Ok(Err(e)) => r.reason = Some(e.to_string()),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            r.reason = Some(format!("the simulation panicked: {msg}"));
        }
    }
    r.wall_time_s = clock.elapsed().as_secs_f64();
    r
}

/// Change of one muscle against the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MuscleDelta {
    /// Δ final activation.
    pub final_activation: f64,
    /// Δ final force (N).
    pub final_force_n: f64,
    /// Δ effort share.
    pub effort_share: f64,
    /// Δ final activation share.
    pub final_activation_share: f64,
}

/// One muscle in a report: values and change against the baseline (`null` when the baseline
/// or this run failed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MuscleReport {
    /// Name.
    pub name: String,
    /// Final activation.
    #[serde(with = "nan_as_null")]
    pub final_activation: f64,
    /// Final force (N).
    #[serde(with = "nan_as_null")]
    pub final_force_n: f64,
    /// Final force / F_max.
    #[serde(with = "nan_as_null")]
    pub final_force_frac: f64,
    /// Effort share.
    #[serde(with = "nan_as_null")]
    pub effort_share: f64,
    /// Final activation share.
    #[serde(with = "nan_as_null")]
    pub final_activation_share: f64,
    /// Change against the baseline.
    pub delta: Option<MuscleDelta>,
}

/// One run (variant × seed) in a report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Job index.
    pub index: usize,
    /// Variant.
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// Completed.
    pub ok: bool,
    /// Why it failed.
    pub reason: Option<String>,
    /// Settled within 1° by `t_end`.
    pub tracking_ok: Option<bool>,
    /// Tracking metrics.
    pub tracking: Option<Tracking>,
    /// Spread of the load.
    pub distribution: Option<Distribution>,
    /// Saturated resolver evaluations.
    pub saturated_evaluations: Option<usize>,
    /// Per muscle.
    pub muscles: Vec<MuscleReport>,
    /// Wall time (s) — a wall-clock field.
    pub wall_time_s: f64,
}

/// A muscle that takes over load: its rise in mean final force against the baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeOver {
    /// Muscle.
    pub muscle: String,
    /// Δ final force (N), > 0.
    pub delta_force_n: f64,
}

/// One variant aggregated over seeds (means over the seeds that completed; deltas are means
/// of per-seed deltas over the seeds where both this variant and the baseline completed).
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
    /// Mean values per muscle (empty when no run completed).
    pub muscles: Vec<MuscleReport>,
    /// The muscles with the largest rise in final force against the baseline.
    pub takes_over: Vec<TakeOver>,
}

/// The report of a study (`study.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyReport {
    /// The study.
    pub study: StudyHeader,
    /// Every job of the study is present.
    pub complete: bool,
    /// Jobs not in this report (other shards).
    pub missing_jobs: Vec<usize>,
    /// Per variant, aggregated over seeds.
    pub variants: Vec<VariantReport>,
    /// Per run, in job order.
    pub runs: Vec<RunReport>,
    /// Wall time of the study (s; for a merge the longest part) — a wall-clock field.
    pub wall_time_s: f64,
}

impl StudyReport {
    /// Number of runs that failed.
    pub fn failed_runs(&self) -> usize {
        self.runs.iter().filter(|r| !r.ok).count()
    }
    /// The variant called `name`.
    pub fn variant(&self, name: &str) -> Option<&VariantReport> {
        self.variants.iter().find(|v| v.name == name)
    }
    /// The run of `variant` with `seed`.
    pub fn run(&self, variant: &str, seed: u64) -> Option<&RunReport> {
        self.runs.iter().find(|r| r.variant == variant && r.seed == seed)
    }
    /// A copy with every wall-clock field set to zero (to compare reports).
    pub fn without_wall_clock(&self) -> StudyReport {
        let mut r = self.clone();
        r.wall_time_s = 0.0;
        for run in &mut r.runs {
            run.wall_time_s = 0.0;
        }
        r
    }
}

fn delta(a: &MuscleResult, b: &MuscleResult) -> MuscleDelta {
    MuscleDelta {
        final_activation: a.final_activation - b.final_activation,
        final_force_n: a.final_force_n - b.final_force_n,
        effort_share: a.effort_share - b.effort_share,
        final_activation_share: a.final_activation_share - b.final_activation_share,
    }
}

/// Build the report from the header and the job results present (any order).
fn build_report(header: StudyHeader, results: Vec<JobResult>, wall_time_s: f64) -> StudyReport {
    let ns = header.seeds.len();
    let mut by_index: Vec<Option<JobResult>> = vec![None; header.total_jobs];
    for r in results {
        let i = r.index;
        by_index[i] = Some(r);
    }
    let missing_jobs: Vec<usize> = (0..header.total_jobs).filter(|&i| by_index[i].is_none()).collect();
    let b = header.variants.iter().position(|v| v.name == header.baseline).expect("the baseline is a variant");
    let baseline_of = |seed_k: usize| by_index[b * ns + seed_k].as_ref().filter(|r| r.ok);
    let mut runs = Vec::new();
    let mut variants = Vec::new();
    for (vi, info) in header.variants.iter().enumerate() {
        let mut mine = Vec::new();
        for k in 0..ns {
            let Some(r) = &by_index[vi * ns + k] else { continue };
            let base = baseline_of(k);
            let muscles = r
                .muscles
                .iter()
                .enumerate()
                .map(|(i, m)| MuscleReport {
                    name: m.name.clone(),
                    final_activation: m.final_activation,
                    final_force_n: m.final_force_n,
                    final_force_frac: m.final_force_frac,
                    effort_share: m.effort_share,
                    final_activation_share: m.final_activation_share,
                    delta: base.map(|b| delta(m, &b.muscles[i])),
                })
                .collect();
            runs.push(RunReport {
                index: r.index,
                variant: r.variant.clone(),
                seed: r.seed,
                ok: r.ok,
                reason: r.reason.clone(),
                tracking_ok: r.tracking_ok,
                tracking: r.tracking.clone(),
                distribution: r.distribution.clone(),
                saturated_evaluations: r.saturated_evaluations,
                muscles,
                wall_time_s: r.wall_time_s,
            });
            mine.push((k, r));
        }
        let ok: Vec<&(usize, &JobResult)> = mine.iter().filter(|(_, r)| r.ok).collect();
        let failures = mine
            .iter()
            .filter(|(_, r)| !r.ok)
            .map(|(_, r)| format!("seed {}: {}", r.seed, r.reason.as_deref().unwrap_or("failed")))
            .collect();
        let mean = |f: &dyn Fn(&JobResult) -> f64| ok.iter().map(|(_, r)| f(r)).sum::<f64>() / ok.len() as f64;
        let muscles: Vec<MuscleReport> = if ok.is_empty() {
            vec![]
        } else {
            (0..header.muscles.len())
                .map(|i| {
                    let paired: Vec<MuscleDelta> = ok
                        .iter()
                        .filter_map(|(k, r)| baseline_of(*k).map(|b| delta(&r.muscles[i], &b.muscles[i])))
                        .collect();
                    let n = paired.len() as f64;
                    let d = (!paired.is_empty()).then(|| MuscleDelta {
                        final_activation: paired.iter().map(|d| d.final_activation).sum::<f64>() / n,
                        final_force_n: paired.iter().map(|d| d.final_force_n).sum::<f64>() / n,
                        effort_share: paired.iter().map(|d| d.effort_share).sum::<f64>() / n,
                        final_activation_share: paired.iter().map(|d| d.final_activation_share).sum::<f64>() / n,
                    });
                    MuscleReport {
                        name: header.muscles[i].clone(),
                        final_activation: mean(&|r| r.muscles[i].final_activation),
                        final_force_n: mean(&|r| r.muscles[i].final_force_n),
                        final_force_frac: mean(&|r| r.muscles[i].final_force_frac),
                        effort_share: mean(&|r| r.muscles[i].effort_share),
                        final_activation_share: mean(&|r| r.muscles[i].final_activation_share),
                        delta: d,
                    }
                })
                .collect()
        };
        let takes_over = if vi == b { vec![] } else { take_over(&muscles) };
        variants.push(VariantReport {
            name: info.name.clone(),
            changes: info.changes.clone(),
            is_baseline: vi == b,
            grid: info.grid.clone(),
            runs: mine.len(),
            ok: ok.len(),
            failed: mine.len() - ok.len(),
            tracking_ok: ok.iter().filter(|(_, r)| r.tracking_ok == Some(true)).count(),
            failures,
            muscles,
            takes_over,
        });
    }
    StudyReport { complete: missing_jobs.is_empty(), missing_jobs, study: header, variants, runs, wall_time_s }
}

fn take_over(muscles: &[MuscleReport]) -> Vec<TakeOver> {
    let mut rises: Vec<(usize, f64)> = muscles
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.delta.as_ref().map(|d| (i, d.final_force_n)))
        .filter(|(_, d)| d.is_finite() && *d > 0.0)
        .collect();
    rises.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let top = rises.first().map_or(0.0, |r| r.1);
    rises
        .into_iter()
        .take(TAKE_OVER_MAX)
        .filter(|(_, d)| *d >= TAKE_OVER_MIN_FRAC * top)
        .map(|(i, d)| TakeOver { muscle: muscles[i].name.clone(), delta_force_n: d })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Running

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
    /// Progress bar on stderr (jobs done / total).
    pub progress: bool,
    /// Reuse `runs/` results whose fingerprint matches instead of running them again.
    pub resume: bool,
    /// Write the PNG figures (full runs only).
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
        RunConfig { jobs: 0, shard: None, out_dir: None, progress: false, resume: false, plots: true }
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

/// File name of a job's result in `DIR/runs/`.
pub fn run_file_name(job: &Job, variant: &str) -> String {
    format!("{:04}-{}-seed-{}.json", job.index, slug(variant), job.seed)
}

/// File name of shard `k` of `n`.
pub fn part_file_name(k: usize, n: usize) -> String {
    format!("study-part-{k}-of-{n}.json")
}

/// Run `study` as configured; see [`RunConfig`]. Failed runs are results, not errors; errors
/// are bad configuration and files that cannot be written.
pub fn run_study(study: &Study, cfg: &RunConfig) -> Result<StudyReport> {
    let clock = Instant::now();
    let header_text = serde_json::to_string_pretty(&study.header()).expect("headers serialise");
    let header: StudyHeader = serde_json::from_str(&header_text).expect("headers parse back");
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
    // Resume: results already on disk for this study.
    let mut done: Vec<Option<Done>> = vec![None; mine.len()];
    if cfg.resume {
        for (slot, j) in done.iter_mut().zip(&mine) {
            let Some(p) = path_of(j) else { continue };
            let Ok(text) = std::fs::read_to_string(&p) else { continue };
            if let Ok(d) = Done::from_text(text) {
                let r = &d.result;
                if r.fingerprint == study.fingerprint
                    && r.index == j.index
                    && r.seed == j.seed
                    && r.variant == study.variants[j.variant].name
                {
                    *slot = Some(d);
                }
            }
        }
    }
    let todo: Vec<usize> = (0..mine.len()).filter(|&k| done[k].is_none()).collect();
    let threads = cfg.threads(todo.len());
    let label = match cfg.shard {
        Some((k, n)) => format!("study {} shard {k}/{n}: {} jobs", study.definition.name, todo.len()),
        None => format!("study {}: {} jobs", study.definition.name, todo.len()),
    };
    let progress = Mutex::new((Progress::new(cfg.progress, &label, todo.len()), 0usize));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| SinewError::Infeasible {
        context: format!("study {}", study.definition.name),
        reason: format!("cannot start {threads} worker threads: {e}"),
    })?;
    let fresh: Vec<(usize, Done, Result<()>)> = pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter()
            .map(|&k| {
                let j = &mine[k];
                let d = Done::new(run_job(study, j));
                // Write at once, so that nothing finished is lost if the study stops.
                let w = match path_of(j) {
                    Some(p) => write_atomic(&p, (d.text.clone() + "\n").as_bytes()),
                    None => Ok(()),
                };
                let mut g = progress.lock().unwrap_or_else(|e| e.into_inner());
                g.1 += 1;
                let n = g.1;
                g.0.tick(n);
                (k, d, w)
            })
            .collect()
    });
    progress.into_inner().unwrap_or_else(|e| e.into_inner()).0.finish();
    for (k, d, w) in fresh {
        w?;
        done[k] = Some(d);
    }
    let done: Vec<Done> = done.into_iter().map(|d| d.expect("every job ran")).collect();
    let wall = clock.elapsed().as_secs_f64();
    if let (Some(dir), Some((k, n))) = (&cfg.out_dir, cfg.shard) {
        let jobs: Vec<&str> = done.iter().map(|d| d.text.as_str()).collect();
        let text = format!(
            "{{\n\"format\": \"sinew-study-part\",\n\"shard\": [{k}, {n}],\n\"wall_time_s\": {},\n\"header\": {header_text},\n\"jobs\": [\n{}\n]\n}}\n",
            serde_json::to_string(&wall).expect("numbers serialise"),
            jobs.join(",\n")
        );
        write_atomic(&dir.join(part_file_name(k, n)), text.as_bytes())?;
    }
    let report = build_report(header, done.into_iter().map(|d| d.result).collect(), wall);
    if let (Some(dir), None) = (&cfg.out_dir, cfg.shard) {
        write_report(dir, &report, cfg.plots)?;
    }
    Ok(report)
}

/// A partial result file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    format: String,
    shard: (usize, usize),
    wall_time_s: f64,
    header: StudyHeader,
    jobs: Vec<JobResult>,
}

/// Merge the partial results found in `inputs` (folders holding `study-part-K-of-N.json`
/// files, or such files) into the report of the full study. Errors when the parts come from
/// different studies (fingerprints differ) or when jobs are missing or duplicated.
pub fn merge_parts(inputs: &[PathBuf]) -> Result<StudyReport> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let rd =
                std::fs::read_dir(p).map_err(|source| SinewError::Io { path: p.clone(), action: "read", source })?;
            let mut found: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("study-part-") && n.ends_with(".json") && n.contains("-of-"))
                })
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(SinewError::Invalid {
                    path: p.clone(),
                    field: ".".into(),
                    reason: "no partial results (study-part-K-of-N.json) in this folder".into(),
                });
            }
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err(SinewError::Invalid {
            path: PathBuf::from("<arguments>"),
            field: "parts".into(),
            reason: "name at least one folder or partial result".into(),
        });
    }
    let mut header: Option<(StudyHeader, PathBuf)> = None;
    let mut seen: BTreeMap<usize, PathBuf> = BTreeMap::new();
    let mut results = Vec::new();
    let mut wall: f64 = 0.0;
    let mut shard_counts = Vec::new();
    for f in &files {
        let part: PartFile = parse_json(&read_text(f)?, f)?;
        let inv = |field: &str, reason: String| SinewError::Invalid { path: f.clone(), field: field.into(), reason };
        if part.format != "sinew-study-part" {
            return Err(inv("format", format!("expected `sinew-study-part`, got `{}`", part.format)));
        }
        match &header {
            None => header = Some((part.header.clone(), f.clone())),
            Some((h, hf)) => {
                if h.fingerprint != part.header.fingerprint || *h != part.header {
                    return Err(inv(
                        "header.fingerprint",
                        format!(
                            "part of a different study (`{}`, fingerprint {}) than {} (`{}`, fingerprint {})",
                            part.header.study,
                            part.header.fingerprint,
                            hf.display(),
                            h.study,
                            h.fingerprint
                        ),
                    ));
                }
            }
        }
        let h = &header.as_ref().expect("set above").0;
        shard_counts.push(part.shard.1);
        wall = wall.max(part.wall_time_s);
        for (k, j) in part.jobs.into_iter().enumerate() {
            let field = format!("jobs[{k}]");
            if j.fingerprint != h.fingerprint {
                return Err(inv(&field, format!("job of a different study (fingerprint {})", j.fingerprint)));
            }
            if j.index >= h.total_jobs {
                return Err(inv(
                    &field,
                    format!("job index {} out of range (the study has {} jobs)", j.index, h.total_jobs),
                ));
            }
            let ns = h.seeds.len();
            let (v, s) = (&h.variants[j.index / ns].name, h.seeds[j.index % ns]);
            if j.variant != *v || j.seed != s {
                return Err(inv(
                    &field,
                    format!("job {} should be `{v}` seed {s}, found `{}` seed {}", j.index, j.variant, j.seed),
                ));
            }
            if let Some(other) = seen.get(&j.index) {
                return Err(inv(
                    &field,
                    format!(
                        "job {} (`{}` seed {}) is duplicated: also in {}",
                        j.index,
                        j.variant,
                        j.seed,
                        other.display()
                    ),
                ));
            }
            seen.insert(j.index, f.clone());
            results.push(j);
        }
    }
    let (header, _) = header.expect("at least one part");
    let missing: Vec<usize> = (0..header.total_jobs).filter(|i| !seen.contains_key(i)).collect();
    if !missing.is_empty() {
        let n = shard_counts[0];
        let shards: std::collections::BTreeSet<usize> = missing.iter().map(|i| i % n).collect();
        let shards: Vec<String> = shards.iter().map(|k| format!("{k}/{n}")).collect();
        return Err(SinewError::Invalid {
            path: files[0].clone(),
            field: "jobs".into(),
            reason: format!(
                "{} of {} jobs are missing (indices {:?}): run shard(s) {} (0-based K/N) and merge again",
                missing.len(),
                header.total_jobs,
                missing,
                shards.join(", ")
            ),
        });
    }
    Ok(build_report(header, results, wall))
}

// ---------------------------------------------------------------------------------------------
// Output

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1}", 100.0 * x)
    } else {
        "-".into()
    }
}

/// The table: variants as rows, per muscle the final activation share (%) with its change
/// against the baseline (percentage points), and the muscles that take over load.
pub fn table(r: &StudyReport) -> String {
    let h = &r.study;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "sinew study `{}`: problem `{}`, resolver {}{}, seeds {:?}, {} s at dt = {} s; baseline `{}`",
        h.study,
        h.problem,
        h.resolver,
        if h.resolver == ResolverKind::Qp {
            format!(
                " ({})",
                serde_json::to_value(h.qp_backend).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
            )
        } else {
            String::new()
        },
        h.seeds,
        h.t_end_s,
        h.dt_s,
        h.baseline
    );
    let _ = writeln!(
        s,
        "final activation share a_i(T)/Σa_j(T) in %, mean over the seeds that completed; (Δ vs baseline, \
         percentage points, mean over the seeds where both completed)\n"
    );
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut head = vec!["variant".to_string(), "ok".into(), "settled".into()];
    head.extend(h.muscles.iter().cloned());
    head.push("takes over (ΔF, N)".into());
    rows.push(head);
    for v in &r.variants {
        let mut row = vec![
            if v.is_baseline && v.name != IMPLICIT_BASELINE {
                format!("{} (baseline)", v.name)
            } else {
                v.name.clone()
            },
            format!("{}/{}", v.ok, v.runs),
            format!("{}/{}", v.tracking_ok, v.runs),
        ];
        if v.muscles.is_empty() {
            for _ in &h.muscles {
                row.push("-".into());
            }
            row.push("FAILED".into());
        } else {
            for m in &v.muscles {
                let cell = match &m.delta {
                    Some(d) if !v.is_baseline => {
                        format!("{} ({:+.1})", pct(m.final_activation_share), 100.0 * d.final_activation_share)
                    }
                    _ => pct(m.final_activation_share),
                };
                row.push(cell);
            }
            let t: Vec<String> = v.takes_over.iter().map(|t| format!("{} +{:.1}", t.muscle, t.delta_force_n)).collect();
            row.push(if v.is_baseline {
                "".into()
            } else if t.is_empty() {
                "-".into()
            } else {
                t.join(", ")
            });
        }
        rows.push(row);
    }
    let ncol = rows[0].len();
    let widths: Vec<usize> = (0..ncol).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    for (k, row) in rows.iter().enumerate() {
        let mut line = String::new();
        for (c, cell) in row.iter().enumerate() {
            let w = widths[c];
            let pad = w - cell.chars().count();
            if c == 0 || c == ncol - 1 {
                line.push_str(cell);
                line.push_str(&" ".repeat(pad));
            } else {
                line.push_str(&" ".repeat(pad));
                line.push_str(cell);
            }
            line.push_str("  ");
        }
        let _ = writeln!(s, "{}", line.trim_end());
        if k == 0 {
            let _ = writeln!(s, "{}", "-".repeat(widths.iter().sum::<usize>() + 2 * (ncol - 1)));
        }
    }
    let failures: Vec<String> =
        r.variants.iter().flat_map(|v| v.failures.iter().map(move |f| format!("  {} {f}", v.name))).collect();
    if !failures.is_empty() {
        let _ = writeln!(s, "\nfailed runs:");
        for f in failures {
            let _ = writeln!(s, "{f}");
        }
    }
    if !r.complete {
        let _ = writeln!(s, "\npartial report: {} of {} jobs missing", r.missing_jobs.len(), h.total_jobs);
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// `study.csv`: one row per variant × seed × muscle (failed runs: one row per muscle with
/// empty values and the reason). No wall-clock fields.
pub fn csv(r: &StudyReport) -> String {
    let mut s = String::from(
        "index,variant,seed,status,tracking_ok,settling_time_s,final_error_deg,muscle,final_activation,final_force_n,\
         final_force_frac,effort_share,final_activation_share,delta_final_activation,delta_final_force_n,\
         delta_effort_share,delta_final_activation_share,reason\n",
    );
    for run in &r.runs {
        let status = if run.ok { "ok" } else { "failed" };
        let tr = run.tracking_ok.map_or(String::new(), |b| b.to_string());
        let settle = run.tracking.as_ref().and_then(|t| t.settling_time_s).map_or(String::new(), num);
        let fe = run.tracking.as_ref().map_or(String::new(), |t| num(t.final_error_deg));
        let reason = csv_field(run.reason.as_deref().unwrap_or(""));
        let lead = format!("{},{},{},{status},{tr},{settle},{fe}", run.index, csv_field(&run.variant), run.seed);
        if run.muscles.is_empty() {
            for m in &r.study.muscles {
                let _ = writeln!(s, "{lead},{},,,,,,,,,,{reason}", csv_field(m));
            }
            continue;
        }
        for m in &run.muscles {
            let d = |f: fn(&MuscleDelta) -> f64| m.delta.as_ref().map_or(String::new(), |d| num(f(d)));
            let _ = writeln!(
                s,
                "{lead},{},{},{},{},{},{},{},{},{},{},{reason}",
                csv_field(&m.name),
                num(m.final_activation),
                num(m.final_force_n),
                num(m.final_force_frac),
                num(m.effort_share),
                num(m.final_activation_share),
                d(|d| d.final_activation),
                d(|d| d.final_force_n),
                d(|d| d.effort_share),
                d(|d| d.final_activation_share),
            );
        }
    }
    s
}

fn plot_err(e: PlotError) -> SinewError {
    SinewError::Io { path: e.path.clone(), action: "plot", source: std::io::Error::other(e.reason) }
}

/// Write the figures: `study_shares.png` (grouped bars of the mean final activation shares
/// per variant) and, when the study has grids, `study_sweep.png` (share against the swept
/// value, one line per muscle, one panel per grid). Returns the files written.
pub fn write_plots(dir: &Path, r: &StudyReport) -> Result<Vec<PathBuf>> {
    ensure_dir(dir)?;
    let h = &r.study;
    let mut files = Vec::new();
    let members: Vec<(String, Vec<f64>)> = r
        .variants
        .iter()
        .map(|v| {
            let vals = if v.muscles.is_empty() {
                vec![f64::NAN; h.muscles.len()]
            } else {
                v.muscles.iter().map(|m| m.final_activation_share).collect()
            };
            let name = if v.muscles.is_empty() { format!("{} (failed)", v.name) } else { v.name.clone() };
            (name, vals)
        })
        .collect();
    let p = dir.join("study_shares.png");
    grouped_bars(
        &p,
        &format!("Final activation share per muscle, study {} (mean over seeds)", h.study),
        "final activation share",
        &h.muscles,
        &members,
    )
    .map_err(plot_err)?;
    files.push(p);
    let sweeps: std::collections::BTreeSet<usize> =
        r.variants.iter().filter_map(|v| v.grid.as_ref().map(|g| g.sweep)).collect();
    if !sweeps.is_empty() {
        // One panel per sweep and group of at most four muscles (legends stay small).
        let groups: Vec<Vec<usize>> = (0..h.muscles.len()).collect::<Vec<_>>().chunks(4).map(|c| c.to_vec()).collect();
        let mut panels: Vec<Panel> = Vec::new();
        for &k in &sweeps {
            let pts: Vec<&VariantReport> =
                r.variants.iter().filter(|v| v.grid.as_ref().is_some_and(|g| g.sweep == k)).collect();
            let g = pts[0].grid.as_ref().expect("grid variant");
            let who = if g.muscle == ALL_MUSCLES { "all muscles" } else { g.muscle.as_str() };
            for group in &groups {
                let series = group
                    .iter()
                    .map(|&i| Series {
                        label: h.muscles[i].clone(),
                        points: pts
                            .iter()
                            .map(|v| {
                                let x = v.grid.as_ref().expect("grid variant").value;
                                (x, v.muscles.get(i).map_or(f64::NAN, |m| m.final_activation_share))
                            })
                            .collect(),
                        style: LineStyle::Solid,
                    })
                    .collect();
                panels.push(Panel {
                    title: format!("share vs {who} {}", g.parameter.name()),
                    y_label: "final activation share".into(),
                    series,
                    log_y: false,
                });
            }
        }
        let p = dir.join("study_sweep.png");
        let cols = groups.len().clamp(1, 2);
        let x_label = if sweeps.len() == 1 {
            panels[0].title.trim_start_matches("share vs ").to_string()
        } else {
            "swept value".to_string()
        };
        line_panels(&p, &format!("Study {}", h.study), &x_label, &panels, cols).map_err(plot_err)?;
        files.push(p);
    }
    Ok(files)
}

/// Write `study.json`, `study.csv` and (with `plots`) the figures into `dir`; returns the files.
pub fn write_report(dir: &Path, r: &StudyReport, plots: bool) -> Result<Vec<PathBuf>> {
    ensure_dir(dir)?;
    let json = dir.join("study.json");
    write_json(&json, r)?;
    let csv_path = dir.join("study.csv");
    write_atomic(&csv_path, csv(r).as_bytes())?;
    let mut files = vec![json, csv_path];
    if plots {
        files.extend(write_plots(dir, r)?);
    }
    Ok(files)
}
