//! Muscles of an OpenSim model: the path (points of every kind, wraps) and the
//! musculotendon parameters, read into the problem file's muscle form.

use super::coordinates::Coord;
use super::xml::{child, name, objects, path_of, text, Node};
use super::Reader;
use crate::error::{FieldError, Result};
use crate::io::problem::schema::{
    BodySpec, ConditionalSpec, MovingAxisSpec, MovingSpec, MuscleSpec, PathPointSpec, PathWrapSpec,
};
use crate::model::curves::schutte1993::Knots;
use crate::model::curves::{DeGroote2016, Millard2012Params, Schutte1993Params, Thelen2003};
use crate::model::{CurveFamily, FunctionSpec};
use std::collections::HashMap;

/// The curve family of one imported muscle with its parameters (exactly one set for an
/// OpenSim family).
pub(super) struct Family {
    pub model: CurveFamily,
    pub thelen2003: Option<Thelen2003>,
    pub degroote2016: Option<DeGroote2016>,
    pub millard2012: Option<Millard2012Params>,
    pub schutte1993: Option<Schutte1993Params>,
}

impl Reader<'_> {
    pub(super) fn muscle(
        &mut self,
        m: Node,
        coords: &HashMap<String, Coord>,
        body_names: &[String],
        bodies: &[BodySpec],
    ) -> Result<Option<MuscleSpec>> {
        let mname = name(m).to_string();
        let class = m.tag();
        let gp = child(m, "GeometryPath").ok_or_else(|| self.err(m, "missing <GeometryPath>"))?;
        let mut path = Vec::new();
        let pps = child(gp, "PathPointSet").and_then(|s| child(s, "objects"));
        let mut index_of_point = Vec::new();
        for p in pps.map(|o| o.elements().collect::<Vec<_>>()).unwrap_or_default() {
            let frame = text(p, "socket_parent_frame").or_else(|| text(p, "body")).unwrap_or("");
            // A body, or an offset frame a body owns (the point is then moved into the body).
            let Some((body, in_body)) = self.model_frame(frame, body_names) else {
                return Err(self.err(p, format!("parent frame `{frame}` is not a body (missing body?)")));
            };
            let offset = (!body_names.iter().any(|b| Self::socket_target(frame) == b)).then_some(in_body);
            if offset.is_some() && p.has_tag("MovingPathPoint") {
                self.unsupported(p, &format!("a moving path point on the offset frame `{frame}`"))?;
                index_of_point.push(None);
                continue;
            }
            let coord_name = |s: Option<&str>| s.map(|c| Self::socket_target(c).to_string());
            let mut spec = PathPointSpec { body, point: [0.0; 3], conditional: None, moving: None };
            match p.tag() {
                "PathPoint" => spec.point = self.vec3(p, "location", None)?.into(),
                "ConditionalPathPoint" => {
                    spec.point = self.vec3(p, "location", None)?.into();
                    let c = coord_name(text(p, "socket_coordinate").or_else(|| text(p, "coordinate")))
                        .ok_or_else(|| self.err(p, "missing <socket_coordinate>"))?;
                    let r = self.numbers(p, "range", Some(2))?;
                    match coords.get(&c) {
                        None => return Err(self.err(p, format!("unknown coordinate `{c}`"))),
                        Some(Coord::Locked(v)) => {
                            if !(r[0] <= *v && *v <= r[1]) {
                                index_of_point.push(None);
                                continue; // never active
                            }
                        }
                        Some(_) => spec.conditional = Some(ConditionalSpec { coordinate: c, range: [r[0], r[1]] }),
                    }
                }
                "MovingPathPoint" => {
                    let mut axes = Vec::new();
                    for (ax, sock) in
                        [("x", "socket_x_coordinate"), ("y", "socket_y_coordinate"), ("z", "socket_z_coordinate")]
                    {
                        let prop = child(p, &format!("{ax}_location"))
                            .ok_or_else(|| self.err(p, format!("missing <{ax}_location>")))?;
                        let f = self.function_in(prop)?;
                        let c = coord_name(text(p, sock).or_else(|| text(p, &format!("{ax}_coordinate"))))
                            .filter(|c| !c.is_empty());
                        let (c, f) = match c.as_ref().and_then(|c| coords.get(c).map(|k| (c, k))) {
                            Some((_, Coord::Locked(v))) => {
                                let val = crate::model::CoordinateFunction::from_spec(&f)
                                    .map_err(|w| self.err(p, w))?
                                    .value(*v);
                                (None, FunctionSpec::Constant { value: val })
                            }
                            Some((c, _)) => (Some(c.clone()), f),
                            None => {
                                if let Some(c) = &c {
                                    return Err(self.err(p, format!("unknown coordinate `{c}`")));
                                }
                                (None, f)
                            }
                        };
                        axes.push(MovingAxisSpec { coordinate: c, function: f });
                    }
                    let z = axes.pop().expect("3");
                    let y = axes.pop().expect("3");
                    let x = axes.pop().expect("3");
                    spec.point = [0.0; 3];
                    spec.moving = Some(MovingSpec { x, y, z });
                }
                other => {
                    self.unsupported(p, &format!("path point type `{other}`"))?;
                    index_of_point.push(None);
                    continue;
                }
            }
            if let Some(x) = &offset {
                spec.point = x.apply(nalgebra::Vector3::from(spec.point)).into();
            }
            index_of_point.push(Some(path.len()));
            path.push(spec);
        }
        if path.len() < 2 {
            return Err(self.err(gp, format!("muscle `{mname}` needs at least two path points, has {}", path.len())));
        }
        let mut wraps = Vec::new();
        for w in objects(child(gp, "PathWrapSet")) {
            let obj = text(w, "wrap_object").unwrap_or("").to_string();
            let known = bodies.iter().flat_map(|b| b.wrap_objects.iter()).any(|o| o.name == obj);
            if !known {
                if self.opts.skip_unsupported && self.summary.dropped.iter().any(|d| d.contains(&format!("[{obj}]"))) {
                    self.summary.dropped.push(format!("{} (wraps over the dropped `{obj}`)", path_of(w)));
                    continue;
                }
                return Err(self.err(w, format!("unknown wrap object `{obj}`")));
            }
            // Absent or empty: the whole path; present, it must hold two numbers.
            let r = match text(w, "range") {
                None => vec![-1.0, -1.0],
                Some(_) => self.numbers(w, "range", Some(2))?,
            };
            // OpenSim: 1-based indices into the path point set; < 1 means the first/last.
            let n_all = index_of_point.len();
            let first = if r[0] < 1.0 { 1 } else { r[0] as usize };
            let last = if r[1] < 1.0 { n_all } else { r[1] as usize };
            let range = if r[0] < 1.0 && r[1] < 1.0 {
                None
            } else {
                // Map onto the imported points (points dropped as never active are skipped).
                let firsts: Vec<usize> = (first..=last.min(n_all)).filter_map(|i| index_of_point[i - 1]).collect();
                match (firsts.first(), firsts.last()) {
                    (Some(a), Some(b)) => Some([a + 1, b + 1]),
                    _ => continue,
                }
            };
            let method = text(w, "method").unwrap_or("hybrid");
            if method != "hybrid" {
                self.notes.push(format!("{}: wrap method `{method}` is computed as `hybrid`.", path_of(w)));
            }
            wraps.push(PathWrapSpec { object: obj, range });
        }
        let f_max = self.number(m, "max_isometric_force", None)?;
        let l_opt = self.number(m, "optimal_fiber_length", None)?;
        let l_slack = self.number(m, "tendon_slack_length", None)?;
        let penn = self.number(m, "pennation_angle_at_optimal", Some(0.0))?;
        let vmax = self.number(m, "max_contraction_velocity", Some(10.0))?;
        let family = self.family(m, class)?;
        self.notes.push(format!("{mname}: {class} as `{}`.", family.model.name()));
        Ok(Some(MuscleSpec {
            name: mname,
            model: Some(family.model),
            f_max,
            l_opt,
            l_slack,
            // A Schutte muscle's velocity scale is its time_scale's (the family's docs).
            v_max: (family.model != CurveFamily::Schutte1993).then_some(vmax * l_opt),
            pennation_deg: Some(penn.to_degrees()),
            strain_at_f_max: None,
            parallel_element: None,
            thelen2003: family.thelen2003,
            degroote2016: family.degroote2016,
            millard2012: family.millard2012,
            schutte1993: family.schutte1993,
            path: Some(path),
            wraps,
            wrapping: None,
            constant_moment_arms: None,
        }))
    }
}

