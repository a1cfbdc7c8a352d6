//! The study file (serde types; unknown fields are errors) and its validation into a
//! [`Study`]: expanded variants, each one validated problem, the baseline, the job list and
//! the fingerprint.
//!
//! A variant is a patch of the base problem's file form ([`ProblemFile`]): the study's
//! resolver and QP back end, duration and step, `resolver.weights`, `resolver.recruitment`,
//! `resolver.muscle_limits` and the scaled `muscles[i].f_max`. The patched file is validated
//! once by [`Problem::from_parsed`], which applies the value rules; the study itself checks
//! only what the problem file cannot (muscle names, capacity in `(0, 1]`, grids). An error of
//! the patched problem is reported on the study field that set the value.

use super::types::{StudyHeader, VariantInfo};
use crate::error::{Result, SinewError};
use crate::io::problem::ReferenceSpec;
use crate::io::problem::{ProblemFile, ProblemSource};
use crate::io::study::{
    patch_values, GridParameter, GridPoint, StudyFile, StudyRunSettings, VariantSpec, IMPLICIT_BASELINE, MAX_STUDY_JOBS,
};
use crate::io::{parse_json, read_text};
use crate::model::{LimitsPatch, ALL_MUSCLES};
use crate::problem::Problem;
use crate::sim::SimOptions;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// Names of the loads the variant adds or changes.
    pub modified_loads: Vec<String>,
    /// The changes as a patch of the base problem, muscle by muscle (no `*`, no grid, no
    /// name): what a job sends to a worker, which builds the same problem from it.
    pub patch: VariantSpec,
}

impl Variant {
    /// Whether the variant's settings differ from the base problem's.
    pub(crate) fn is_modified(&self) -> bool {
        !self.modified_muscles.is_empty() || !self.modified_loads.is_empty()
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
    /// Its file form (each variant is a patch of it, validated once).
    pub base_file: ProblemFile,
    /// Expanded variants, in job order.
    pub variants: Vec<Variant>,
    /// Index of the baseline variant.
    pub baseline: usize,
    /// Fingerprint (16 hex digits) of the definition, the base problem, the bytes of every
    /// file the base problem reads ([`Problem::inputs`]) and the sinew version.
    pub fingerprint: String,
    /// Options of every run (the seed is set per job).
    pub options: SimOptions,
    /// The seeds, in order (the definition's list, or its `{"count", "first"}` expanded).
    pub seeds: Vec<u64>,
    /// Fingerprint of the base problem alone ([`base_fingerprint`]): a worker checks the
    /// base problem it reads against it.
    pub base_fingerprint: String,
    /// How the base problem differs from its file ([`Study::from_file_with`]).
    pub base_override: BaseOverride,
}

/// How a study's base problem differs from the file it was read from.
#[derive(Clone, Debug, PartialEq)]
pub enum BaseOverride {
    /// As read from the file.
    None,
    /// With another reference (e.g. `sinew study --motion`); jobs carry it.
    Reference(ReferenceSpec),
    /// Changed in code otherwise: a worker could not rebuild it from the file, so the study's
    /// jobs cannot be sent as data.
    Edited,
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

/// Per-muscle changes of one expanded variant, by muscle index, and for every problem-file
/// field they set the study field that set it (to name it in errors).
#[derive(Default, Clone)]
struct Changes {
    weights: BTreeMap<usize, f64>,
    recruitment: BTreeMap<usize, f64>,
    capacity: BTreeMap<usize, f64>,
    limits: BTreeMap<usize, LimitsPatch>,
    /// Problem-file field (e.g. `resolver.weights.SUPSP`) → study field.
    origin: BTreeMap<String, String>,
    /// Loads that replace (same name) or extend the base problem's.
    loads: Vec<crate::io::loads::LoadSpec>,
}

impl Changes {
    /// The changes as a variant patch, muscle by muscle (`names`: the muscles in file order).
    fn patch(&self, names: &[&str]) -> VariantSpec {
        let by_name = |m: &BTreeMap<usize, f64>| m.iter().map(|(&i, &x)| (names[i].to_string(), x)).collect();
        VariantSpec {
            weights: by_name(&self.weights),
            recruitment: by_name(&self.recruitment),
            capacity: by_name(&self.capacity),
            limits: self.limits.iter().map(|(&i, l)| (names[i].to_string(), l.clone())).collect(),
            loads: self.loads.clone(),
            ..VariantSpec::default()
        }
    }

