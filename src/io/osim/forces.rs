//! The model's `ForceSet`: muscles, `CoordinateLimitForce`s (as `coordinate_limit` loads),
//! actuators; forces OpenSim does not apply (`appliesForce` false) are left out and listed;
//! contact and other non-musculoskeletal forces are skipped by name.

use super::coordinates::{Coord, Coordinates, MotionType};
use super::xml::{child, name, objects, path_of, text, Node};
use super::Reader;
use crate::error::Result;
use crate::io::actuators::ActuatorSpec;
use crate::io::loads::LoadSpec;
use crate::io::problem::schema::{BodySpec, MuscleSpec};
use crate::model::CurveFamily;
use std::collections::BTreeMap;

/// The muscle classes converted.
const MUSCLES: [&str; 4] =
    ["Thelen2003Muscle", "Millard2012EquilibriumMuscle", "DeGrooteFregly2016Muscle", "Schutte1993Muscle_Deprecated"];

/// What the force set became.
pub(super) struct Forces {
    pub muscles: Vec<MuscleSpec>,
    /// Muscles per OpenSim class.
    families: BTreeMap<String, usize>,
    pub loads: Vec<LoadSpec>,
    pub actuators: Vec<ActuatorSpec>,
}

impl Forces {
    /// The curve families of the muscles, for the summary and the description.
    pub(crate) fn curve_family(&self) -> String {
        if self.muscles.is_empty() {
            return "none (no muscles)".into();
        }
        let fam: Vec<String> = self
            .families
            .iter()
            .map(|(k, v)| {
                let family = match k.as_str() {
                    "Thelen2003Muscle" => CurveFamily::Thelen2003,
                    "DeGrooteFregly2016Muscle" => CurveFamily::DeGroote2016,
                    "Schutte1993Muscle_Deprecated" => CurveFamily::Schutte1993,
                    _ => CurveFamily::Millard2012,
                };
                format!("{} ({v} {k})", family.name())
            })
            .collect();
        format!("{} with the parameters of the model", fam.join(", "))
    }
}

