//! Import of OpenSim 4 models (`.osim`) into sinew problem files.
//!
//! The XML is read here and converted once into a [`ProblemFile`] with OpenSim's body,
//! coordinate and muscle names; nothing past this module sees XML. What is converted
//! (spec/opensim.md §1):
//!
//! * bodies (mass, centre of mass, inertia about it) and their wrap objects (`WrapCylinder`,
//!   `WrapSphere`, `WrapEllipsoid`); ground's wrap objects go onto a massless body welded to
//!   ground at its origin (`ground_wrap_objects`);
//! * joints: `WeldJoint`, `PinJoint` (rotation about the joint frame's z), `SliderJoint`
//!   (translation along x) and `CustomJoint`, whose `SpatialTransform` becomes a chain of
//!   elementary sinew joints: the three translations along axes of the parent offset frame,
//!   then the three rotations, each about its axis in the frame left by the previous ones
//!   (Simbody's function-based mobilizer), each a function of one coordinate. Axes that do
//!   not move (zero constants) are dropped, other constants become constant joints;
//!   the parent/child `PhysicalOffsetFrame`s (OpenSim's X-Y-Z body-fixed `orientation`) become
//!   the placements of the first joint and of the child body;
//! * coordinates: ranges and defaults are recorded; a locked coordinate is frozen at its
//!   default; a `CoordinateCouplerConstraint` makes its dependent coordinate a function of the
//!   independent one (and removes it from `q`);
//! * muscles (`Thelen2003Muscle`, `Millard2012EquilibriumMuscle`, `DeGrooteFregly2016Muscle`):
//!   parameters and the `GeometryPath` (`PathPoint`, `ConditionalPathPoint`,
//!   `MovingPathPoint`, `PathWrap`s).
//!
//! Elements that change the kinematics or the paths and cannot be converted are errors that
//! name the element and its XML path; [`ImportOptions::skip_unsupported`] drops them with a
//! warning instead (also written into the problem's description). Other forces, controllers,
//! markers, probes and contact geometry are listed as skipped.

mod muscle;
pub(crate) mod xml;

use crate::error::{Result, SinewError};
use crate::io::problem::schema::{
    BodySpec, ConditionalSpec, CoordinateSpec, CoupledSpec, InertiaSpec, JointSpec, MovingAxisSpec, MovingSpec,
    MuscleDefaults, MuscleSpec, PathPointSpec, PathWrapSpec, ProblemFile, WrapObjectSpec, WrapShapeSpec,
};
use crate::io::problem::ReferenceSpec;
use crate::model::path::wrap::Quadrant;
use crate::model::JointKind;
use crate::model::{CurveFamily, FunctionSpec};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use roxmltree::Node;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use xml::{child, elements, name, objects, path_of, text};

/// How to import.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// Drop unsupported elements that change kinematics or paths (with a warning) instead of
    /// failing.
    pub skip_unsupported: bool,
}

/// What an import produced and what it left out.
#[derive(Clone, Debug, Default)]
pub struct ImportSummary {
    /// Independent coordinates (the order of `q`).
    pub coordinates: Vec<String>,
    /// Coordinates frozen at their default (locked).
    pub locked: Vec<String>,
    /// Dependent coordinates (coupled to an independent one).
    pub coupled: Vec<String>,
    /// Bodies.
    pub bodies: Vec<String>,
    /// Muscles with their OpenSim class.
    pub muscles: Vec<(String, String)>,
    /// Wrap objects with their class.
    pub wrap_objects: Vec<(String, String)>,
    /// The curve family the muscles were given, and why.
    pub curve_family: String,
    /// Elements not imported because they are not part of the musculoskeletal problem
    /// (XML path and class).
    pub skipped: Vec<String>,
    /// Unsupported elements dropped on request (XML path and reason).
    pub dropped: Vec<String>,
}

impl ImportSummary {
    /// A few lines for the terminal.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let list = |v: &[String]| if v.is_empty() { "none".to_string() } else { v.join(", ") };
        s += &format!("coordinates ({}): {}\n", self.coordinates.len(), list(&self.coordinates));
        if !self.locked.is_empty() {
            s += &format!("locked (frozen at default): {}\n", list(&self.locked));
        }
        if !self.coupled.is_empty() {
            s += &format!("coupled (not in q): {}\n", list(&self.coupled));
        }
        s += &format!("bodies ({}): {}\n", self.bodies.len(), list(&self.bodies));
        let ms: Vec<String> = self.muscles.iter().map(|(n, c)| format!("{n} ({c})")).collect();
        s += &format!("muscles ({}): {}\n", ms.len(), list(&ms));
        let ws: Vec<String> = self.wrap_objects.iter().map(|(n, c)| format!("{n} ({c})")).collect();
        s += &format!("wrap objects ({}): {}\n", ws.len(), list(&ws));
        s += &format!("curve family: {}\n", self.curve_family);
        s += &format!("skipped ({}): {}\n", self.skipped.len(), list(&self.skipped));
        if !self.dropped.is_empty() {
            s += &format!("WARNING: dropped unsupported elements ({}): {}\n", self.dropped.len(), list(&self.dropped));
        }
        s
    }
}