    fn set(&mut self, p: &Problem, i: usize, param: GridParameter, x: f64, study_field: &str) {
        let name = &p.model.muscles[i].name;
        let file_field = match param {
            GridParameter::Weight => {
                self.weights.insert(i, x);
                format!("resolver.weights.{name}")
            }
            GridParameter::Recruitment => {
                self.recruitment.insert(i, x);
                format!("resolver.recruitment.{name}")
            }
            GridParameter::Capacity => {
                self.capacity.insert(i, x);
                format!("muscles[{i}].f_max")
            }
            q => {
                let patch = self.limits.entry(i).or_default();
                if let Some(v) = q.limit_field(patch) {
                    *v = Some(x);
                }
                format!("resolver.muscle_limits.{name}.{}", q.name())
            }
        };
        self.origin.insert(file_field, study_field.to_string());
    }
}

/// The rules the problem file cannot check: capacity is a study concept.
fn check_capacity(cx: &Cx, field: &str, x: f64) -> Result<()> {
    if x.is_finite() && x > 0.0 && x <= 1.0 {
        Ok(())
    } else {
        Err(cx.err(field, format!("capacity scaling must be in (0, 1], got {x}")))
    }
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

/// Map entries with `*` first, so that named keys override it.
fn star_first<T>(map: &BTreeMap<String, T>) -> impl Iterator<Item = (&String, &T)> {
    map.iter().filter(|(k, _)| *k == ALL_MUSCLES).chain(map.iter().filter(|(k, _)| *k != ALL_MUSCLES))
}

impl Study {
    /// Load and validate a study file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Study> {
        let path = path.as_ref();
        let text = read_text(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parse and validate study JSON; `path` names it in errors and anchors the base problem.
    /// Text after the JSON object is an error.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Study> {
        let def: StudyFile = parse_json(text, path)?;
        Self::new(def, path)
    }

    /// Validate a definition built in code. `path` names it in errors; the base problem is
    /// found relative to `path`'s folder (the working directory for e.g. `<memory>`).
    pub fn new(def: StudyFile, path: &Path) -> Result<Study> {
        Self::new_with(def, path, |f| f)
    }

    /// [`Study::from_file`] with the base problem's file form changed by `patch` before
    /// validation (e.g. `sinew study --motion` replacing its reference).
    pub fn from_file_with(path: &Path, patch: impl FnOnce(ProblemFile) -> ProblemFile) -> Result<Study> {
        let def: StudyFile = parse_json(&read_text(path)?, path)?;
        Self::new_with(def, path, patch)
    }

    fn new_with(def: StudyFile, path: &Path, patch: impl FnOnce(ProblemFile) -> ProblemFile) -> Result<Study> {
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let base_path = dir.join(&def.base);
        if def.base.trim().is_empty() {
            return Err(Cx { path }.err("base", "name the base problem file"));
        }
        let base = ProblemSource::read(&base_path).map_err(|e| match e {
            SinewError::Io { .. } => Cx { path }.err("base", format!("cannot load the base problem: {e}")),
            other => other,
        })?;
        let original = serde_json::to_value(&base.file).ok();
        let base = ProblemSource { file: patch(base.file), path: base.path };
        let mut probe = base.file.clone();
        let override_ = match &original {
            Some(o) if serde_json::to_value(&probe).ok().as_ref() == Some(o) => BaseOverride::None,
            Some(o) => {
                probe.reference = serde_json::from_value(o["reference"].clone()).unwrap_or(probe.reference);
                if serde_json::to_value(&probe).ok().as_ref() == Some(o) {
                    BaseOverride::Reference(base.file.reference.clone())
                } else {
                    BaseOverride::Edited
                }
            }
            None => BaseOverride::Edited,
        };
        let mut study = Self::with_base(def, &base, path)?;
        study.base_override = override_;
        Ok(study)
    }

    /// Validate a definition against an already read base problem (`def.base` is then only
    /// recorded).
    pub fn with_base(def: StudyFile, source: &ProblemSource, path: &Path) -> Result<Study> {
        let cx = Cx { path };
        if def.name.trim().is_empty() {
            return Err(cx.err("name", "must not be empty"));
        }
        let seeds = def.seeds.expand().map_err(|e| e.within("seeds").in_file(path))?;
        for (k, s) in seeds.iter().enumerate() {
            if seeds[..k].contains(s) {
                return Err(cx.err(format!("seeds[{k}]"), format!("duplicate seed {s}")));
            }
        }
        if def.variants.is_empty() {
            return Err(cx.err("variants", "give at least one variant"));
        }
        let base = source.validate()?;
        crate::run::actuation::check_actuated(&base)?;
        let fingerprint = fingerprint(&cx, &def, &source.file, &base)?;
        let base_fingerprint = base_fingerprint(&source.file, &base).map_err(|e| cx.err("base", e))?;
        let (base, file, options) = study_base(&def.run_settings(), source).map_err(|e| match e {
            BaseError::Duration(e) => e.in_file(cx.path),
            BaseError::Problem(e) => e,
            BaseError::Recruitment(e) => {
                cx.err("resolver", format!("the base problem does not run with this resolver: {e}"))
            }
        })?;

        let mut variants = Vec::new();
        let mut sweeps = 0;
        for (vi, spec) in def.variants.iter().enumerate() {
            let f = format!("variants[{vi}]");
            let common = collect_changes(&cx, &base, &file, &f, spec)?;
            match &spec.grid {
                None => {
                    let name = match &spec.name {
                        Some(n) => n.clone(),
                        None => return Err(cx.err(format!("{f}.name"), "a variant without a grid needs a name")),
                    };
                    variants.push(build_variant(&cx, (&base, &file), name, &f, &common, None)?);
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
                        p => spec.limits.get(&g.muscle).is_some_and(|l| patch_values(l).iter().any(|(q, _)| *q == p)),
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
                        if g.parameter == GridParameter::Capacity {
                            check_capacity(&cx, &vf, x)?;
                        }
                        let mut ch = common.clone();
                        for &i in &idx {
                            ch.set(&base, i, g.parameter, x, &vf);
                        }
                        let point = format!("{label} {}={x}", g.parameter.name());
                        let name = match &spec.name {
                            Some(n) => format!("{n}: {point}"),
                            None => point,
                        };
                        let gp =
                            GridPoint { sweep: sweeps, muscle: g.muscle.clone(), parameter: g.parameter, value: x };
                        variants.push(build_variant(&cx, (&base, &file), name, &vf, &ch, Some(gp))?);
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
                            modified_loads: vec![],
                            patch: VariantSpec::default(),
                        },
                    );
                    0
                }
            },
        };
        if variants.len().saturating_mul(seeds.len()) > MAX_STUDY_JOBS {
            return Err(cx.err(
                "seeds",
                format!("{} variants × {} seeds is more than {MAX_STUDY_JOBS} jobs", variants.len(), seeds.len()),
            ));
        }
        Ok(Study {
            path: path.to_path_buf(),
            definition: def,
            base,
            base_file: file,
            variants,
            baseline,
            fingerprint,
            options,
            seeds,
            base_fingerprint,
            base_override: BaseOverride::None,
        })
    }