/// A load name from an OpenSim name (letters, digits, `_`, `-`).
fn load_name(s: &str) -> String {
    s.chars().map(|c| if c.is_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect()
}

impl Reader<'_> {
    /// Whether OpenSim applies force `f`: `appliesForce` (OpenSim 4) and not `isDisabled`
    /// (OpenSim 3).
    pub(super) fn applies_force(&mut self, f: Node) -> bool {
        self.flag(f, "appliesForce", true) && !self.flag(f, "isDisabled", false)
    }

    pub(super) fn forces(
        &mut self,
        model: Node,
        coords: &Coordinates,
        body_names: &[String],
        bodies: &[BodySpec],
    ) -> Result<Forces> {
        let mut out =
            Forces { muscles: Vec::new(), families: BTreeMap::new(), loads: Vec::new(), actuators: Vec::new() };
        for f in objects(child(model, "ForceSet")) {
            let class = f.tag();
            if !self.applies_force(f) {
                self.summary.disabled.push(format!("{} ({class})", path_of(f)));
                continue;
            }
            match class {
                c if MUSCLES.contains(&c) => {
                    if let Some(m) = self.muscle(f, &coords.map, body_names, bodies)? {
                        *out.families.entry(class.to_string()).or_default() += 1;
                        self.summary.muscles.push((m.name.clone(), class.to_string()));
                        out.muscles.push(m);
                    }
                }
                c if c.ends_with("Muscle") || c.contains("Muscle_") => {
                    self.unsupported(f, &format!("muscle model `{c}`"))?;
                }
                "CoordinateLimitForce" => {
                    if let Some(l) = self.coordinate_limit(f, coords)? {
                        self.summary.passive.push((l.name().to_string(), class.to_string()));
                        out.loads.push(l);
                    }
                }
                "CoordinateActuator" | "PointActuator" | "TorqueActuator" => {
                    if let Some(a) = self.model_actuator(f, coords)? {
                        self.summary.actuators.push((a.name().to_string(), class.to_string()));
                        out.actuators.push(a);
                    }
                }
                _ => self.skip(f),
            }
        }
        Ok(out)
    }

    /// An actuator of the model (see [`Reader::acts_on_free`]).
    fn model_actuator(&mut self, f: Node, coords: &Coordinates) -> Result<Option<ActuatorSpec>> {
        let spec = self.actuator(f)?;
        if let ActuatorSpec::CoordinateActuator { coordinate, .. } = &spec {
            if !self.acts_on_free(f, coords, coordinate, "an actuator")? {
                return Ok(None);
            }
        }
        Ok(Some(spec))
    }

    /// Whether force `f` (`what`: "an actuator") on `coordinate` is kept: on a locked
    /// coordinate it acts on nothing and is left out (noted); on a coupled one it is
    /// unsupported; an unknown coordinate is an error.
    fn acts_on_free(&mut self, f: Node, coords: &Coordinates, coordinate: &str, what: &str) -> Result<bool> {
        match coords.map.get(coordinate) {
            None => Err(self.err(f, format!("unknown coordinate `{coordinate}`"))),
            Some(Coord::Locked(_)) => {
                self.notes.push(format!("{}: left out ({what} on the locked coordinate {coordinate}).", name(f)));
                Ok(false)
            }
            Some(Coord::Coupled) => {
                self.unsupported(f, &format!("{what} on the coupled coordinate `{coordinate}`"))?;
                Ok(false)
            }
            Some(Coord::Free) => Ok(true),
        }
    }

    /// A `CoordinateLimitForce` as a `coordinate_limit` load in SI units: for a rotational
    /// coordinate OpenSim's limits and transition are in degrees and its stiffness and
    /// damping per degree (w = π/180: `q = w q_file`, `K = K_file / w`, `c = c_file / w`).
    fn coordinate_limit(&mut self, f: Node, coords: &Coordinates) -> Result<Option<LoadSpec>> {
        let coordinate = Self::socket_target(text(f, "coordinate").unwrap_or("")).to_string();
        if !self.acts_on_free(f, coords, &coordinate, "a limit force")? {
            return Ok(None);
        }
        let w = match coords.motion.get(&coordinate) {
            Some(MotionType::Rotational) => std::f64::consts::PI / 180.0,
            _ => 1.0,
        };
        let transition = self.number(f, "transition", Some(0.1))? * w;
        if transition.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(self.err(f, format!("<transition> must be > 0, got {}", transition / w)));
        }
        let mut n = load_name(name(f));
        if n.is_empty() {
            n = format!("{coordinate}_limit");
        }
        if n != name(f) {
            self.notes.push(format!("{}: load named `{n}`.", name(f)));
        }
        Ok(Some(LoadSpec::CoordinateLimit {
            name: n,
            known: true,
            coordinate,
            upper_limit: self.number(f, "upper_limit", Some(0.0))? * w,
            upper_stiffness: self.number(f, "upper_stiffness", Some(1.0))? / w,
            lower_limit: self.number(f, "lower_limit", Some(0.0))? * w,
            lower_stiffness: self.number(f, "lower_stiffness", Some(1.0))? / w,
            damping: self.number(f, "damping", Some(0.001))? / w,
            transition,
        }))
    }

    /// One actuator element (`CoordinateActuator`, `PointActuator`, `TorqueActuator`) with
    /// OpenSim's defaults; unbounded controls (`-Inf`, `Inf`) are left out.
    pub(super) fn actuator(&mut self, f: Node) -> Result<ActuatorSpec> {
        let name_ = name(f).to_string();
        let optimal_force = self.number(f, "optimal_force", Some(1.0))?;
        let bound = |r: &Self, tag: &str| -> Result<Option<f64>> {
            if text(f, tag).is_none() {
                return Ok(None);
            }
            let v = r.parse_numbers(f, tag, Some(1), true)?[0];
            Ok(v.is_finite().then_some(v))
        };
        let (min_control, max_control) = (bound(self, "min_control")?, bound(self, "max_control")?);
        let target = |tag: &str| Self::socket_target(text(f, tag).unwrap_or("")).to_string();
        let required = |r: &Self, tag: &str| -> Result<String> {
            let t = target(tag);
            if t.is_empty() {
                return Err(r.err(f, format!("missing <{tag}>")));
            }
            Ok(t)
        };
        Ok(match f.tag() {
            "CoordinateActuator" => ActuatorSpec::CoordinateActuator {
                name: name_,
                coordinate: required(self, "coordinate")?,
                optimal_force,
                min_control,
                max_control,
            },
            "PointActuator" => ActuatorSpec::PointActuator {
                name: name_,
                body: required(self, "body")?,
                point: self.vec3(f, "point", Some([0.0; 3]))?.into(),
                point_is_global: self.flag(f, "point_is_global", false),
                direction: self.vec3(f, "direction", Some([1.0, 0.0, 0.0]))?.into(),
                force_is_global: self.flag(f, "force_is_global", false),
                optimal_force,
                min_control,
                max_control,
            },
            "TorqueActuator" => ActuatorSpec::TorqueActuator {
                name: name_,
                body_a: required(self, "bodyA")?,
                body_b: required(self, "bodyB")?,
                axis: self.vec3(f, "axis", Some([0.0, 0.0, 1.0]))?.into(),
                torque_is_global: self.flag(f, "torque_is_global", true),
                optimal_force,
                min_control,
                max_control,
            },
            other => {
                return Err(self.err(
                    f,
                    format!(
                        "unsupported actuator `{other}` (supported: CoordinateActuator, PointActuator, TorqueActuator)"
                    ),
                ))
            }
        })
    }
}