/// The problem file and the summary of one import.
#[derive(Clone, Debug)]
pub struct Import {
    /// The sinew problem.
    pub problem: ProblemFile,
    /// What was imported and skipped.
    pub summary: ImportSummary,
}

/// Import an `.osim` file.
pub fn import_file(path: &Path, options: &ImportOptions) -> Result<Import> {
    let text = crate::io::read_text(path)?;
    import_str(&text, path, options)
}

/// Import `.osim` text; `path` names it in errors and gives the default problem name.
pub fn import_str(text: &str, path: &Path, options: &ImportOptions) -> Result<Import> {
    let doc = roxmltree::Document::parse(text).map_err(|e| SinewError::Parse {
        path: path.to_path_buf(),
        field: "OpenSimDocument".into(),
        reason: format!("not well-formed XML: {e}"),
    })?;
    let mut r = Reader { path, opts: options, summary: ImportSummary::default(), notes: Vec::new() };
    let problem = r.read(&doc)?;
    Ok(Import { problem, summary: r.summary })
}

struct Reader<'p> {
    path: &'p Path,
    opts: &'p ImportOptions,
    summary: ImportSummary,
    notes: Vec<String>,
}

/// A rigid transform: `x ↦ R x + p`.
#[derive(Clone, Copy, Debug)]
struct Xf {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Xf {
    fn identity() -> Xf {
        Xf { r: Matrix3::identity(), p: Vector3::zeros() }
    }
    fn then(&self, o: &Xf) -> Xf {
        Xf { r: self.r * o.r, p: self.p + self.r * o.p }
    }
    fn inverse(&self) -> Xf {
        let rt = self.r.transpose();
        Xf { r: rt, p: -(rt * self.p) }
    }
    fn is_identity(&self) -> bool {
        (self.r - Matrix3::identity()).amax() == 0.0 && self.p.amax() == 0.0
    }
}

/// Body-fixed X-Y-Z angles of a rotation matrix (`R = Rx(a) Ry(b) Rz(c)`).
fn xyz_angles(r: &Matrix3<f64>) -> [f64; 3] {
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    if r[(0, 2)].abs() < 1.0 - 1e-12 {
        [(-r[(1, 2)]).atan2(r[(2, 2)]), b, (-r[(0, 1)]).atan2(r[(0, 0)])]
    } else {
        // Gimbal lock: put the whole remaining rotation into the first angle.
        [r[(1, 0)].atan2(r[(1, 1)]), b, 0.0]
    }
}

fn rot(axis: &Vector3<f64>, t: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Unit::new_normalize(*axis), t).matrix()
}

/// What a coordinate name stands for after locking and coupling.
#[derive(Clone, Debug)]
enum Coord {
    /// In `q`.
    Free,
    /// Frozen at a value.
    Locked(f64),
    /// A function of a free coordinate (recorded in the problem's coordinate list).
    Coupled,
}

/// One elementary motion of a joint.
struct Element {
    name: String,
    kind: JointKind,
    axis: Vector3<f64>,
    coordinate: Option<String>,
    function: FunctionSpec,
}

