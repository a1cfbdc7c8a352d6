//! Problem files: the JSON schema ([`mod@file`]) and its validation into a [`Problem`].
//!
//! Validation happens once, here, at the boundary; every error names the file, the field
//! path and the reason. Inside the library the data can be trusted.

pub mod file;

use crate::control::ReferenceSpec;
use crate::control::{Backstepping, ControllerSettings, Reference};
use crate::error::{Result, SinewError};
use crate::math::DVec;
use crate::model::curves::Millard2012;
use crate::model::{
    AuthorsCurves, Body, CurveFamily, Curves, Geometry, HillMuscle, Joint, JointKind, Model, Muscle, OpenSimCurves,
    OpenSimFamily, ParallelElement, PathPoint, Tree,
};
use crate::resolver::{MuscleLimits, ResolverSettings};
use crate::sim::{InitialPosture, SimulationSettings};
use crate::static_opt::StaticOptSettings;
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
    /// Static-optimisation settings (initial state, reports, effort resolver).
    pub static_opt: StaticOptSettings,
    /// Every file the problem read (the problem file itself, a reference table): a study's
    /// fingerprint hashes their contents.
    pub inputs: Vec<PathBuf>,
    /// The file form (kept so variants can be derived and re-validated).
    pub file: ProblemFile,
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

