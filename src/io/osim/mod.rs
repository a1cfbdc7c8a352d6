//! Import of OpenSim models (`.osim`, OpenSim 4 and OpenSim 3 layouts) into sinew problem
//! files, and of OpenSim actuator files ([`read_actuator_file`]).
//!
//! The XML is read here ([`xml`], as OpenSim's own reader accepts it) and converted once into
//! a [`ProblemFile`] with OpenSim's body, coordinate and muscle names; nothing past this
//! module sees XML. What is converted (spec/opensim.md §1):
//!
//! * bodies (mass, centre of mass, inertia about it) and their wrap objects (`WrapCylinder`,
//!   `WrapSphere`, `WrapEllipsoid`); ground's wrap objects go onto a massless body welded to
//!   ground at its origin (`ground_wrap_objects`);
//! * joints (`joints.rs`): `WeldJoint`, `PinJoint`, `SliderJoint`, `UniversalJoint`,
//!   `GimbalJoint`, `BallJoint`, `PlanarJoint`, `FreeJoint` and `CustomJoint`, each a chain of
//!   elementary sinew joints (one axis, one coordinate each) with the parent/child offset
//!   frames (OpenSim's X-Y-Z body-fixed `orientation`) as the placements of the first joint
//!   and of the child body; joints are taken in tree order whatever their order in the file;
//! * coordinates (`coordinates.rs`): ranges and defaults; a locked coordinate, or one
//!   prescribed by a constant, is frozen at its value; a `CoordinateCouplerConstraint` makes
//!   its dependent coordinate a function of the independent one (and removes it from `q`);
//! * forces (`forces.rs`): muscles (`Thelen2003Muscle`, `Millard2012EquilibriumMuscle`,
//!   `DeGrooteFregly2016Muscle`) with their `GeometryPath`s; `CoordinateLimitForce` as a
//!   `coordinate_limit` load; `CoordinateActuator`, `PointActuator` and `TorqueActuator` as
//!   actuators; forces with `appliesForce` false (OpenSim 3: `isDisabled` true) are left out
//!   and listed, as OpenSim ignores them.
//!
//! An imported problem defaults to what OpenSim's tools do: the `qp` resolver (activations
//! within their bounds) and static optimisation minimising `Σ a²` (OpenSim's
//! StaticOptimization).
//!
//! Elements that change the kinematics or the paths and cannot be converted are errors that
//! name the element and its XML path; [`ImportOptions::skip_unsupported`] drops them with a
//! warning instead (also written into the problem's description): a dropped joint becomes a
//! weld at its frames, its coordinates held at their defaults. Contact forces, other
//! non-musculoskeletal forces, controllers, markers, probes and contact geometry are listed
//! as skipped.

mod actuators;
mod coordinates;
mod forces;
mod function;
mod joints;
mod muscle;
pub mod xml;

pub use actuators::read_actuator_file;

use crate::error::{Result, SinewError};
use crate::io::problem::schema::{
    BodySpec, CoordinateSpec, InertiaSpec, JointSpec, MuscleDefaults, ProblemFile, WrapObjectSpec, WrapShapeSpec,
};
use crate::io::problem::ReferenceSpec;
use crate::model::path::wrap::Quadrant;
use crate::model::JointKind;
use std::path::Path;
use xml::{child, name, objects, path_of, text, Document, Node};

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
    /// Coordinates frozen at a value (locked, or prescribed by a constant).
    pub locked: Vec<String>,
    /// Dependent coordinates (coupled to an independent one).
    pub coupled: Vec<String>,
    /// Bodies.
    pub bodies: Vec<String>,
    /// Muscles with their OpenSim class.
    pub muscles: Vec<(String, String)>,
    /// Actuators with their OpenSim class.
    pub actuators: Vec<(String, String)>,
    /// Passive forces imported as loads, with their OpenSim class.
    pub passive: Vec<(String, String)>,
    /// Wrap objects with their class.
    pub wrap_objects: Vec<(String, String)>,
    /// The curve family the muscles were given, and why.
    pub curve_family: String,
    /// Forces OpenSim does not apply (`appliesForce` false), left out (XML path and class).
    pub disabled: Vec<String>,
    /// Elements not imported because they are not part of the musculoskeletal problem
    /// (XML path and class).
    pub skipped: Vec<String>,
    /// Unsupported elements dropped on request (XML path and reason).
    pub dropped: Vec<String>,
    /// Values read the way OpenSim reads them although they look like a mistake (e.g.
    /// `<locked>yes</locked>`, which OpenSim reads as false).
    pub warnings: Vec<String>,
}