    /// Number of jobs (variants × seeds).
    pub fn total_jobs(&self) -> usize {
        self.variants.len() * self.seeds.len()
    }

    /// Job `index` (`variant × number of seeds + seed position`; `index < total_jobs()`).
    pub fn job(&self, index: usize) -> Job {
        let ns = self.seeds.len();
        Job { index, variant: index / ns, seed: self.seeds[index % ns] }
    }

    /// The job list: variants in order × seeds in order.
    pub fn jobs(&self) -> Vec<Job> {
        (0..self.total_jobs()).map(|i| self.job(i)).collect()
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
            seeds: self.seeds.clone(),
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
            total_jobs: self.total_jobs(),
        }
    }
}

/// The changes of one variant entry (without its grid): names resolved, `*` expanded, named
/// keys over `*`.
fn collect_changes(cx: &Cx, base: &Problem, base_file: &ProblemFile, f: &str, spec: &VariantSpec) -> Result<Changes> {
    let mut ch = Changes::default();
    let maps = [
        ("weights", GridParameter::Weight, &spec.weights),
        ("recruitment", GridParameter::Recruitment, &spec.recruitment),
        ("capacity", GridParameter::Capacity, &spec.capacity),
    ];
    for (key, param, map) in maps {
        for (name, &x) in star_first(map) {
            let field = format!("{f}.{key}.{name}");
            let idx = muscles_of(cx, base, &field, name)?;
            if param == GridParameter::Capacity {
                check_capacity(cx, &field, x)?;
            }
            for i in idx {
                ch.set(base, i, param, x, &field);
            }
        }
    }
    for (k, l) in spec.loads.iter().enumerate() {
        // As in a problem file: one load per name (else the last would silently win).
        if let Some(j) = spec.loads[..k].iter().position(|o| o.name() == l.name()) {
            return Err(cx.err(
                format!("{f}.loads[{k}].name"),
                format!("`{}` is also the name of loads[{j}]: load names must be unique", l.name()),
            ));
        }
        let at = match base_file.loads.iter().position(|b| b.name() == l.name()) {
            Some(j) => j,
            None => {
                base_file.loads.len()
                    + spec.loads[..k].iter().filter(|o| base_file.loads.iter().all(|b| b.name() != o.name())).count()
            }
        };
        if let Ok(serde_json::Value::Object(fields)) = serde_json::to_value(l) {
            for key in fields.keys() {
                ch.origin.insert(format!("loads[{at}].{key}"), format!("{f}.loads[{k}].{key}"));
            }
        }
        ch.loads.push(l.clone());
    }
    for (name, patch) in star_first(&spec.limits) {
        let lf = format!("{f}.limits.{name}");
        let values = patch_values(patch);
        if values.is_empty() {
            return Err(cx.err(
                &lf,
                "set at least one of a_min, a_max, force_min_frac, force_max_frac, lengthening_max_per_l_opt",
            ));
        }
        let idx = muscles_of(cx, base, &lf, name)?;
        for (param, x) in values {
            for &i in &idx {
                ch.set(base, i, param, x, &format!("{lf}.{}", param.name()));
            }
        }
    }
    Ok(ch)
}