impl Reader<'_> {
    /// `<tag>` of `n` as a number when present (OpenSim writes every property, but a
    /// hand-written model may leave one out: then OpenSim's default applies).
    fn set_number(&self, n: Node, tag: &str, into: &mut f64) -> Result<()> {
        if text(n, tag).is_some() {
            *into = self.number(n, tag, None)?;
        }
        Ok(())
    }

    /// The knots of Schutte curve `curve` of muscle `m` (a `SimmSpline` or
    /// `NaturalCubicSpline` element with that name, or a property element of that name
    /// holding one), `None` when the file leaves it out.
    fn schutte_curve(&self, m: Node, curve: &str) -> Result<Option<Knots>> {
        let named = m.elements().find(|e| name(*e) == curve && e.tag().ends_with("Spline"));
        let node = match named.or_else(|| child(m, curve).and_then(|c| c.elements().next())) {
            Some(n) => n,
            None => return Ok(None),
        };
        if !matches!(node.tag(), "SimmSpline" | "NaturalCubicSpline") {
            return Err(self.err(node, format!("{curve}: a `{}` is not supported (a SimmSpline is)", node.tag())));
        }
        let (x, y) = (self.numbers(node, "x", None)?, self.numbers(node, "y", None)?);
        Ok(Some(Knots { x, y }))
    }

    /// `<tag>` of `n` as a number when present.
    fn optional_number(&self, n: Node, tag: &str) -> Result<Option<f64>> {
        if text(n, tag).is_some() {
            Ok(Some(self.number(n, tag, None)?))
        } else {
            Ok(None)
        }
    }

    /// The curve family of muscle `m` of OpenSim class `class`, with every curve parameter the
    /// XML gives and OpenSim 4.6's defaults (the families' `Default`s) for the others.
    ///
    /// `Millard2012EquilibriumMuscle` with `fiber_damping > 0` (OpenSim's damped model) takes
    /// the adjustments OpenSim makes when it finalizes the muscle: the active force–length
    /// `minimum_value` and the force–velocity slopes at `±V_max` become 0 (each recorded in
    /// the description when it changes a value from the file).
    pub(super) fn family(&mut self, m: Node, class: &str) -> Result<Family> {
        let mut f = Family {
            model: CurveFamily::Authors,
            thelen2003: None,
            degroote2016: None,
            millard2012: None,
            schutte1993: None,
        };
        match class {
            "Schutte1993Muscle_Deprecated" => {
                let mut p = Schutte1993Params::default();
                for (tag, v) in [
                    ("time_scale", &mut p.time_scale),
                    ("activation1", &mut p.activation1),
                    ("activation2", &mut p.activation2),
                    ("damping", &mut p.damping),
                ] {
                    self.set_number(m, tag, v)?;
                }
                // Each curve is a `SimmSpline` named after its property; a passive curve the
                // file leaves out is OpenSim's exponential.
                for (curve, into) in [
                    ("tendon_force_length_curve", &mut p.tendon_force_length_curve),
                    ("active_force_length_curve", &mut p.active_force_length_curve),
                ] {
                    if let Some(k) = self.schutte_curve(m, curve)? {
                        *into = k;
                    }
                }
                p.passive_force_length_curve = self.schutte_curve(m, "passive_force_length_curve")?;
                p.validate().map_err(|FieldError { field, reason: why }| {
                    self.err(m, format!("{class} parameter {field} {why}"))
                })?;
                f.model = CurveFamily::Schutte1993;
                f.schutte1993 = Some(p);
            }
            "Thelen2003Muscle" => {
                let mut p = Thelen2003::default();
                for (tag, v) in [
                    ("FmaxTendonStrain", &mut p.fmax_tendon_strain),
                    ("FmaxMuscleStrain", &mut p.fmax_muscle_strain),
                    ("KshapeActive", &mut p.kshape_active),
                    ("KshapePassive", &mut p.kshape_passive),
                    ("Af", &mut p.af),
                    ("Flen", &mut p.flen),
                    ("fv_linear_extrap_threshold", &mut p.fv_linear_extrap_threshold),
                    ("minimum_activation", &mut p.minimum_activation),
                ] {
                    self.set_number(m, tag, v)?;
                }
                p.validate().map_err(|FieldError { field, reason: why }| {
                    self.err(m, format!("{class} parameter {field} {why}"))
                })?;
                f.model = CurveFamily::Thelen2003;
                f.thelen2003 = Some(p);
            }
            "DeGrooteFregly2016Muscle" => {
                let mut p = DeGroote2016::default();
                for (tag, v) in [
                    ("tendon_strain_at_one_norm_force", &mut p.tendon_strain_at_one_norm_force),
                    ("passive_fiber_strain_at_one_norm_force", &mut p.passive_fiber_strain_at_one_norm_force),
                    ("active_force_width_scale", &mut p.active_force_width_scale),
                    ("fiber_damping", &mut p.fiber_damping),
                    ("min_control", &mut p.minimum_activation),
                ] {
                    self.set_number(m, tag, v)?;
                }
                p.ignore_passive_fiber_force = self.flag(m, "ignore_passive_fiber_force", p.ignore_passive_fiber_force);
                p.validate().map_err(|FieldError { field, reason: why }| {
                    self.err(m, format!("{class} parameter {field} {why}"))
                })?;
                f.model = CurveFamily::DeGroote2016;
                f.degroote2016 = Some(p);
            }
            _ => {
                let mut p = Millard2012Params::default();
                self.set_number(m, "fiber_damping", &mut p.fiber_damping)?;
                self.set_number(m, "minimum_activation", &mut p.minimum_activation)?;
                if let Some(c) = child(m, "ActiveForceLengthCurve") {
                    let a = &mut p.active_force_length;
                    for (tag, v) in [
                        ("min_norm_active_fiber_length", &mut a.min_norm_active_fiber_length),
                        ("transition_norm_fiber_length", &mut a.transition_norm_fiber_length),
                        ("max_norm_active_fiber_length", &mut a.max_norm_active_fiber_length),
                        ("shallow_ascending_slope", &mut a.shallow_ascending_slope),
                        ("minimum_value", &mut a.minimum_value),
                    ] {
                        self.set_number(c, tag, v)?;
                    }
                }
                if let Some(c) = child(m, "ForceVelocityCurve") {
                    let v = &mut p.force_velocity;
                    for (tag, x) in [
                        ("concentric_slope_at_vmax", &mut v.concentric_slope_at_vmax),
                        ("concentric_slope_near_vmax", &mut v.concentric_slope_near_vmax),
                        ("isometric_slope", &mut v.isometric_slope),
                        ("eccentric_slope_at_vmax", &mut v.eccentric_slope_at_vmax),
                        ("eccentric_slope_near_vmax", &mut v.eccentric_slope_near_vmax),
                        ("max_eccentric_velocity_force_multiplier", &mut v.max_eccentric_velocity_force_multiplier),
                        ("concentric_curviness", &mut v.concentric_curviness),
                        ("eccentric_curviness", &mut v.eccentric_curviness),
                    ] {
                        self.set_number(c, tag, x)?;
                    }
                }
                if let Some(c) = child(m, "FiberForceLengthCurve") {
                    let fl = &mut p.fiber_force_length;
                    self.set_number(c, "strain_at_zero_force", &mut fl.strain_at_zero_force)?;
                    self.set_number(c, "strain_at_one_norm_force", &mut fl.strain_at_one_norm_force)?;
                    fl.stiffness_at_low_force = self.optional_number(c, "stiffness_at_low_force")?;
                    fl.stiffness_at_one_norm_force = self.optional_number(c, "stiffness_at_one_norm_force")?;
                    fl.curviness = self.optional_number(c, "curviness")?;
                }
                if let Some(c) = child(m, "TendonForceLengthCurve") {
                    let t = &mut p.tendon_force_length;
                    self.set_number(c, "strain_at_one_norm_force", &mut t.strain_at_one_norm_force)?;
                    t.stiffness_at_one_norm_force = self.optional_number(c, "stiffness_at_one_norm_force")?;
                    t.norm_force_at_toe_end = self.optional_number(c, "norm_force_at_toe_end")?;
                    t.curviness = self.optional_number(c, "curviness")?;
                }
                if p.fiber_damping > 0.0 {
                    let mname = name(m).to_string();
                    for (what, v) in [
                        ("ActiveForceLengthCurve minimum_value", &mut p.active_force_length.minimum_value),
                        ("ForceVelocityCurve concentric_slope_at_vmax", &mut p.force_velocity.concentric_slope_at_vmax),
                        ("ForceVelocityCurve eccentric_slope_at_vmax", &mut p.force_velocity.eccentric_slope_at_vmax),
                    ] {
                        if *v != 0.0 {
                            self.notes.push(format!(
                                "{mname}: {what} {v} set to 0, as OpenSim does for the damped model (fiber_damping > 0)."
                            ));
                            *v = 0.0;
                        }
                    }
                }
                p.validate().map_err(|FieldError { field, reason: why }| {
                    self.err(m, format!("{class} parameter {field} {why}"))
                })?;
                f.model = CurveFamily::Millard2012;
                f.millard2012 = Some(p);
            }
        }
        Ok(f)
    }
}