impl ImportSummary {
    /// A few lines for the terminal.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let list = |v: &[String]| if v.is_empty() { "none".to_string() } else { v.join(", ") };
        let classed = |v: &[(String, String)]| list(&v.iter().map(|(n, c)| format!("{n} ({c})")).collect::<Vec<_>>());
        s += &format!("coordinates ({}): {}\n", self.coordinates.len(), list(&self.coordinates));
        if !self.locked.is_empty() {
            s += &format!("locked (frozen at default): {}\n", list(&self.locked));
        }
        if !self.coupled.is_empty() {
            s += &format!("coupled (not in q): {}\n", list(&self.coupled));
        }
        s += &format!("bodies ({}): {}\n", self.bodies.len(), list(&self.bodies));
        s += &format!("muscles ({}): {}\n", self.muscles.len(), classed(&self.muscles));
        if !self.actuators.is_empty() {
            s += &format!("actuators ({}): {}\n", self.actuators.len(), classed(&self.actuators));
        }
        if !self.passive.is_empty() {
            s += &format!("passive forces as loads ({}): {}\n", self.passive.len(), classed(&self.passive));
        }
        s += &format!("wrap objects ({}): {}\n", self.wrap_objects.len(), classed(&self.wrap_objects));
        s += &format!("curve family: {}\n", self.curve_family);
        if !self.disabled.is_empty() {
            s += &format!("disabled (appliesForce false, left out as OpenSim does): {}\n", list(&self.disabled));
        }
        s += &format!("skipped ({}): {}\n", self.skipped.len(), list(&self.skipped));
        for w in &self.warnings {
            s += &format!("WARNING: {w}\n");
        }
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

/// Parse OpenSim XML; errors name `path` and the line.
fn parse_xml(text: &str, path: &Path) -> Result<Document> {
    Document::parse(text).map_err(|e| SinewError::Parse {
        path: path.to_path_buf(),
        field: "OpenSimDocument".into(),
        reason: format!("not well-formed XML: {e}"),
    })
}

/// Import `.osim` text; `path` names it in errors and gives the default problem name.
pub fn import_str(text: &str, path: &Path, options: &ImportOptions) -> Result<Import> {
    let doc = parse_xml(text, path)?;
    let mut r = Reader::new(path, options);
    let problem = r.read(&doc)?;
    Ok(Import { problem, summary: r.summary })
}

struct Reader<'p> {
    path: &'p Path,
    opts: &'p ImportOptions,
    summary: ImportSummary,
    notes: Vec<String>,
    /// Offset frames the bodies own, `body/frame` → (body, the frame in the body).
    offsets: std::collections::HashMap<String, (String, joints::Xf)>,
}