/// The study field that set the problem-file field `file_field` (or the nearest enclosing
/// one: an error on `resolver.muscle_limits.SUPSP.a_min` when the study set `…a_max`).
fn origin_of<'a>(origin: &'a BTreeMap<String, String>, file_field: &str) -> Option<&'a String> {
    let mut prefix = file_field;
    loop {
        if let Some(f) = origin.get(prefix) {
            return Some(f);
        }
        let under = format!("{prefix}.");
        if let Some((_, f)) = origin.iter().find(|(k, _)| k.starts_with(&under)) {
            return Some(f);
        }
        prefix = &prefix[..prefix.rfind('.')?];
        if !prefix.contains('.') {
            return None;
        }
    }
}

/// Patch the base problem's file form with `ch`, validate it once, describe the changes.
fn build_variant(
    cx: &Cx,
    (base, base_file): (&Problem, &ProblemFile),
    name: String,
    field: &str,
    ch: &Changes,
    grid: Option<GridPoint>,
) -> Result<Variant> {
    let names: Vec<&str> = base.model.muscles.iter().map(|m| m.name.as_str()).collect();
    let mut file: ProblemFile = base_file.clone();
    let mut changes = Vec::new();
    for (&i, &w) in &ch.weights {
        file.resolver.weights.insert(names[i].to_string(), w);
        changes.push(format!("{} weight {w}", names[i]));
    }
    for (&i, &c) in &ch.recruitment {
        file.resolver.recruitment.insert(names[i].to_string(), c);
        changes.push(format!("{} recruitment {c}", names[i]));
    }
    for (&i, &s) in &ch.capacity {
        file.muscles[i].f_max *= s;
        changes.push(format!("{} capacity ×{s}", names[i]));
    }
    for (&i, patch) in &ch.limits {
        let entry = file.resolver.muscle_limits.entry(names[i].to_string()).or_default();
        for (param, x) in patch_values(patch) {
            if let Some(v) = param.limit_field(entry) {
                *v = Some(x);
            }
            changes.push(format!("{} {} {x}", names[i], param.name()));
        }
    }
    let mut modified_loads = Vec::new();
    for l in &ch.loads {
        match file.loads.iter_mut().find(|b| b.name() == l.name()) {
            Some(b) if b == l => continue,
            Some(b) => *b = l.clone(),
            None => file.loads.push(l.clone()),
        }
        modified_loads.push(l.name().to_string());
        changes.push(format!("load {}: {}", l.name(), l.describe()));
    }
    let problem = Problem::from_parsed(&file, &base.path).map_err(|e| match &e {
        SinewError::Invalid { field: ff, reason, .. } | SinewError::Parse { field: ff, reason, .. } => {
            match origin_of(&ch.origin, ff) {
                Some(sf) => cx.err(sf.clone(), format!("{reason} (the variant's `{ff}` in the base problem)")),
                None => cx.err(field, format!("the variant's problem is invalid: {e}")),
            }
        }
        _ => cx.err(field, format!("the variant's problem is invalid: {e}")),
    })?;
    let modified_muscles: Vec<usize> = (0..names.len())
        .filter(|&i| {
            problem.weights[i] != base.weights[i]
                || problem.recruitment[i] != base.recruitment[i]
                || problem.limits[i] != base.limits[i]
                || problem.model.muscles[i].hill != base.model.muscles[i].hill
        })
        .collect();
    Ok(Variant {
        name,
        problem,
        changes,
        modified_muscles,
        implicit: false,
        grid,
        modified_loads,
        patch: ch.patch(&names),
    })
}