impl Reader<'_> {
    fn err(&self, n: Node, reason: impl Into<String>) -> SinewError {
        SinewError::Invalid { path: self.path.to_path_buf(), field: path_of(n), reason: reason.into() }
    }

    /// An unsupported element: an error, or a warning when asked to skip.
    fn unsupported(&mut self, n: Node, reason: &str) -> Result<()> {
        if self.opts.skip_unsupported {
            self.summary.dropped.push(format!("{} ({reason})", path_of(n)));
            Ok(())
        } else {
            Err(self.err(n, format!("unsupported: {reason} (sinew import --skip-unsupported drops it with a warning)")))
        }
    }

    fn skip(&mut self, n: Node) {
        self.summary.skipped.push(format!("{} ({})", path_of(n), n.tag_name().name()));
    }

    fn numbers(&self, n: Node, tag: &str, count: Option<usize>) -> Result<Vec<f64>> {
        let Some(t) = text(n, tag) else {
            return Err(self.err(n, format!("missing <{tag}>")));
        };
        let v: std::result::Result<Vec<f64>, _> = t.split_whitespace().map(str::parse::<f64>).collect();
        let v = v.map_err(|_| self.err(child(n, tag).unwrap_or(n), format!("<{tag}> must hold numbers, got `{t}`")))?;
        if let Some(c) = count {
            if v.len() != c {
                return Err(self.err(child(n, tag).unwrap_or(n), format!("<{tag}> needs {c} numbers, got {}", v.len())));
            }
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(self.err(child(n, tag).unwrap_or(n), format!("<{tag}> must be finite, got `{t}`")));
        }
        Ok(v)
    }

    fn number(&self, n: Node, tag: &str, default: Option<f64>) -> Result<f64> {
        match (text(n, tag), default) {
            (None, Some(d)) => Ok(d),
            _ => Ok(self.numbers(n, tag, Some(1))?[0]),
        }
    }

    fn vec3(&self, n: Node, tag: &str, default: Option<[f64; 3]>) -> Result<Vector3<f64>> {
        match (text(n, tag), default) {
            (None, Some(d)) => Ok(Vector3::from(d)),
            _ => Ok(Vector3::from_column_slice(&self.numbers(n, tag, Some(3))?)),
        }
    }

    fn flag(&self, n: Node, tag: &str, default: bool) -> bool {
        match text(n, tag) {
            Some("true") | Some("1") => true,
            Some("false") | Some("0") => false,
            _ => default,
        }
    }

    /// A function element (`LinearFunction`, `Constant`, …) as a spec.
    fn function(&self, f: Node) -> Result<FunctionSpec> {
        Ok(match f.tag_name().name() {
            "LinearFunction" => {
                let c = self.numbers(f, "coefficients", Some(2))?;
                FunctionSpec::Linear { slope: c[0], intercept: c[1] }
            }
            "Constant" => FunctionSpec::Constant { value: self.number(f, "value", None)? },
            "SimmSpline" | "NaturalCubicSpline" => {
                let x = self.numbers(f, "x", None)?;
                let y = self.numbers(f, "y", None)?;
                let spec = if f.has_tag_name("SimmSpline") {
                    FunctionSpec::SimmSpline { x, y }
                } else {
                    FunctionSpec::NaturalCubicSpline { x, y }
                };
                crate::model::CoordinateFunction::from_spec(&spec).map_err(|why| self.err(f, why))?;
                spec
            }
            "PolynomialFunction" => {
                let coefficients = self.numbers(f, "coefficients", None)?;
                if coefficients.is_empty() {
                    return Err(self.err(f, "a polynomial needs at least one coefficient"));
                }
                FunctionSpec::Polynomial { coefficients }
            }
            "MultiplierFunction" => {
                let inner = child(f, "function")
                    .and_then(|w| elements(w).next())
                    .ok_or_else(|| self.err(f, "a MultiplierFunction needs a <function>"))?;
                FunctionSpec::Multiplier {
                    scale: self.number(f, "scale", Some(1.0))?,
                    function: Box::new(self.function(inner)?),
                }
            }
            other => return Err(self.err(f, format!("unsupported function `{other}` (supported: LinearFunction, Constant, SimmSpline, NaturalCubicSpline, PolynomialFunction, MultiplierFunction)"))),
        })
    }

    /// The single function child of a property element (e.g. `<x_location>`).
    fn function_in(&self, prop: Node) -> Result<FunctionSpec> {
        let f = elements(prop).next().ok_or_else(|| self.err(prop, "needs a function element"))?;
        self.function(f)
    }

    /// The last component of a socket path (`/bodyset/r_humerus` → `r_humerus`).
    fn socket_target(p: &str) -> &str {
        p.trim().trim_end_matches('/').rsplit('/').next().unwrap_or("")
    }

    fn read(&mut self, doc: &roxmltree::Document) -> Result<ProblemFile> {
        let root = doc.root_element();
        if !root.has_tag_name("OpenSimDocument") {
            return Err(self.err(root, format!("expected <OpenSimDocument>, found <{}>", root.tag_name().name())));
        }
        let version: u64 = root.attribute("Version").and_then(|v| v.trim().parse().ok()).unwrap_or(0);
        if version < 40000 {
            return Err(SinewError::Invalid {
                path: self.path.to_path_buf(),
                field: "OpenSimDocument".into(),
                reason: format!(
                    "OpenSim 3 format (Version {version}) is not supported: convert it with OpenSim 4 first, e.g. in Python `import opensim; opensim.Model(\"old.osim\").printToXML(\"new.osim\")`"
                ),
            });
        }
        let model = child(root, "Model").ok_or_else(|| self.err(root, "no <Model> element"))?;
        let model_name = model.attribute("name").unwrap_or("model");
        let gravity = self.vec3(model, "gravity", Some([0.0, -9.80665, 0.0]))?;

        // Bodies (and their wrap objects).
        let mut bodies: Vec<BodySpec> = Vec::new();
        let mut body_names: Vec<String> = vec!["ground".into()];
        for b in objects(child(model, "BodySet")) {
            if !b.has_tag_name("Body") {
                self.unsupported(b, &format!("body type `{}`", b.tag_name().name()))?;
                continue;
            }
            let bname = name(b).to_string();
            let i6 = self.numbers(b, "inertia", Some(6))?;
            let mut wraps = Vec::new();
            for w in objects(child(b, "WrapObjectSet")) {
                if let Some(ws) = self.wrap_object(w)? {
                    self.summary.wrap_objects.push((ws.name.clone(), w.tag_name().name().to_string()));
                    wraps.push(ws);
                }
            }
            bodies.push(BodySpec {
                name: bname.clone(),
                joint: String::new(),
                origin: [0.0; 3],
                orientation: None,
                mass: self.number(b, "mass", None)?,
                com: self.vec3(b, "mass_center", Some([0.0; 3]))?.into(),
                inertia: InertiaSpec { ixx: i6[0], iyy: i6[1], izz: i6[2], ixy: i6[3], ixz: i6[4], iyz: i6[5] },
                wrap_objects: wraps,
            });
            body_names.push(bname);
        }
        let mut ground_wraps = Vec::new();
        if let Some(g) = child(model, "Ground") {
            for w in objects(child(g, "WrapObjectSet")) {
                if let Some(ws) = self.wrap_object(w)? {
                    self.summary.wrap_objects.push((ws.name.clone(), w.tag_name().name().to_string()));
                    ground_wraps.push(ws);
                }
            }
        }

        // Coordinates: first pass over the joints collects them (model order).
        let joint_nodes = objects(child(model, "JointSet"));
        let mut coord_specs: Vec<CoordinateSpec> = Vec::new();
        let mut coords: HashMap<String, Coord> = HashMap::new();
        for j in &joint_nodes {
            for c in objects_or_children(child(*j, "coordinates")) {
                if !c.has_tag_name("Coordinate") {
                    continue;
                }
                let cname = name(c).to_string();
                let range = self.numbers(c, "range", Some(2)).ok().map(|v| [v[0], v[1]]);
                let default = self.number(c, "default_value", Some(0.0))?;
                if self.flag(c, "prescribed", false) {
                    self.unsupported(c, "prescribed coordinate (a motion fixed in time)")?;
                }
                if self.flag(c, "locked", false) {
                    coords.insert(cname.clone(), Coord::Locked(default));
                    self.summary.locked.push(cname);
                    continue;
                }
                coords.insert(cname.clone(), Coord::Free);
                coord_specs.push(CoordinateSpec { name: cname, range, default: Some(default), coupled: None });
            }
        }
        // Constraints.
        for c in objects(child(model, "ConstraintSet")) {
            if !self.flag(c, "isEnforced", true) {
                self.skip(c);
                continue;
            }
            if !c.has_tag_name("CoordinateCouplerConstraint") {
                self.unsupported(c, &format!("constraint `{}`", c.tag_name().name()))?;
                continue;
            }
            let indep: Vec<&str> = text(c, "independent_coordinate_names").unwrap_or("").split_whitespace().collect();
            let dep = text(c, "dependent_coordinate_name").unwrap_or("").to_string();
            if indep.len() != 1 {
                self.unsupported(
                    c,
                    &format!("a coupler of {} independent coordinates (functions of several coordinates)", indep.len()),
                )?;
                continue;
            }
            let fnode = child(c, "coupled_coordinates_function")
                .and_then(|p| elements(p).next())
                .ok_or_else(|| self.err(c, "missing <coupled_coordinates_function>"))?;
            let scale = self.number(c, "scale_factor", Some(1.0))?;
            let mut f = self.function(fnode)?;
            if scale != 1.0 {
                f = FunctionSpec::Multiplier { scale, function: Box::new(f) };
            }
            let ind = indep[0].to_string();
            for n in [&ind, &dep] {
                if !coords.contains_key(n) {
                    return Err(self.err(c, format!("unknown coordinate `{n}`")));
                }
            }
            match coords[&ind].clone() {
                Coord::Free => {
                    coords.insert(dep.clone(), Coord::Coupled);
                    if let Some(s) = coord_specs.iter_mut().find(|s| s.name == dep) {
                        s.coupled = Some(CoupledSpec { independent: ind, function: f });
                    }
                    self.summary.coupled.push(dep);
                }
                Coord::Locked(v) => {
                    let val = crate::model::CoordinateFunction::from_spec(&f).map_err(|w| self.err(c, w))?.value(v);
                    coords.insert(dep.clone(), Coord::Locked(val));
                    coord_specs.retain(|s| s.name != dep);
                    self.summary.locked.push(dep);
                }
                Coord::Coupled => {
                    return Err(self.err(c, format!("`{ind}` is itself coupled: chains of couplers are not supported")))
                }
            }
        }

        // Joints.
        let mut joints: Vec<JointSpec> = Vec::new();
        let mut carried: HashMap<String, (String, Xf)> = HashMap::new(); // body → (joint, X_joint_body)
        for j in &joint_nodes {
            self.joint(*j, &coords, &body_names, &mut joints, &mut carried)?;
        }
        for b in bodies.iter_mut() {
            let Some((jn, x)) = carried.get(&b.name) else {
                return Err(SinewError::Invalid {
                    path: self.path.to_path_buf(),
                    field: format!("BodySet/objects/Body[{}]", b.name),
                    reason: "no joint connects this body to the model".into(),
                });
            };
            b.joint = jn.clone();
            b.origin = x.p.into();
            b.orientation = if x.r == Matrix3::identity() { None } else { Some(xyz_angles(&x.r)) };
        }
        if !ground_wraps.is_empty() {
            // Ground's wrap objects ride on a massless frame welded to ground at its origin
            // (sinew keeps wrap objects on bodies); it adds nothing to M, c or g.
            let mut frame = String::from("ground_wrap_objects");
            while bodies.iter().any(|b| b.name == frame) || joints.iter().any(|j| j.name == frame) {
                frame.push('_');
            }
            joints.push(JointSpec {
                name: frame.clone(),
                kind: JointKind::Fixed,
                parent: Some("ground".into()),
                origin: [0.0; 3],
                orientation: None,
                axis: None,
                coordinate: None,
                function: None,
            });
            bodies.push(BodySpec {
                name: frame.clone(),
                joint: frame,
                origin: [0.0; 3],
                orientation: None,
                mass: 0.0,
                com: [0.0; 3],
                inertia: InertiaSpec { ixx: 0.0, iyy: 0.0, izz: 0.0, ixy: 0.0, ixz: 0.0, iyz: 0.0 },
                wrap_objects: ground_wraps,
            });
        }

        // Muscles and other forces.
        let mut muscles = Vec::new();
        let mut families: BTreeMap<String, usize> = BTreeMap::new();
        for f in objects(child(model, "ForceSet")) {
            let class = f.tag_name().name();
            match class {
                "Thelen2003Muscle" | "Millard2012EquilibriumMuscle" | "DeGrooteFregly2016Muscle" => {
                    if let Some(m) = self.muscle(f, &coords, &body_names, &bodies)? {
                        *families.entry(class.to_string()).or_default() += 1;
                        self.summary.muscles.push((m.name.clone(), class.to_string()));
                        muscles.push(m);
                    }
                }
                c if c.ends_with("Muscle") || c.contains("Muscle_") => {
                    self.unsupported(f, &format!("muscle model `{c}`"))?;
                }
                _ => self.skip(f),
            }
        }
        for set in ["ControllerSet", "MarkerSet", "ProbeSet", "ContactGeometrySet", "ComponentSet"] {
            for o in objects(child(model, set)) {
                self.skip(o);
            }
        }

        self.summary.coordinates = coord_specs.iter().filter(|c| c.coupled.is_none()).map(|c| c.name.clone()).collect();
        self.summary.bodies = bodies.iter().map(|b| b.name.clone()).collect();
        self.summary.curve_family = if muscles.is_empty() {
            "none (no muscles)".into()
        } else {
            let fam: Vec<String> = families
                .iter()
                .map(|(k, v)| {
                    let family = match k.as_str() {
                        "Thelen2003Muscle" => CurveFamily::Thelen2003,
                        "DeGrooteFregly2016Muscle" => CurveFamily::DeGroote2016,
                        _ => CurveFamily::Millard2012,
                    };
                    format!("{} ({v} {k})", family.name())
                })
                .collect();
            format!("{} with the parameters of the model", fam.join(", "))
        };

        // Description: credits, what was done, what was left out.
        let mut desc = format!("Imported from {} by `sinew import`.", file_name(self.path));
        if let Some(c) = text(model, "credits").filter(|c| !c.is_empty()) {
            desc += &format!(" Credits: {c}");
        }
        if let Some(p) = text(model, "publications").filter(|c| !c.is_empty()) {
            desc += &format!(" Publications: {p}");
        }
        desc += &format!(" Curve family: {}.", self.summary.curve_family);
        if !self.summary.wrap_objects.is_empty() {
            desc += " Muscle paths wrap over their wrap objects as OpenSim's do (quadrant, active, path-point range; only where the straight path would penetrate).";
        }
        for n in &self.notes {
            desc += &format!(" {n}");
        }
        if !self.summary.locked.is_empty() {
            desc += &format!(" Locked coordinates frozen at their default: {}.", self.summary.locked.join(", "));
        }
        if !self.summary.skipped.is_empty() {
            desc +=
                &format!(" Skipped (not part of the musculoskeletal problem): {}.", self.summary.skipped.join("; "));
        }
        if !self.summary.dropped.is_empty() {
            desc += &format!(
                " WARNING: unsupported elements dropped by --skip-unsupported: {}.",
                self.summary.dropped.join("; ")
            );
        }
        let target_deg = default_posture_deg(&coord_specs, &joints);
        Ok(ProblemFile {
            name: sanitize(model_name),
            description: desc,
            gravity: gravity.into(),
            joints,
            coordinates: coord_specs,
            bodies,
            muscle_defaults: MuscleDefaults::default(),
            muscles,
            controller: Default::default(),
            reference: ReferenceSpec::Step { target_deg },
            initial_state: Default::default(),
            resolver: Default::default(),
            simulation: Default::default(),
            static_optimization: Default::default(),
            loads: Vec::new(),
            external_loads: None,
            external_loads_lowpass_hz: None,
        })
    }

    fn wrap_object(&mut self, w: Node) -> Result<Option<WrapObjectSpec>> {
        let shape = match w.tag_name().name() {
            "WrapCylinder" => WrapShapeSpec::Cylinder {
                radius: self.number(w, "radius", None)?,
                length: self.number(w, "length", Some(1.0))?,
            },
            "WrapSphere" => WrapShapeSpec::Sphere { radius: self.number(w, "radius", None)? },
            "WrapEllipsoid" => WrapShapeSpec::Ellipsoid { dimensions: self.vec3(w, "dimensions", None)?.into() },
            other => {
                self.unsupported(w, &format!("wrap object `{other}`"))?;
                return Ok(None);
            }
        };
        let q = text(w, "quadrant").unwrap_or("all");
        let quadrant = Quadrant::parse(q).ok_or_else(|| self.err(w, format!("unknown quadrant `{q}`")))?;
        Ok(Some(WrapObjectSpec {
            name: name(w).to_string(),
            shape,
            translation: self.vec3(w, "translation", Some([0.0; 3]))?.into(),
            xyz_body_rotation: self.vec3(w, "xyz_body_rotation", Some([0.0; 3]))?.into(),
            quadrant,
            active: self.flag(w, "active", true),
        }))
    }

    /// A joint frame (socket) as (body name, transform of the frame in that body).
    fn frame_of(&self, j: Node, socket: &str, body_names: &[String], depth: usize) -> Result<(String, Xf)> {
        let target = Self::socket_target(socket);
        if let Some(frames) = child(j, "frames") {
            for fr in elements(frames) {
                if name(fr) != target || depth > 8 {
                    continue;
                }
                if !fr.has_tag_name("PhysicalOffsetFrame") {
                    return Err(self.err(fr, format!("unsupported frame type `{}`", fr.tag_name().name())));
                }
                let parent = text(fr, "socket_parent").unwrap_or("");
                let (body, x0) = self.frame_of(j, parent, body_names, depth + 1)?;
                let t = self.vec3(fr, "translation", Some([0.0; 3]))?;
                let o = self.vec3(fr, "orientation", Some([0.0; 3]))?;
                return Ok((body, x0.then(&Xf { r: crate::io::problem::body_fixed_xyz(o), p: t })));
            }
        }
        if body_names.iter().any(|b| b == target) {
            return Ok((target.to_string(), Xf::identity()));
        }
        Err(self.err(j, format!("frame `{socket}` is neither a body nor one of the joint's frames (missing body?)")))
    }

    fn joint(
        &mut self,
        j: Node,
        coords: &HashMap<String, Coord>,
        body_names: &[String],
        joints: &mut Vec<JointSpec>,
        carried: &mut HashMap<String, (String, Xf)>,
    ) -> Result<()> {
        let jname = name(j).to_string();
        let class = j.tag_name().name();
        let own_coords: Vec<String> = objects_or_children(child(j, "coordinates"))
            .into_iter()
            .filter(|c| c.has_tag_name("Coordinate"))
            .map(|c| name(c).to_string())
            .collect();
        let linear = FunctionSpec::Linear { slope: 1.0, intercept: 0.0 };
        let coord_at = |k: usize| own_coords.get(k).cloned();
        let elements_: Vec<Element> = match class {
            "WeldJoint" => Vec::new(),
            "PinJoint" => vec![Element {
                name: jname.clone(),
                kind: JointKind::Revolute,
                axis: Vector3::z(),
                coordinate: coord_at(0),
                function: linear,
            }],
            "SliderJoint" => vec![Element {
                name: jname.clone(),
                kind: JointKind::Prismatic,
                axis: Vector3::x(),
                coordinate: coord_at(0),
                function: linear,
            }],
            "CustomJoint" => self.spatial_transform(j, &jname)?,
            other => {
                self.unsupported(
                    j,
                    &format!("joint type `{other}` (supported: WeldJoint, PinJoint, SliderJoint, CustomJoint)"),
                )?;
                return Ok(());
            }
        };
        let parent_socket = text(j, "socket_parent_frame").unwrap_or("");
        let child_socket = text(j, "socket_child_frame").unwrap_or("");
        let (pbody, xp) = self.frame_of(j, parent_socket, body_names, 0)?;
        let (cbody, xc) = self.frame_of(j, child_socket, body_names, 0)?;
        if cbody == "ground" {
            return Err(self.err(j, "ground as a joint's child frame (reversed joints) is not supported"));
        }
        if pbody != "ground" && !carried.contains_key(&pbody) {
            return Err(
                self.err(j, format!("parent body `{pbody}` is not yet connected (list joints from ground outwards)"))
            );
        }
        if carried.contains_key(&cbody) {
            return Err(
                self.err(j, format!("body `{cbody}` already has a joint (closed kinematic loops are not supported)"))
            );
        }
        // Resolve coordinates (locked → constants, coupled stay named) and fold constants.
        let mut pending = xp;
        let mut first = true;
        let mut last: Option<String> = None;
        let mut emitted = 0;
        let n_el = elements_.len();
        for (k, el) in elements_.into_iter().enumerate() {
            let mut function = el.function;
            let mut coordinate = el.coordinate;
            if let Some(c) = &coordinate {
                match coords.get(c) {
                    None => return Err(self.err(j, format!("unknown coordinate `{c}`"))),
                    Some(Coord::Locked(v)) => {
                        let f = crate::model::CoordinateFunction::from_spec(&function).map_err(|w| self.err(j, w))?;
                        function = FunctionSpec::Constant { value: f.value(*v) };
                        coordinate = None;
                    }
                    Some(_) => {}
                }
            }
            if coordinate.is_none() {
                let f = crate::model::CoordinateFunction::from_spec(&function).map_err(|w| self.err(j, w))?;
                let Some(v) = f.constant_value() else {
                    return Err(
                        self.err(j, format!("axis `{}` has a non-constant function but no coordinate", el.name))
                    );
                };
                // A constant displacement: fold into the pending placement.
                let step = match el.kind {
                    JointKind::Revolute => Xf { r: rot(&el.axis, v), p: Vector3::zeros() },
                    _ => Xf { r: Matrix3::identity(), p: el.axis.normalize() * v },
                };
                pending = pending.then(&step);
                continue;
            }
            let is_single = n_el == 1;
            let jn = if is_single { jname.clone() } else { format!("{jname}_{}", el.name) };
            let _ = k;
            joints.push(JointSpec {
                name: jn.clone(),
                kind: el.kind,
                parent: if first { Some(pbody.clone()) } else { None },
                origin: pending.p.into(),
                orientation: if pending.r == Matrix3::identity() { None } else { Some(xyz_angles(&pending.r)) },
                axis: Some(el.axis.into()),
                coordinate,
                function: if matches!(function, FunctionSpec::Linear { slope, intercept } if slope == 1.0 && intercept == 0.0) {
                    None
                } else {
                    Some(function)
                },
            });
            first = false;
            pending = Xf::identity();
            last = Some(jn);
            emitted += 1;
        }
        let carrier = match last {
            Some(l) => l,
            None => {
                // No motion: one fixed joint places the child.
                joints.push(JointSpec {
                    name: jname.clone(),
                    kind: JointKind::Fixed,
                    parent: Some(pbody.clone()),
                    origin: pending.p.into(),
                    orientation: if pending.r == Matrix3::identity() { None } else { Some(xyz_angles(&pending.r)) },
                    axis: None,
                    coordinate: None,
                    function: None,
                });
                pending = Xf::identity();
                jname.clone()
            }
        };
        let _ = emitted;
        // Child body in the last joint frame: pending constants, then the inverse child offset.
        let xb = pending.then(&xc.inverse());
        let xb = if xb.is_identity() { Xf::identity() } else { xb };
        carried.insert(cbody, (carrier, xb));
        Ok(())
    }

    /// A `CustomJoint`'s axes in Simbody's order: translations (in the parent offset frame),
    /// then rotations (each in the frame left by the previous ones).
    fn spatial_transform(&mut self, j: Node, jname: &str) -> Result<Vec<Element>> {
        let st = child(j, "SpatialTransform").ok_or_else(|| self.err(j, "a CustomJoint needs a <SpatialTransform>"))?;
        let mut rot_el = Vec::new();
        let mut tr_el = Vec::new();
        for ta in elements(st).filter(|e| e.has_tag_name("TransformAxis")) {
            let axname = name(ta).to_string();
            let kind = if axname.starts_with("rotation") {
                JointKind::Revolute
            } else if axname.starts_with("translation") {
                JointKind::Prismatic
            } else {
                return Err(self.err(ta, format!("unknown TransformAxis `{axname}`")));
            };
            let cs: Vec<String> = text(ta, "coordinates").unwrap_or("").split_whitespace().map(String::from).collect();
            if cs.len() > 1 {
                self.unsupported(ta, &format!("a function of several coordinates ({})", cs.join(", ")))?;
                continue;
            }
            let axis = self.vec3(ta, "axis", None)?;
            if axis.norm() == 0.0 {
                return Err(self.err(ta, "zero axis"));
            }
            let fnode = elements(ta)
                .find(|e| !matches!(e.tag_name().name(), "coordinates" | "axis"))
                .ok_or_else(|| self.err(ta, "missing function"))?;
            let function = self.function(fnode)?;
            // Drop axes that never move (constant zero).
            let f = crate::model::CoordinateFunction::from_spec(&function).map_err(|w| self.err(fnode, w))?;
            if cs.is_empty() && f.constant_value() == Some(0.0) {
                continue;
            }
            if cs.is_empty() && f.constant_value().is_none() {
                return Err(self.err(fnode, "a non-constant function with no coordinate"));
            }
            let el =
                Element { name: axname, kind, axis: axis.normalize(), coordinate: cs.into_iter().next(), function };
            if kind == JointKind::Revolute {
                rot_el.push(el);
            } else {
                tr_el.push(el);
            }
        }
        let _ = jname;
        tr_el.extend(rot_el);
        Ok(tr_el)
    }
}

