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
    AuthorsCurves, Body, CoordinateFunction, CurveFamily, Curves, Geometry, HillMuscle, Joint, JointKind, Model,
    Muscle, OpenSimCurves, OpenSimFamily, ParallelElement, PathPoint, PointKind, Tree,
};
use crate::model::MuscleLimits;
use crate::resolver::ResolverSettings;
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
    /// External loads (empty: no machine acts on the body).
    pub loads: crate::loads::Loads,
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
            if !(b.mass.is_finite() && b.mass >= 0.0) {
                return Err(cx.err(
                    format!("{f}.mass"),
                    format!("must be positive (or 0 for a massless frame) and finite, got {}", b.mass),
                ));
            }
            let mass = b.mass;
            let com = cx.vec3(&format!("{f}.com"), b.com)?;
            let ii = b.inertia;
            for (k, x) in [ii.ixx, ii.iyy, ii.izz, ii.ixy, ii.ixz, ii.iyz].iter().enumerate() {
                cx.finite(&format!("{f}.inertia.{}", ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"][k]), *x)?;
            }
            let inertia = Matrix3::new(ii.ixx, ii.ixy, ii.ixz, ii.ixy, ii.iyy, ii.iyz, ii.ixz, ii.iyz, ii.izz);
            let eig = inertia.symmetric_eigenvalues();
            let tol = 1e-12 * inertia.amax().max(1e-300);
            if eig.iter().any(|e| *e < -tol) {
                return Err(cx.err(format!("{f}.inertia"), "the inertia tensor must be positive definite (or at least semidefinite, as a slender or point body): it has a negative eigenvalue"));
            }
            if mass == 0.0 && inertia.amax() != 0.0 {
                return Err(cx.err(format!("{f}.inertia"), "a massless body must have zero inertia"));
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
        // Wrap objects, by name: (body index, spec).
        let mut wrap_objects: BTreeMap<String, (usize, &file::WrapObjectSpec)> = BTreeMap::new();
        for (i, b) in file.bodies.iter().enumerate() {
            for (k, w) in b.wrap_objects.iter().enumerate() {
                check_name(&cx, &format!("bodies[{i}].wrap_objects[{k}].name"), &w.name)?;
                if wrap_objects.insert(w.name.clone(), (i, w)).is_some() {
                    return Err(cx.err(
                        format!("bodies[{i}].wrap_objects[{k}].name"),
                        format!("duplicate wrap object name `{}`", w.name),
                    ));
                }
            }
        }
        // Joints, now that the bodies they may hang from are known.
        let coords = Coordinates::new(&cx, &file)?;
        let mut joints = Vec::new();
        for (i, j) in file.joints.iter().enumerate() {
            let f = format!("joints[{i}]");
            let axis_fn = match &j.function {
                None => None,
                Some(spec) => {
                    Some(CoordinateFunction::from_spec(spec).map_err(|why| cx.err(format!("{f}.function"), why))?)
                }
            };
            let (coordinate, function) = match (j.kind, axis_fn) {
                (JointKind::Fixed, None) => (None, CoordinateFunction::Identity),
                (JointKind::Fixed, Some(_)) => {
                    return Err(cx.err(format!("{f}.function"), "a fixed joint has no joint value to drive"))
                }
                (_, Some(g)) if g.constant_value().is_some() => {
                    if let Some(c) = &j.coordinate {
                        return Err(cx.err(
                            format!("{f}.coordinate"),
                            format!("a joint with a constant function has no coordinate (got `{c}`)"),
                        ));
                    }
                    (None, g)
                }
                (_, g) => {
                    let name = j.coordinate.as_deref().unwrap_or(&j.name);
                    let (c, inner) = coords.resolve(&cx, &format!("{f}.coordinate"), name)?;
                    let g = g.unwrap_or_default();
                    match c {
                        Some(c) => (Some(c), CoordinateFunction::compose(g, inner)),
                        None => (None, CoordinateFunction::Constant(g.value(inner.value(0.0)))),
                    }
                }
            };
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
            joints.push(Joint {
                name: j.name.clone(),
                kind: j.kind,
                parent,
                origin,
                rotation,
                axis,
                coordinate,
                function,
            });
        }
        for (k, name) in coords.independent.iter().enumerate() {
            if !joints.iter().any(|j| j.coordinate == Some(k)) {
                return Err(cx.err(coords.field_of(name), format!("coordinate `{name}` drives no joint")));
            }
        }
        let tree = Tree::with_coordinates(joints, bodies, gravity, coords.independent.clone());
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
                        let (frame, origin, rotation) = if pp.body == GROUND {
                            (None, Vector3::zeros(), Matrix3::identity())
                        } else {
                            let b = &tree.bodies[*body_index.get(&pp.body).ok_or_else(|| {
                                cx.err(
                                    format!("{pf}.body"),
                                    format!("unknown body `{}` (known: {})", pp.body, known_bodies()),
                                )
                            })?];
                            (Some(b.joint), b.origin, b.rotation.unwrap_or_else(Matrix3::identity))
                        };
                        let kind = match (&pp.conditional, &pp.moving) {
                            (Some(_), Some(_)) => {
                                return Err(cx.err(&pf, "a point is either `conditional` or `moving`, not both"))
                            }
                            (None, None) => PointKind::Fixed,
                            (Some(c), None) => {
                                let field = format!("{pf}.conditional");
                                let (coordinate, function) =
                                    coords.resolve(&cx, &format!("{field}.coordinate"), &c.coordinate)?;
                                let [lo, hi] = c.range;
                                cx.finite(&format!("{field}.range[0]"), lo)?;
                                cx.finite(&format!("{field}.range[1]"), hi)?;
                                if lo > hi {
                                    return Err(cx.err(format!("{field}.range"), format!("lo {lo} > hi {hi}")));
                                }
                                PointKind::Conditional { coordinate, function, lo, hi }
                            }
                            (None, Some(m)) => {
                                let mut axes = Vec::new();
                                for (name, ax) in [("x", &m.x), ("y", &m.y), ("z", &m.z)] {
                                    let field = format!("{pf}.moving.{name}");
                                    let g = CoordinateFunction::from_spec(&ax.function)
                                        .map_err(|why| cx.err(format!("{field}.function"), why))?;
                                    axes.push(match (&ax.coordinate, g.constant_value()) {
                                        (_, Some(v)) => (None, CoordinateFunction::Constant(v)),
                                        (None, None) => {
                                            return Err(cx.err(
                                                format!("{field}.coordinate"),
                                                "a non-constant function needs a coordinate",
                                            ))
                                        }
                                        (Some(c), None) => {
                                            let (ci, inner) = coords.resolve(&cx, &format!("{field}.coordinate"), c)?;
                                            match ci {
                                                Some(ci) => (Some(ci), CoordinateFunction::compose(g, inner)),
                                                None => (None, CoordinateFunction::Constant(g.value(inner.value(0.0)))),
                                            }
                                        }
                                    });
                                }
                                let axes: [(Option<usize>, CoordinateFunction); 3] =
                                    axes.try_into().expect("three axes");
                                PointKind::Moving { axes: Box::new(axes), origin, rotation }
                            }
                        };
                        pts.push(PathPoint { frame, local: origin + rotation * local, kind });
                    }
                    let mut wraps = Vec::new();
                    for (k, w) in ms.wraps.iter().enumerate() {
                        let wf = format!("{f}.wraps[{k}]");
                        let Some((body, spec)) = wrap_objects.get(&w.object) else {
                            return Err(cx.err(
                                format!("{wf}.object"),
                                format!("unknown wrap object `{}` (known: {})", w.object, names(wrap_objects.keys())),
                            ));
                        };
                        let range = match w.range {
                            None => None,
                            Some([a, b]) => {
                                if a < 1 || b < a || b > path.len() {
                                    return Err(cx.err(
                                        format!("{wf}.range"),
                                        format!(
                                            "must satisfy 1 ≤ first ≤ last ≤ {} (1-based), got [{a}, {b}]",
                                            path.len()
                                        ),
                                    ));
                                }
                                Some((a - 1, b - 1))
                            }
                        };
                        wraps.push(wrap_of(&cx, &tree, *body, spec, range)?);
                    }
                    if wraps.is_empty() {
                        Geometry::Path(pts)
                    } else {
                        Geometry::Wrapped { points: pts, wraps, wrapping: ms.wrapping.unwrap_or_default() }
                    }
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
            if let Some(pts) = mu.geometry.points() {
                if pts.iter().any(|p| !matches!(p.kind, PointKind::Fixed)) {
                    continue;
                }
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
        let reference = Reference::from_spec(&file.reference, &model, path)?;
        let mut inputs = vec![path.to_path_buf()];
        if let ReferenceSpec::Table { file: table } | ReferenceSpec::Motion { file: table, .. } = &file.reference {
            inputs.push(path.parent().unwrap_or(Path::new(".")).join(table));
        }
        // A motion starts on its first frame unless the file says otherwise (the default
        // random start around the target makes no sense for a measured motion).
        let initial = match (&file.reference, &file.initial_state) {
            (ReferenceSpec::Motion { .. }, i) if *i == InitialPosture::default() => InitialPosture::OnReference {},
            (_, i) => i.clone(),
        };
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
            InitialPosture::ReferenceStart {} | InitialPosture::OnReference {} => {}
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
        let (loads, load_tables) = crate::loads::spec::validate(&file.loads, &model.tree, path)?;
        inputs.extend(load_tables);
        Ok(Problem {
            path: path.to_path_buf(),
            name: file.name.clone(),
            model,
            controller_settings: file.controller.clone(),
            controller,
            reference,
            initial,
            resolver: file.resolver.clone(),
            weights,
            recruitment,
            limits,
            simulation: file.simulation.clone(),
            static_opt: file.static_optimization.clone(),
            inputs,
            file,
            loads,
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

/// The coordinates of a problem: the independent ones (the order of `q`) and the coupled.
struct Coordinates {
    independent: Vec<String>,
    /// name → (index in `coordinates` of the file, or usize::MAX when implicit).
    field: HashMap<String, usize>,
    coupled: HashMap<String, (usize, CoordinateFunction)>,
}

impl Coordinates {
    fn new(cx: &Ctx, file: &ProblemFile) -> Result<Coordinates> {
        let mut c = Coordinates { independent: Vec::new(), field: HashMap::new(), coupled: HashMap::new() };
        if file.coordinates.is_empty() {
            // One per moving joint (its own or the one it names), in order of appearance.
            for j in &file.joints {
                let constant = matches!(j.function, Some(crate::model::FunctionSpec::Constant { .. }));
                if j.kind.has_coordinate() && !constant {
                    let name = j.coordinate.clone().unwrap_or_else(|| j.name.clone());
                    if !c.field.contains_key(&name) {
                        c.field.insert(name.clone(), usize::MAX);
                        c.independent.push(name);
                    }
                }
            }
            return Ok(c);
        }
        for (i, cs) in file.coordinates.iter().enumerate() {
            let f = format!("coordinates[{i}]");
            check_name(cx, &format!("{f}.name"), &cs.name)?;
            if c.field.insert(cs.name.clone(), i).is_some() {
                return Err(cx.err(format!("{f}.name"), format!("duplicate coordinate name `{}`", cs.name)));
            }
            if let Some([lo, hi]) = cs.range {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(cx.err(format!("{f}.range"), format!("must be finite with lo ≤ hi, got [{lo}, {hi}]")));
                }
            }
            if let Some(d) = cs.default {
                cx.finite(&format!("{f}.default"), d)?;
            }
            if cs.coupled.is_none() {
                c.independent.push(cs.name.clone());
            }
        }
        for (i, cs) in file.coordinates.iter().enumerate() {
            let Some(cp) = &cs.coupled else { continue };
            let f = format!("coordinates[{i}].coupled");
            let Some(k) = c.independent.iter().position(|n| *n == cp.independent) else {
                return Err(cx.err(
                    format!("{f}.independent"),
                    format!(
                        "`{}` is not an independent coordinate (known: {})",
                        cp.independent,
                        names(c.independent.iter())
                    ),
                ));
            };
            let g = CoordinateFunction::from_spec(&cp.function).map_err(|why| cx.err(format!("{f}.function"), why))?;
            c.coupled.insert(cs.name.clone(), (k, g));
        }
        Ok(c)
    }

    fn field_of(&self, name: &str) -> String {
        match self.field.get(name) {
            Some(&i) if i != usize::MAX => format!("coordinates[{i}]"),
            _ => "joints".into(),
        }
    }

    /// A coordinate name as (index in q, function of that coordinate giving its value).
    fn resolve(&self, cx: &Ctx, field: &str, name: &str) -> Result<(Option<usize>, CoordinateFunction)> {
        if let Some(k) = self.independent.iter().position(|n| n == name) {
            return Ok((Some(k), CoordinateFunction::Identity));
        }
        if let Some((k, g)) = self.coupled.get(name) {
            return Ok((Some(*k), g.clone()));
        }
        let mut known: Vec<&String> = self.independent.iter().collect();
        known.extend(self.coupled.keys());
        Err(cx.err(field, format!("unknown coordinate `{name}` (known: {})", names(known.into_iter()))))
    }
}

/// A path wrap from the named object of body `body`.
fn wrap_of(
    cx: &Ctx,
    tree: &Tree,
    body: usize,
    spec: &file::WrapObjectSpec,
    range: Option<(usize, usize)>,
) -> Result<crate::model::wrap::PathWrap> {
    use crate::model::wrap::{PathWrap, WrapShape};
    use file::WrapShapeSpec;
    // Bodies are validated in file order, so the file index is the tree index.
    let b = &tree.bodies[body];
    let f = format!("bodies[{body}].wrap_objects[{}]", spec.name);
    let shape = match &spec.shape {
        WrapShapeSpec::Cylinder { radius, length } => WrapShape::Cylinder {
            radius: cx.positive(&format!("{f}.shape.radius"), *radius)?,
            length: cx.positive(&format!("{f}.shape.length"), *length)?,
        },
        WrapShapeSpec::Sphere { radius } => {
            WrapShape::Sphere { radius: cx.positive(&format!("{f}.shape.radius"), *radius)? }
        }
        WrapShapeSpec::Ellipsoid { dimensions } => {
            for (k, d) in dimensions.iter().enumerate() {
                cx.positive(&format!("{f}.shape.dimensions[{k}]"), *d)?;
            }
            WrapShape::Ellipsoid { radii: Vector3::from(*dimensions) }
        }
    };
    let rb = b.rotation.unwrap_or_else(Matrix3::identity);
    let t = cx.vec3(&format!("{f}.translation"), spec.translation)?;
    let r = body_fixed_xyz(cx.vec3(&format!("{f}.xyz_body_rotation"), spec.xyz_body_rotation)?);
    Ok(PathWrap {
        name: spec.name.clone(),
        shape,
        frame: Some(b.joint),
        rotation: rb * r,
        translation: b.origin + rb * t,
        quadrant: spec.quadrant,
        active: spec.active,
        range,
    })
}
