//! Problem files: the JSON schema ([`mod@file`]) and its validation into a [`Problem`].
//!
//! Validation happens once, here, at the boundary; every error names the file, the field
//! path and the reason. Inside the library the data can be trusted.

pub mod file;

use crate::control::{Backstepping, ControllerSettings, Reference};
use crate::error::{Result, SinewError};
use crate::math::DVec;
use crate::model::{Body, Chain, Geometry, HillMuscle, Joint, Model, Muscle, PathPoint};
use crate::resolver::{MuscleLimits, ResolverKind, ResolverSettings};
use crate::sim::{InitialPosture, SimulationSettings};
pub use file::ProblemFile;
use nalgebra::{Matrix3, Vector3};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Name reserved for the fixed world body in muscle paths.
pub const GROUND: &str = "ground";

/// A validated problem: the model plus every setting the run needs.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The file it came from (`<memory>` when built in code).
    pub path: PathBuf,
    /// Short name.
    pub name: String,
    /// The model.
    pub model: Model,
    /// Gains as written.
    pub controller_settings: ControllerSettings,
    /// The controller built from them.
    pub controller: Backstepping,
    /// The reference trajectory.
    pub reference: Reference,
    /// Initial posture rule.
    pub initial: InitialPosture,
    /// Resolver settings as written.
    pub resolver: ResolverSettings,
    /// Per-muscle weights `w` (file order).
    pub weights: DVec,
    /// Per-muscle recruitment `c` (file order).
    pub recruitment: DVec,
    /// Per-muscle limits (file order).
    pub limits: Vec<MuscleLimits>,
    /// Integration settings.
    pub simulation: SimulationSettings,
    /// The file form (kept so variants can be derived and re-validated).
    pub file: ProblemFile,
    /// Every file the problem read: the problem file itself and any reference table.
    pub inputs: Vec<PathBuf>,
}

struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> SinewError {
        SinewError::Invalid { path: self.path.to_path_buf(), field: field.into(), reason: reason.into() }
    }
    fn finite(&self, field: &str, x: f64) -> Result<f64> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be a finite number, got {x}")))
        }
    }
    fn positive(&self, field: &str, x: f64) -> Result<f64> {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be positive and finite, got {x}")))
        }
    }
    fn vec3(&self, field: &str, v: [f64; 3]) -> Result<Vector3<f64>> {
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), *x)?;
        }
        Ok(Vector3::from(v))
    }
}

/// Parse JSON text with field paths in errors.
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        SinewError::Parse { path: path.to_path_buf(), field, reason: e.into_inner().to_string() }
    })
}

/// Read a file to a string.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| SinewError::Io { path: path.to_path_buf(), action: "read", source })
}