/// Parse JSON text with field paths in errors; text after the value is an error.
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let field = e.path().to_string();
        SinewError::Parse { path: path.to_path_buf(), field, reason: e.into_inner().to_string() }
    })?;
    // Nothing but white space may follow the object (e.g. a merge-conflict marker).
    de.end().map_err(|e| SinewError::Parse {
        path: path.to_path_buf(),
        field: ".".into(),
        reason: format!("unexpected text after the JSON value: {e}"),
    })?;
    Ok(value)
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

    /// Validate an already parsed file: the one validation path of every problem (a study
    /// variant is a patch of the file form validated here once).
    pub fn from_parsed(file: ProblemFile, path: &Path) -> Result<Problem> {
        let cx = Ctx { path };
        check_path_component(&cx, "name", &file.name)?;
        let gravity = cx.vec3("gravity", file.gravity)?;
        // Joints (names first: bodies refer to them, joints refer to bodies).
        if file.joints.is_empty() {
            return Err(cx.err("joints", "needs at least one joint"));
        }
        let mut joint_index = HashMap::new();
        for (i, j) in file.joints.iter().enumerate() {
            check_name(&cx, &format!("joints[{i}].name"), &j.name)?;
            if joint_index.insert(j.name.clone(), i).is_some() {
                return Err(cx.err(format!("joints[{i}].name"), format!("duplicate joint name `{}`", j.name)));
            }
        }
        // Bodies.
        let mut body_index: HashMap<String, usize> = HashMap::new();
        let mut bodies = Vec::new();
        for (i, b) in file.bodies.iter().enumerate() {
            let f = format!("bodies[{i}]");
            check_name(&cx, &format!("{f}.name"), &b.name)?;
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
            let rotation = match b.orientation {
                None => None,
                Some(o) => Some(body_fixed_xyz(cx.vec3(&format!("{f}.orientation"), o)?)),
            };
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
            if body_index.insert(b.name.clone(), bodies.len()).is_some() {
                return Err(cx.err(format!("{f}.name"), format!("duplicate body name `{}`", b.name)));
            }
            bodies.push(Body { name: b.name.clone(), joint, origin, rotation, mass, com, inertia });
        }
        if bodies.is_empty() {
            return Err(cx.err("bodies", "needs at least one body"));
        }
        let known_bodies = || format!("ground, {}", names(file.bodies.iter().map(|b| &b.name)));
        // Joints, now that the bodies they may hang from are known.
        let mut joints = Vec::new();
        for (i, j) in file.joints.iter().enumerate() {
            let f = format!("joints[{i}]");
            let origin = cx.vec3(&format!("{f}.origin"), j.origin)?;
            let own = match j.orientation {
                None => None,
                Some(o) => Some(body_fixed_xyz(cx.vec3(&format!("{f}.orientation"), o)?)),
            };
            let axis = match (j.kind, j.axis) {
                (JointKind::Fixed, None) => Vector3::z(),
                (_, Some(a)) => unit_axis(&cx, &format!("{f}.axis"), a)?,
                (k, None) => return Err(cx.err(format!("{f}.axis"), format!("a {} joint needs an axis", k.name()))),
            };
            // Placement in the parent joint's frame.
            let (parent, origin, rotation) = match j.parent.as_deref() {
                None => (i.checked_sub(1), origin, own),
                Some(GROUND) => (None, origin, own),
                Some(name) => {
                    let b = &bodies[*body_index.get(name).ok_or_else(|| {
                        cx.err(format!("{f}.parent"), format!("unknown body `{name}` (known: {})", known_bodies()))
                    })?];
                    if b.joint >= i {
                        return Err(cx.err(
                            format!("{f}.parent"),
                            format!(
                                "body `{name}` is carried by joint `{}`, which must come before joint `{}` (list parents first)",
                                file.joints[b.joint].name, j.name
                            ),
                        ));
                    }
                    let rotation = match (&b.rotation, own) {
                        (None, r) => r,
                        (Some(rb), None) => Some(*rb),
                        (Some(rb), Some(r)) => Some(rb * r),
                    };
                    (Some(b.joint), b.to_joint_frame(&origin), rotation)
                }
            };
            joints.push(Joint { name: j.name.clone(), kind: j.kind, parent, origin, rotation, axis, coordinate: None });
        }
        let tree = Tree::new(joints, bodies, gravity);
        let n = tree.dof();
        if n == 0 {
            return Err(cx.err("joints", "needs at least one joint with a coordinate (revolute or prismatic)"));
        }
        // Muscles.
        let d = &file.muscle_defaults;
        cx.positive("muscle_defaults.strain_at_f_max", d.strain_at_f_max)?;
        cx.positive("muscle_defaults.force_length_width", d.force_length_width)?;
        cx.positive("muscle_defaults.fv_shape_a", d.fv_shape_a)?;
        cx.positive("muscle_defaults.v_max_per_l_opt", d.v_max_per_l_opt)?;
        if !(d.fv_g_max.is_finite() && d.fv_g_max > 1.0) {
            return Err(cx.err("muscle_defaults.fv_g_max", "must be finite and > 1"));
        }
        if let Some(pe) = d.parallel_element {
            check_parallel(&cx, "muscle_defaults.parallel_element", &pe)?;
        }
        let family_err = |at: &str, (field, why): (String, String)| cx.err(format!("{at}.{field}"), why);
        d.thelen2003.validate().map_err(|e| family_err("muscle_defaults.thelen2003", e))?;
        d.degroote2016.validate().map_err(|e| family_err("muscle_defaults.degroote2016", e))?;
        d.millard2012.validate().map_err(|e| family_err("muscle_defaults.millard2012", e))?;
        if file.muscles.is_empty() {
            return Err(cx.err("muscles", "needs at least one muscle"));
        }
        let mut muscles: Vec<Muscle> = Vec::new();
        for (i, ms) in file.muscles.iter().enumerate() {
            let f = format!("muscles[{i}]");
            check_name(&cx, &format!("{f}.name"), &ms.name)?;
            if ms.name == crate::ALL_MUSCLES {
                return Err(cx.err(format!("{f}.name"), "`*` stands for every muscle and cannot name one"));
            }
            if muscles.iter().any(|m| m.name == ms.name) {
                return Err(cx.err(format!("{f}.name"), format!("duplicate muscle name `{}`", ms.name)));
            }
            let l_opt = cx.positive(&format!("{f}.l_opt"), ms.l_opt)?;
            if let Some(pe) = ms.parallel_element {
                check_parallel(&cx, &format!("{f}.parallel_element"), &pe)?;
            }
            let family = ms.model.unwrap_or(d.model);
            let pennation_rad = match ms.pennation_deg {
                Some(p) if family != CurveFamily::Authors => {
                    if !(p.is_finite() && (0.0..90.0).contains(&p)) {
                        return Err(cx.err(format!("{f}.pennation_deg"), format!("must be in [0, 90), got {p}")));
                    }
                    p.to_radians()
                }
                _ => 0.0,
            };
            let given = [
                ("thelen2003", ms.thelen2003.is_some(), CurveFamily::Thelen2003),
                ("degroote2016", ms.degroote2016.is_some(), CurveFamily::DeGroote2016),
                ("millard2012", ms.millard2012.is_some(), CurveFamily::Millard2012),
            ];
            for (key, set, fam) in given {
                if set && fam != family {
                    return Err(cx.err(
                        format!("{f}.{key}"),
                        format!("is for `{key}` muscles, this one is `{}`", family.name()),
                    ));
                }
            }
            if family != CurveFamily::Authors {
                for (key, set) in [
                    ("strain_at_f_max", ms.strain_at_f_max.is_some()),
                    ("parallel_element", ms.parallel_element.is_some()),
                ] {
                    if set {
                        return Err(cx.err(
                            format!("{f}.{key}"),
                            format!("belongs to the `authors` family; `{}` muscles take their tendon and passive curves from `{}`", family.name(), family.name()),
                        ));
                    }
                }
            }
            let opensim = |family: OpenSimFamily| Curves::OpenSim(OpenSimCurves { family, pennation_rad });
            let curves = match family {
                CurveFamily::Thelen2003 => {
                    let p = ms.thelen2003.unwrap_or(d.thelen2003);
                    p.validate().map_err(|e| family_err(&format!("{f}.thelen2003"), e))?;
                    opensim(OpenSimFamily::Thelen2003(p))
                }
                CurveFamily::DeGroote2016 => {
                    let p = ms.degroote2016.unwrap_or(d.degroote2016);
                    p.validate().map_err(|e| family_err(&format!("{f}.degroote2016"), e))?;
                    opensim(OpenSimFamily::DeGroote2016(p))
                }
                CurveFamily::Millard2012 => {
                    let p = ms.millard2012.unwrap_or(d.millard2012);
                    let m = Millard2012::new(&p).map_err(|e| family_err(&format!("{f}.millard2012"), e))?;
                    opensim(OpenSimFamily::Millard2012(Box::new(m)))
                }
                CurveFamily::Authors => Curves::Authors(AuthorsCurves {
                    strain_at_f_max: match ms.strain_at_f_max {
                        Some(v) => cx.positive(&format!("{f}.strain_at_f_max"), v)?,
                        None => d.strain_at_f_max,
                    },
                    force_length_width: d.force_length_width,
                    fv_shape_a: d.fv_shape_a,
                    fv_g_max: d.fv_g_max,
                    parallel: ms.parallel_element.or(d.parallel_element),
                }),
            };
            let hill = HillMuscle {
                f_max: cx.positive(&format!("{f}.f_max"), ms.f_max)?,
                l_opt,
                l_slack: cx.positive(&format!("{f}.l_slack"), ms.l_slack)?,
                v_max: match ms.v_max {
                    Some(v) => cx.positive(&format!("{f}.v_max"), v)?,
                    None => d.v_max_per_l_opt * l_opt,
                },
                curves,
            };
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
                            let b = &tree.bodies[*body_index.get(&pp.body).ok_or_else(|| {
                                cx.err(
                                    format!("{pf}.body"),
                                    format!("unknown body `{}` (known: {})", pp.body, known_bodies()),
                                )
                            })?];
                            PathPoint { frame: Some(b.joint), local: b.to_joint_frame(&local) }
                        });
                    }
                    Geometry::Path(pts)
                }
                (None, Some(c)) => {
                    if c.moment_arms.len() != n {
                        return Err(cx.err(
                            format!("{f}.constant_moment_arms.moment_arms"),
                            format!("has {} values, the model has {n} coordinates", c.moment_arms.len()),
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
        let model = Model { name: file.name.clone(), tree, muscles };
        // Zero-length paths: check every segment at q = 0.
        let q0 = vec![0.0; n];
        let frames = model.tree.frames(&q0);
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
        let mut inputs = vec![path.to_path_buf()];
        if let ReferenceSpec::Table { file: table } = &file.reference {
            inputs.push(path.parent().unwrap_or(Path::new(".")).join(table));
        }
        match &file.initial_state {
            InitialPosture::Fixed { q_deg } => {
                if q_deg.len() != n {
                    return Err(cx.err(
                        "initial_state.q_deg",
                        format!("has {} values, the model has {n} coordinates", q_deg.len()),
                    ));
                }
                for (k, x) in q_deg.iter().enumerate() {
                    cx.finite(&format!("initial_state.q_deg[{k}]"), *x)?;
                }
            }
            InitialPosture::RandomAroundTarget { spread_deg } => {
                if !(spread_deg.is_finite() && *spread_deg >= 0.0 && *spread_deg <= MAX_SPREAD_DEG) {
                    return Err(cx.err(
                        "initial_state.spread_deg",
                        format!("must be finite and in [0, {MAX_SPREAD_DEG}], got {spread_deg}"),
                    ));
                }
            }
            InitialPosture::ReferenceStart {} => {}
        }
        file.resolver.validate().map_err(|(f, r)| cx.err(format!("resolver.{f}"), r))?;
        let (weights, recruitment, limits) = resolver_vectors(&cx, &model, &file.resolver)?;
        if !file.resolver.kind.supports_recruitment() && recruitment.iter().any(|c| *c != 0.0) {
            return Err(cx.err(
                "resolver.recruitment",
                format!(
                    "recruitment terms need a QP resolver; the `{}` resolver has no linear term and would ignore them",
                    file.resolver.kind
                ),
            ));
        }
        file.simulation.validate().map_err(|(f, r)| cx.err(format!("simulation.{f}"), r))?;
        Ok(Problem {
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
            static_opt: file.static_optimization.clone(),
            inputs,
            file,
        })
    }
}

/// Largest accepted half-width of the random initial posture (deg): a full turn either way.
pub const MAX_SPREAD_DEG: f64 = 180.0;

/// Characters a name may not contain: they separate or quote fields in the CSV and `.sto`
/// outputs (or are control characters).
fn bad_name_char(c: char) -> bool {
    matches!(c, ',' | ';' | '"' | '\'' | '\t') || c.is_control()
}

/// Joint, body and muscle names become CSV/`.sto` column names: non-empty, no separators,
/// quotes or control characters, no surrounding spaces.
fn check_name(cx: &Ctx, field: &str, name: &str) -> Result<()> {
    if name.trim().is_empty() {
        return Err(cx.err(field, "must not be empty"));
    }
    if name.trim() != name {
        return Err(cx.err(field, format!("`{name}` has leading or trailing spaces")));
    }
    if let Some(c) = name.chars().find(|c| bad_name_char(*c)) {
        return Err(cx.err(
            field,
            format!("`{}` contains {c:?}; names become column names, so separators (, ; tab), quotes and control characters are not allowed", name.escape_debug()),
        ));
    }
    Ok(())
}

/// The problem name becomes an output folder name: one path component.
fn check_path_component(cx: &Ctx, field: &str, name: &str) -> Result<()> {
    check_name(cx, field, name)?;
    if name.contains('/') || name.contains('\\') || name == "." || name == ".." {
        return Err(cx.err(
            field,
            format!(
                "`{name}` is used as a folder name and must be a single path component (no `/`, `\\`, `.` or `..`)"
            ),
        ));
    }
    Ok(())
}

fn check_parallel(cx: &Ctx, field: &str, pe: &ParallelElement) -> Result<()> {
    cx.positive(&format!("{field}.onset"), pe.onset)?;
    cx.positive(&format!("{field}.width"), pe.width)?;
    Ok(())
}

/// A non-zero finite axis, normalised without overflow (scaled by its largest entry first).
fn unit_axis(cx: &Ctx, field: &str, a: [f64; 3]) -> Result<Vector3<f64>> {
    let v = cx.vec3(field, a)?;
    let scale = v.amax();
    if scale == 0.0 {
        return Err(cx.err(field, "must be a non-zero vector"));
    }
    Ok((v / scale).normalize())
}

/// Rotation matrix of body-fixed X-Y-Z rotations (rad): `R = Rx(a) Ry(b) Rz(c)`, as OpenSim's
/// frame `orientation`.
pub fn body_fixed_xyz(o: Vector3<f64>) -> Matrix3<f64> {
    let r = |axis: Vector3<f64>, t: f64| {
        *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), t).matrix()
    };
    r(Vector3::x(), o.x) * r(Vector3::y(), o.y) * r(Vector3::z(), o.z)
}