/// FNV-1a (64 bit), fed piece by piece.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn feed(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The base problem's file form, the bytes of every file it read, the sinew version.
    fn feed_base(&mut self, base_file: &ProblemFile, base: &Problem) -> std::result::Result<(), String> {
        self.feed(serde_json::to_string(base_file).expect("problem files serialise").as_bytes());
        for input in &base.inputs {
            let bytes = match std::fs::read(input) {
                Ok(b) => b,
                // A problem built in code (`<memory>`): its file form is hashed above.
                Err(_) if *input == base.path => continue,
                Err(e) => {
                    return Err(format!(
                        "cannot read {} (read by the base problem) for the fingerprint: {e}",
                        input.display()
                    ))
                }
            };
            self.feed(b"\n");
            self.feed(&(bytes.len() as u64).to_le_bytes());
            self.feed(&bytes);
        }
        self.feed(b"\n");
        self.feed(env!("CARGO_PKG_VERSION").as_bytes());
        Ok(())
    }
    fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// FNV-1a (64 bit) of the definition, the base problem's file form, the bytes of every file
/// the base problem read and the sinew version.
fn fingerprint(cx: &Cx, def: &StudyFile, base_file: &ProblemFile, base: &Problem) -> Result<String> {
    let mut h = Fnv::new();
    h.feed(serde_json::to_string(def).expect("study definitions serialise").as_bytes());
    h.feed(b"\n");
    h.feed_base(base_file, base).map_err(|e| cx.err("base", e))?;
    Ok(h.hex())
}

/// Fingerprint of a base problem alone: FNV-1a (64 bit) of its file form, the bytes of every
/// file it read and the sinew version (a job's `base_fingerprint`). The error says which
/// file could not be read.
pub fn base_fingerprint(base_file: &ProblemFile, base: &Problem) -> std::result::Result<String, String> {
    let mut h = Fnv::new();
    h.feed_base(base_file, base)?;
    Ok(h.hex())
}

/// Why the base problem does not run with a study's settings.
pub(crate) enum BaseError {
    /// The duration rule (named as the study's fields).
    Duration(crate::error::FieldError),
    /// The base problem with the settings is invalid.
    Problem(SinewError),
    /// Its recruitment terms need another resolver.
    Recruitment(SinewError),
}

/// The base problem with a study's run settings (resolver, QP back end, duration, step),
/// validated again, its file form and the options of every run (the seed set per job).
pub(crate) fn study_base(
    settings: &StudyRunSettings,
    source: &ProblemSource,
) -> std::result::Result<(Problem, ProblemFile, SimOptions), BaseError> {
    let mut file = source.file.clone();
    if let Some(b) = settings.qp_backend {
        file.resolver.qp.backend = b;
    }
    file.resolver.kind = settings.resolver;
    file.simulation.t_end_s = settings.t_end_s.unwrap_or(file.simulation.t_end_s);
    file.simulation.dt_s = settings.dt_s.unwrap_or(file.simulation.dt_s);
    // The one duration rule (positive, dt ≤ t_end, the step cap), named as study fields.
    crate::sim::check_duration(file.simulation.t_end_s, file.simulation.dt_s).map_err(BaseError::Duration)?;
    let base = Problem::from_parsed(&file, &source.path).map_err(|e| match &e {
        SinewError::Invalid { field, .. } if field.starts_with("resolver.recruitment") => BaseError::Recruitment(e),
        _ => BaseError::Problem(e),
    })?;
    let mut options = base.sim_options();
    options.resolver = settings.resolver;
    // A motion reference lasts the motion unless the study says otherwise.
    options.t_end_s = settings.t_end_s.unwrap_or(options.t_end_s);
    Ok((base, file, options))
}

/// The problem of the variant `patch` (as [`Variant::patch`]) of a base problem with its
/// study's settings: the same problem the study built, or the error (fields named `patch.…`).
pub(crate) fn patched_problem(base: &Problem, base_file: &ProblemFile, patch: &VariantSpec) -> Result<Problem> {
    let cx = Cx { path: &base.path };
    let ch = collect_changes(&cx, base, base_file, "patch", patch)?;
    Ok(build_variant(&cx, (base, base_file), String::new(), "patch", &ch, None)?.problem)
}