impl Problem {
    /// Load and validate a problem file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Problem> {
        let path = path.as_ref();
        let text = read_text(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parse and validate JSON text; `path` names it in errors and anchors relative paths.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Problem> {
        let file: ProblemFile = parse_json(text, path)?;
        Self::from_parsed(file, path)
    }

    /// Validate an already parsed file.
    pub fn from_parsed(file: ProblemFile, path: &Path) -> Result<Problem> {
        let cx = Ctx { path };
        if file.name.trim().is_empty() {
            return Err(cx.err("name", "must not be empty"));
        }
        let gravity = cx.vec3("gravity", file.gravity)?;
        // Joints.
        if file.joints.is_empty() {
            return Err(cx.err("joints", "needs at least one joint"));
        }
        let mut joint_index = HashMap::new();
        let mut joints = Vec::new();
        for (i, j) in file.joints.iter().enumerate() {
            let f = format!("joints[{i}]");
            if joint_index.insert(j.name.clone(), i).is_some() {
                return Err(cx.err(format!("{f}.name"), format!("duplicate joint name `{}`", j.name)));
            }
            let origin = cx.vec3(&format!("{f}.origin"), j.origin)?;
            let axis = cx.vec3(&format!("{f}.axis"), j.axis)?;
            if axis.norm() < 1e-12 {
                return Err(cx.err(format!("{f}.axis"), "must be a non-zero vector"));
            }
            joints.push(Joint { name: j.name.clone(), origin, axis: axis.normalize() });
        }
        let n = joints.len();
        // Bodies.
        let mut body_joint: HashMap<String, (usize, Vector3<f64>)> = HashMap::new();
        let mut bodies = Vec::new();
        for (i, b) in file.bodies.iter().enumerate() {
            let f = format!("bodies[{i}]");
            if b.name == GROUND {
                return Err(cx.err(format!("{f}.name"), "`ground` is reserved for the fixed world"));
            }
            let joint = *joint_index.get(&b.joint).ok_or_else(|| {
                cx.err(
                    format!("{f}.joint"),
                    format!("unknown joint `{}` (known: {})", b.joint, names(file.joints.iter().map(|j| &j.name))),
                )
            })?;
            let origin = cx.vec3(&format!("{f}.origin"), b.origin)?;
            let mass = cx.positive(&format!("{f}.mass"), b.mass)?;
            let com = cx.vec3(&format!("{f}.com"), b.com)?;
            let ii = b.inertia;
            for (k, x) in [ii.ixx, ii.iyy, ii.izz, ii.ixy, ii.ixz, ii.iyz].iter().enumerate() {
                cx.finite(&format!("{f}.inertia.{}", ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"][k]), *x)?;
            }
            let inertia = Matrix3::new(ii.ixx, ii.ixy, ii.ixz, ii.ixy, ii.iyy, ii.iyz, ii.ixz, ii.iyz, ii.izz);
            if inertia.cholesky().is_none() {
                return Err(cx.err(format!("{f}.inertia"), "the inertia tensor must be positive definite"));
            }
            if body_joint.insert(b.name.clone(), (joint, origin)).is_some() {
                return Err(cx.err(format!("{f}.name"), format!("duplicate body name `{}`", b.name)));
            }
            bodies.push(Body { name: b.name.clone(), joint, origin, mass, com, inertia });
        }
        if bodies.is_empty() {
            return Err(cx.err("bodies", "needs at least one body"));
        }
        let chain = Chain::new(joints, bodies, gravity);
        // Muscles.
        let d = &file.muscle_defaults;
        cx.positive("muscle_defaults.strain_at_f_max", d.strain_at_f_max)?;
        cx.positive("muscle_defaults.force_length_width", d.force_length_width)?;
        cx.positive("muscle_defaults.fv_shape_a", d.fv_shape_a)?;
        cx.positive("muscle_defaults.v_max_per_l_opt", d.v_max_per_l_opt)?;
        if !(d.fv_g_max.is_finite() && d.fv_g_max > 1.0) {
            return Err(cx.err("muscle_defaults.fv_g_max", format!("must be finite and > 1, got {}", d.fv_g_max)));
        }
        if file.muscles.is_empty() {
            return Err(cx.err("muscles", "needs at least one muscle"));
        }
        let mut muscles = Vec::new();
        let mut seen = HashMap::new();
        for (i, ms) in file.muscles.iter().enumerate() {
            let f = format!("muscles[{i}]");
            if seen.insert(ms.name.clone(), i).is_some() {
                return Err(cx.err(format!("{f}.name"), format!("duplicate muscle name `{}`", ms.name)));
            }
            let l_opt = cx.positive(&format!("{f}.l_opt"), ms.l_opt)?;
            let hill = HillMuscle {
                f_max: cx.positive(&format!("{f}.f_max"), ms.f_max)?,
                l_opt,
                l_slack: cx.positive(&format!("{f}.l_slack"), ms.l_slack)?,
                v_max: match ms.v_max {
                    Some(v) => cx.positive(&format!("{f}.v_max"), v)?,
                    None => d.v_max_per_l_opt * l_opt,
                },
                strain_at_f_max: match ms.strain_at_f_max {
                    Some(v) => cx.positive(&format!("{f}.strain_at_f_max"), v)?,
                    None => d.strain_at_f_max,
                },
                force_length_width: d.force_length_width,
                fv_shape_a: d.fv_shape_a,
                fv_g_max: d.fv_g_max,
                parallel: ms.parallel_element.or(d.parallel_element),
            };
            if let Some(pe) = hill.parallel {
                cx.positive(&format!("{f}.parallel_element.onset"), pe.onset)?;
                cx.positive(&format!("{f}.parallel_element.width"), pe.width)?;
            }
            if let Some(p) = ms.pennation_deg {
                cx.finite(&format!("{f}.pennation_deg"), p)?;
            }
            let geometry = match (&ms.path, &ms.constant_moment_arms) {
                (Some(_), Some(_)) | (None, None) => {
                    return Err(cx.err(&f, "give exactly one of `path` and `constant_moment_arms`"))
                }
                (Some(path), None) => {
                    if path.len() < 2 {
                        return Err(cx.err(format!("{f}.path"), "needs at least two points"));
                    }
                    let mut pts = Vec::new();
                    for (k, pp) in path.iter().enumerate() {
                        let pf = format!("{f}.path[{k}]");
                        let local = cx.vec3(&format!("{pf}.point"), pp.point)?;
                        pts.push(if pp.body == GROUND {
                            PathPoint { frame: None, local }
                        } else {
                            let (j, origin) = *body_joint.get(&pp.body).ok_or_else(|| {
                                cx.err(
                                    format!("{pf}.body"),
                                    format!(
                                        "unknown body `{}` (known: ground, {})",
                                        pp.body,
                                        names(file.bodies.iter().map(|b| &b.name))
                                    ),
                                )
                            })?;
                            PathPoint { frame: Some(j), local: origin + local }
                        });
                    }
                    Geometry::Path(pts)
                }
                (None, Some(c)) => {
                    if c.moment_arms.len() != n {
                        return Err(cx.err(
                            format!("{f}.constant_moment_arms.moment_arms"),
                            format!("has {} values, the model has {n} joints", c.moment_arms.len()),
                        ));
                    }
                    for (k, r) in c.moment_arms.iter().enumerate() {
                        cx.finite(&format!("{f}.constant_moment_arms.moment_arms[{k}]"), *r)?;
                    }
                    Geometry::ConstantArms {
                        length_at_zero: cx
                            .positive(&format!("{f}.constant_moment_arms.length_at_zero"), c.length_at_zero)?,
                        moment_arms: c.moment_arms.clone(),
                    }
                }
            };
            muscles.push(Muscle { name: ms.name.clone(), geometry, hill });
        }
        let model = Model { name: file.name.clone(), chain, muscles };
        // Zero-length paths: check every segment at q = 0.
        let q0 = vec![0.0; n];
        let frames = model.chain.frames(&q0);
        for (i, mu) in model.muscles.iter().enumerate() {
            if let Geometry::Path(pts) = &mu.geometry {
                let w = |p: &PathPoint| match p.frame {
                    None => p.local,
                    Some(k) => frames.origin[k] + frames.rot[k] * p.local,
                };
                for k in 1..pts.len() {
                    if (w(&pts[k]) - w(&pts[k - 1])).norm() < 1e-9 {
                        return Err(cx.err(
                            format!("muscles[{i}].path[{k}]"),
                            format!(
                                "coincides with the previous point: muscle `{}` has a zero-length segment",
                                mu.name
                            ),
                        ));
                    }
                }
            }
        }
        let controller = Backstepping::new(&file.controller, n).map_err(|(f, r)| cx.err(f, r))?;
        let reference = Reference::from_spec(&file.reference, n, path)?;
        match &file.initial_state {
            InitialPosture::Fixed { q_deg } => {
                if q_deg.len() != n {
                    return Err(
                        cx.err("initial_state.q_deg", format!("has {} values, the model has {n} joints", q_deg.len()))
                    );
                }
                for (k, x) in q_deg.iter().enumerate() {
                    cx.finite(&format!("initial_state.q_deg[{k}]"), *x)?;
                }
            }
            InitialPosture::RandomAroundTarget { spread_deg } => {
                if !(spread_deg.is_finite() && *spread_deg >= 0.0) {
                    return Err(cx.err("initial_state.spread_deg", "must be finite and ≥ 0"));
                }
            }
            InitialPosture::ReferenceStart => {}
        }
        let (weights, recruitment, limits) = resolver_vectors(&cx, &model, &file.resolver)?;
        let sim = &file.simulation;
        cx.positive("simulation.dt_s", sim.dt_s)?;
        cx.positive("simulation.t_end_s", sim.t_end_s)?;
        if sim.dt_s > sim.t_end_s {
            return Err(cx.err("simulation.dt_s", "must not exceed t_end_s"));
        }
        let mut inputs = vec![path.to_path_buf()];
        if let crate::control::ReferenceSpec::Table { file: table } = &file.reference {
            inputs.push(path.parent().unwrap_or(Path::new(".")).join(table));
        }
        Ok(Problem {
            inputs,
            path: path.to_path_buf(),
            name: file.name.clone(),
            model,
            controller_settings: file.controller.clone(),
            controller,
            reference,
            initial: file.initial_state.clone(),
            resolver: file.resolver.clone(),
            weights,
            recruitment,
            limits,
            simulation: file.simulation.clone(),
            file,
        })
    }
}

fn names<'a>(it: impl Iterator<Item = &'a String>) -> String {
    it.map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
}

/// Key of a per-muscle map that applies to every muscle (a named key overrides it).
const ALL: &str = "*";

/// Keys of a per-muscle map with `*` first (named keys override it), and the muscles each
/// names; an unknown name is an error naming the field.
fn keyed<'m, T>(
    cx: &Ctx,
    model: &Model,
    field: &str,
    map: &'m BTreeMap<String, T>,
) -> Result<Vec<(&'m String, &'m T, Vec<usize>)>> {
    let ordered = map.iter().filter(|(k, _)| *k == ALL).chain(map.iter().filter(|(k, _)| *k != ALL));
    let mut out = Vec::new();
    for (name, x) in ordered {
        let idx = if name == ALL {
            (0..model.n_muscles()).collect()
        } else {
            vec![model.muscle_index(name).ok_or_else(|| {
                cx.err(
                    format!("{field}.{name}"),
                    format!(
                        "unknown muscle `{name}` (known: {}, or `*` for all)",
                        names(model.muscles.iter().map(|m| &m.name))
                    ),
                )
            })?]
        };
        out.push((name, x, idx));
    }
    Ok(out)
}

fn per_muscle(
    cx: &Ctx,
    model: &Model,
    field: &str,
    map: &BTreeMap<String, f64>,
    default: f64,
    check: fn(f64) -> bool,
    rule: &str,
) -> Result<DVec> {
    let mut v = DVec::from_element(model.n_muscles(), default);
    for (name, x, idx) in keyed(cx, model, field, map)? {
        if !check(*x) {
            return Err(cx.err(format!("{field}.{name}"), format!("{rule}, got {x}")));
        }
        for i in idx {
            v[i] = *x;
        }
    }
    Ok(v)
}

fn resolver_vectors(cx: &Ctx, model: &Model, r: &ResolverSettings) -> Result<(DVec, DVec, Vec<MuscleLimits>)> {
    let w = per_muscle(
        cx,
        model,
        "resolver.weights",
        &r.weights,
        1.0,
        |x| x.is_finite() && x > 0.0,
        "weights must be positive and finite",
    )?;
    let c = per_muscle(
        cx,
        model,
        "resolver.recruitment",
        &r.recruitment,
        0.0,
        |x| x.is_finite() && x >= 0.0,
        "recruitment terms must be finite and ≥ 0",
    )?;
    if r.kind == ResolverKind::Pinv && !r.recruitment.is_empty() {
        return Err(cx.err(
            "resolver.recruitment",
            "recruitment terms need the QP resolver (`resolver.kind` is `pinv`, which ignores them)",
        ));
    }
    check_limits(cx, "resolver.limits", &r.limits, None)?;
    if let Some(h) = r.limits.lookahead_s {
        cx.positive("resolver.limits.lookahead_s", h)?;
    }
    if !(r.pinv.rel_cutoff.is_finite() && r.pinv.rel_cutoff >= 0.0 && r.pinv.rel_cutoff < 1.0) {
        return Err(cx.err("resolver.pinv.rel_cutoff", "must be in [0, 1)"));
    }
    // Precedence: `limits` < `muscle_limits["*"]` < `muscle_limits[name]`.
    let mut limits = vec![r.limits.clone(); model.n_muscles()];
    let mut set_by: Vec<Option<&String>> = vec![None; model.n_muscles()];
    for (name, patch, idx) in keyed(cx, model, "resolver.muscle_limits", &r.muscle_limits)? {
        for i in idx {
            patch.apply(&mut limits[i]);
            set_by[i] = Some(name);
        }
    }
    for (i, l) in limits.iter().enumerate() {
        if let Some(name) = set_by[i] {
            let f = format!("resolver.muscle_limits.{name}");
            check_limits(cx, &f, l, Some(&model.muscles[i].name))?;
        }
    }
    Ok((w, c, limits))
}

/// The rules for one muscle's (or the global) limits; `field` names the map entry.
fn check_limits(cx: &Ctx, f: &str, l: &MuscleLimits, muscle: Option<&str>) -> Result<()> {
    let of = muscle.map_or(String::new(), |m| format!(" for `{m}`"));
    if !(l.a_min.is_finite() && l.a_max.is_finite() && 0.0 <= l.a_min && l.a_min < l.a_max) {
        return Err(cx.err(
            format!("{f}.a_min"),
            format!("need 0 ≤ a_min < a_max{of}, got a_min = {}, a_max = {}", l.a_min, l.a_max),
        ));
    }
    if !(l.force_min_frac.is_finite()
        && l.force_max_frac.is_finite()
        && 0.0 <= l.force_min_frac
        && l.force_min_frac < l.force_max_frac)
    {
        return Err(cx.err(
            format!("{f}.force_min_frac"),
            format!("need 0 ≤ force_min_frac < force_max_frac{of}, got {} and {}", l.force_min_frac, l.force_max_frac),
        ));
    }
    cx.positive(&format!("{f}.lengthening_max_per_l_opt"), l.lengthening_max_per_l_opt)?;
    Ok(())
}