fn names<'a>(it: impl Iterator<Item = &'a String>) -> String {
    it.map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
}

/// A per-muscle value from a map keyed by muscle name or `*` (every muscle; a named key
/// overrides it); `default` for muscles not given.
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
    let ordered = map
        .iter()
        .filter(|(k, _)| *k == crate::ALL_MUSCLES)
        .chain(map.iter().filter(|(k, _)| *k != crate::ALL_MUSCLES));
    for (name, x) in ordered {
        if !check(*x) {
            return Err(cx.err(format!("{field}.{name}"), format!("{rule}, got {x}")));
        }
        if name == crate::ALL_MUSCLES {
            v.fill(*x);
        } else {
            v[muscle_of(cx, model, field, name)?] = *x;
        }
    }
    Ok(v)
}

fn muscle_of(cx: &Ctx, model: &Model, field: &str, name: &str) -> Result<usize> {
    model.muscle_index(name).ok_or_else(|| {
        cx.err(
            format!("{field}.{name}"),
            format!("unknown muscle `{name}` (known: *, {})", names(model.muscles.iter().map(|m| &m.name))),
        )
    })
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
    let field = "resolver.muscle_limits";
    let star = r.muscle_limits.get(crate::ALL_MUSCLES).cloned().unwrap_or_default();
    // Every entry alone on the global limits, so that an error names the entry that broke a rule.
    for (name, patch) in &r.muscle_limits {
        if name != crate::ALL_MUSCLES {
            muscle_of(cx, model, field, name)?;
        }
        patch.apply(&r.limits).validate().map_err(|(f, why)| cx.err(format!("{field}.{name}.{f}"), why))?;
    }
    let mut limits = Vec::with_capacity(model.n_muscles());
    for mu in &model.muscles {
        let patch = match r.muscle_limits.get(&mu.name) {
            Some(own) => star.overlay(own),
            None => star.clone(),
        };
        let l = patch.apply(&r.limits);
        l.validate()
            .map_err(|(f, why)| cx.err(format!("{field}.{}.{f}", mu.name), format!("{why} (with `*` applied)")))?;
        limits.push(l);
    }
    Ok((w, c, limits))
}