/// The default posture of the independent coordinates in display units (the `_deg` keys:
/// degrees for rotational coordinates, metres for translational ones, by OpenSim's motion
/// types).
fn default_posture_deg(coords: &[CoordinateSpec], joints: &[JointSpec]) -> Vec<f64> {
    let independent: Vec<&CoordinateSpec> = coords.iter().filter(|c| c.coupled.is_none()).collect();
    let names: Vec<String> = independent.iter().map(|c| c.name.clone()).collect();
    let types = crate::io::problem::motion_types(joints, &names);
    independent.iter().zip(&types).map(|(c, t)| t.to_display(c.default.unwrap_or(0.0))).collect()
}

/// Children of a property list: `<coordinates><objects>…` or `<coordinates>…`.
fn objects_or_children<'a, 'i>(n: Option<Node<'a, 'i>>) -> Vec<Node<'a, 'i>> {
    match n {
        None => Vec::new(),
        Some(n) => match child(n, "objects") {
            Some(o) => elements(o).collect(),
            None => elements(n).collect(),
        },
    }
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| p.display().to_string())
}

/// A problem name usable as a folder name.
fn sanitize(s: &str) -> String {
    let t: String = s.chars().map(|c| if c.is_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect();
    if t.is_empty() || t == "." || t == ".." {
        "model".into()
    } else {
        t
    }
}