impl<'p> Reader<'p> {
    fn new(path: &'p Path, opts: &'p ImportOptions) -> Self {
        Reader { path, opts, summary: ImportSummary::default(), notes: Vec::new(), offsets: Default::default() }
    }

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
        self.summary.skipped.push(format!("{} ({})", path_of(n), n.tag()));
    }

    /// The numbers of `<tag>`, each finite unless `infinite` allows ±∞.
    fn parse_numbers(&self, n: Node, tag: &str, count: Option<usize>, infinite: bool) -> Result<Vec<f64>> {
        let Some(t) = text(n, tag) else {
            return Err(self.err(n, format!("missing <{tag}>")));
        };
        let at = child(n, tag).unwrap_or(n);
        let v: std::result::Result<Vec<f64>, _> = t.split_whitespace().map(str::parse::<f64>).collect();
        let v = v.map_err(|_| self.err(at, format!("<{tag}> must hold numbers, got `{}`", clip(t))))?;
        if let Some(c) = count {
            if v.len() != c {
                return Err(self.err(at, format!("<{tag}> needs {c} numbers, got {}: `{}`", v.len(), clip(t))));
            }
        }
        if v.iter().any(|x| x.is_nan() || (!infinite && x.is_infinite())) {
            return Err(self.err(at, format!("<{tag}> must be finite, got `{}`", clip(t))));
        }
        Ok(v)
    }

    fn numbers(&self, n: Node, tag: &str, count: Option<usize>) -> Result<Vec<f64>> {
        self.parse_numbers(n, tag, count, false)
    }

    /// `<tag>` as one finite number; `default` when absent or empty.
    fn number(&self, n: Node, tag: &str, default: Option<f64>) -> Result<f64> {
        match (text(n, tag), default) {
            (None, Some(d)) => Ok(d),
            _ => Ok(self.numbers(n, tag, Some(1))?[0]),
        }
    }

    fn vec3(&self, n: Node, tag: &str, default: Option<[f64; 3]>) -> Result<nalgebra::Vector3<f64>> {
        match (text(n, tag), default) {
            (None, Some(d)) => Ok(nalgebra::Vector3::from(d)),
            _ => Ok(nalgebra::Vector3::from_column_slice(&self.numbers(n, tag, Some(3))?)),
        }
    }

    /// A boolean property as OpenSim reads it: `true` (any case) or `1` is true, anything
    /// else false; absent or empty is `default`. A value that is neither `true`/`false` nor
    /// `1`/`0` is read as false, as OpenSim does, with a warning.
    fn flag(&mut self, n: Node, tag: &str, default: bool) -> bool {
        let Some(t) = text(n, tag) else { return default };
        let v = t.eq_ignore_ascii_case("true") || t == "1";
        if !(v || t.eq_ignore_ascii_case("false") || t == "0") {
            let at = child(n, tag).map(path_of).unwrap_or_else(|| path_of(n));
            self.summary.warnings.push(format!("{at}: `{}` is not a boolean; read as false, as OpenSim does", clip(t)));
        }
        v
    }

    /// The last component of a socket path (`/bodyset/r_humerus` → `r_humerus`).
    fn socket_target(p: &str) -> &str {
        p.trim().trim_end_matches('/').rsplit('/').next().unwrap_or("")
    }

    fn read(&mut self, doc: &Document) -> Result<ProblemFile> {
        let root = doc.root();
        if !root.has_tag("OpenSimDocument") {
            return Err(self.err(root, format!("expected <OpenSimDocument>, found <{}>", root.tag())));
        }
        let model = child(root, "Model").ok_or_else(|| self.err(root, "no <Model> element"))?;
        let model_name = model.attribute("name").unwrap_or("model");
        let gravity = self.vec3(model, "gravity", Some([0.0, -9.80665, 0.0]))?;
        let (mut bodies, ground_wraps) = self.bodies(model)?;
        let body_names: Vec<String> =
            std::iter::once("ground".to_string()).chain(bodies.iter().map(|b| b.name.clone())).collect();
        let descs = self.joint_descs(model, &body_names)?;
        let mut coords = self.coordinates(&descs)?;
        self.constraints(model, &mut coords)?;
        let mut joints = self.joints(&descs, &coords, &mut bodies)?;
        if !ground_wraps.is_empty() {
            weld_ground_wraps(&mut joints, &mut bodies, ground_wraps);
        }
        let forces = self.forces(model, &coords, &body_names, &bodies)?;
        for set in ["ControllerSet", "MarkerSet", "ProbeSet", "ContactGeometrySet", "ComponentSet"] {
            for o in objects(child(model, set)) {
                self.skip(o);
            }
        }
        let coord_specs = coords.specs;
        self.summary.coordinates = coord_specs.iter().filter(|c| c.coupled.is_none()).map(|c| c.name.clone()).collect();
        self.summary.bodies = bodies.iter().map(|b| b.name.clone()).collect();
        self.summary.curve_family = forces.curve_family();
        let description = self.description(model);
        let target_deg = default_posture_deg(&coord_specs, &joints);
        Ok(ProblemFile {
            name: sanitize(model_name),
            description,
            gravity: gravity.into(),
            joints,
            coordinates: coord_specs,
            bodies,
            muscle_defaults: MuscleDefaults::default(),
            muscles: forces.muscles,
            controller: Default::default(),
            reference: ReferenceSpec::Step { target_deg },
            initial_state: Default::default(),
            resolver: crate::resolver::ResolverSettings {
                kind: crate::resolver::ResolverKind::Qp,
                ..Default::default()
            },
            simulation: Default::default(),
            static_optimization: crate::static_opt::StaticOptSettings {
                cost: crate::static_opt::StaticOptCost::Activation,
            },
            loads: forces.loads,
            actuators: forces.actuators,
            external_loads: None,
            external_loads_lowpass_hz: None,
            joint_frames: descs.iter().map(|d| d.frames()).collect(),
        })
    }

    /// Bodies (with their wrap objects) and ground's wrap objects. In an OpenSim 3 file the
    /// body set also holds ground, which is not a body here.
    fn bodies(&mut self, model: Node) -> Result<(Vec<BodySpec>, Vec<WrapObjectSpec>)> {
        let mut bodies: Vec<BodySpec> = Vec::new();
        let mut ground_wraps = Vec::new();
        for b in objects(child(model, "BodySet")) {
            if !b.has_tag("Body") {
                self.unsupported(b, &format!("body type `{}`", b.tag()))?;
                continue;
            }
            let mut wraps = Vec::new();
            for w in objects(child(b, "WrapObjectSet")) {
                if let Some(ws) = self.wrap_object(w)? {
                    self.summary.wrap_objects.push((ws.name.clone(), w.tag().to_string()));
                    wraps.push(ws);
                }
            }
            self.offset_frames(b, name(b))?;
            if name(b) == "ground" {
                ground_wraps.extend(wraps);
                continue;
            }
            let inertia = if text(b, "inertia").is_none() && text(b, "inertia_xx").is_some() {
                // OpenSim 3: one element per entry, which OpenSim 4 converts through a text of
                // six significant digits (`inertia_xx` 0.53333333 becomes 0.533333).
                let e = |t: &str| self.number(b, t, Some(0.0)).map(six_significant_digits);
                [
                    e("inertia_xx")?,
                    e("inertia_yy")?,
                    e("inertia_zz")?,
                    e("inertia_xy")?,
                    e("inertia_xz")?,
                    e("inertia_yz")?,
                ]
            } else {
                let v = self.numbers(b, "inertia", Some(6))?;
                [v[0], v[1], v[2], v[3], v[4], v[5]]
            };
            bodies.push(BodySpec {
                name: name(b).to_string(),
                joint: String::new(),
                origin: [0.0; 3],
                orientation: None,
                mass: self.number(b, "mass", None)?,
                com: self.vec3(b, "mass_center", Some([0.0; 3]))?.into(),
                inertia: InertiaSpec {
                    ixx: inertia[0],
                    iyy: inertia[1],
                    izz: inertia[2],
                    ixy: inertia[3],
                    ixz: inertia[4],
                    iyz: inertia[5],
                },
                wrap_objects: wraps,
            });
        }
        if let Some(g) = child(model, "Ground") {
            self.offset_frames(g, "ground")?;
            for w in objects(child(g, "WrapObjectSet")) {
                if let Some(ws) = self.wrap_object(w)? {
                    self.summary.wrap_objects.push((ws.name.clone(), w.tag().to_string()));
                    ground_wraps.push(ws);
                }
            }
        }
        Ok((bodies, ground_wraps))
    }

    /// The `PhysicalOffsetFrame`s among the components of a body (or ground), placed on it
    /// (their parent `..`, the body).
    fn offset_frames(&mut self, b: Node, body: &str) -> Result<()> {
        let Some(cs) = child(b, "components") else { return Ok(()) };
        for f in cs.elements().filter(|f| f.has_tag("PhysicalOffsetFrame")) {
            let parent = text(f, "socket_parent").unwrap_or("..");
            if !matches!(parent, ".." | "../") && Self::socket_target(parent) != body {
                continue; // an offset of another offset: not referenced by the models seen
            }
            let x = joints::Xf::offset(
                self.vec3(f, "translation", Some([0.0; 3]))?,
                self.vec3(f, "orientation", Some([0.0; 3]))?,
            );
            self.offsets.insert(format!("{body}/{}", name(f)), (body.to_string(), x));
        }
        Ok(())
    }

    fn wrap_object(&mut self, w: Node) -> Result<Option<WrapObjectSpec>> {
        let shape = match w.tag() {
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

    /// Description: credits, what was done, what was left out.
    fn description(&self, model: Node) -> String {
        let mut desc = format!("Imported from {} by `sinew import`.", file_name(self.path));
        if let Some(c) = text(model, "credits") {
            desc += &format!(" Credits: {c}");
        }
        if let Some(p) = text(model, "publications") {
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
        if !self.summary.disabled.is_empty() {
            desc += &format!(" Left out as OpenSim does (appliesForce false): {}.", self.summary.disabled.join("; "));
        }
        if !self.summary.skipped.is_empty() {
            desc +=
                &format!(" Skipped (not part of the musculoskeletal problem): {}.", self.summary.skipped.join("; "));
        }
        for w in &self.summary.warnings {
            desc += &format!(" WARNING: {w}.");
        }
        if !self.summary.dropped.is_empty() {
            desc += &format!(
                " WARNING: unsupported elements dropped by --skip-unsupported: {}.",
                self.summary.dropped.join("; ")
            );
        }
        desc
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

/// Ground's wrap objects ride on a massless frame welded to ground at its origin (sinew
/// keeps wrap objects on bodies); it adds nothing to M, c or g.
fn weld_ground_wraps(joints: &mut Vec<JointSpec>, bodies: &mut Vec<BodySpec>, wraps: Vec<WrapObjectSpec>) {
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
        wrap_objects: wraps,
    });
}

/// `x` rounded to six significant digits, as C++'s default stream output writes it (how
/// OpenSim 4 converts an OpenSim 3 body's inertia entries).
fn six_significant_digits(x: f64) -> f64 {
    format!("{x:.5e}").parse().unwrap_or(x)
}

/// At most 80 characters of a value for an error message.
fn clip(t: &str) -> String {
    if t.chars().count() <= 80 {
        t.to_string()
    } else {
        format!("{}…", t.chars().take(80).collect::<String>())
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
