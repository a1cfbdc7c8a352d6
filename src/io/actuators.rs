//! The `actuators` list of a problem file (serde types, OpenSim's fields) and its validation
//! into [`Actuators`]. Every error names the file, the field (`actuators[i].body`, …) and the
//! reason.

use crate::error::{FieldError, Result, SinewError};
use crate::model::actuators::{Actuator, ActuatorKind, Actuators};
use crate::model::{Tree, GROUND};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::Path;

fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}
fn is_true(b: &bool) -> bool {
    *b
}
fn is_false(b: &bool) -> bool {
    !*b
}
fn x_axis() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}
fn z_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// One actuator as written in the problem file (`"kind": …`), with OpenSim's fields and
/// defaults. `optimal_force` (default 1) is the actuation per unit control (N·m, or N on a
/// translation or for a point force); the controls lie in `[min_control, max_control]`
/// (default unbounded: OpenSim's −∞, +∞).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActuatorSpec {
    /// OpenSim's `CoordinateActuator`: `τ_c = a` on one coordinate.
    CoordinateActuator {
        /// Unique name (among muscles and actuators).
        name: String,
        /// The coordinate (an independent one).
        coordinate: String,
        /// Actuation per unit control (N·m or N, > 0).
        #[serde(default = "one")]
        optimal_force: f64,
        /// Smallest control (default unbounded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        min_control: Option<f64>,
        /// Largest control (default unbounded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_control: Option<f64>,
    },
    /// OpenSim's `PointActuator`: the force `a d̂` at a point of a body.
    PointActuator {
        /// Unique name.
        name: String,
        /// The body (not ground).
        body: String,
        /// The point (m): in the body frame, or in ground when `point_is_global`.
        #[serde(default)]
        point: [f64; 3],
        /// The point is fixed in ground (default false).
        #[serde(default, skip_serializing_if = "is_false")]
        point_is_global: bool,
        /// Direction of the force (normalised; default x): in the body frame, or in ground
        /// when `force_is_global`.
        #[serde(default = "x_axis")]
        direction: [f64; 3],
        /// The direction is in ground (default false).
        #[serde(default, skip_serializing_if = "is_false")]
        force_is_global: bool,
        /// Actuation per unit control (N, > 0).
        #[serde(default = "one")]
        optimal_force: f64,
        /// Smallest control (default unbounded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        min_control: Option<f64>,
        /// Largest control (default unbounded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_control: Option<f64>,
    },
    /// OpenSim's `TorqueActuator`: `a â` on body A and `−a â` on body B.
    TorqueActuator {
        /// Unique name.
        name: String,
        /// Body A (a body or `ground`), receiving `+a â` (OpenSim's `bodyA`).
        #[serde(alias = "bodyA")]
        body_a: String,
        /// Body B (a body or `ground`), receiving `−a â` (OpenSim's `bodyB`).
        #[serde(alias = "bodyB")]
        body_b: String,
        /// Axis (normalised; default z): in ground when `torque_is_global`, else in body A.
        #[serde(default = "z_axis")]
        axis: [f64; 3],
        /// The axis is in ground (default true, OpenSim's).
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        torque_is_global: bool,
        /// Actuation per unit control (N·m, > 0).
        #[serde(default = "one")]
        optimal_force: f64,
        /// Smallest control (default unbounded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        min_control: Option<f64>,
        /// Largest control (default unbounded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        max_control: Option<f64>,
    },
}

impl ActuatorSpec {
    /// The actuator's name.
    pub fn name(&self) -> &str {
        match self {
            ActuatorSpec::CoordinateActuator { name, .. }
            | ActuatorSpec::PointActuator { name, .. }
            | ActuatorSpec::TorqueActuator { name, .. } => name,
        }
    }

    /// OpenSim's class of the actuator (`CoordinateActuator`, …).
    pub fn class(&self) -> &'static str {
        match self {
            ActuatorSpec::CoordinateActuator { .. } => "CoordinateActuator",
            ActuatorSpec::PointActuator { .. } => "PointActuator",
            ActuatorSpec::TorqueActuator { .. } => "TorqueActuator",
        }
    }

    /// `(optimal_force, min_control, max_control)` as written.
    fn scale(&self) -> (f64, Option<f64>, Option<f64>) {
        match self {
            ActuatorSpec::CoordinateActuator { optimal_force, min_control, max_control, .. }
            | ActuatorSpec::PointActuator { optimal_force, min_control, max_control, .. }
            | ActuatorSpec::TorqueActuator { optimal_force, min_control, max_control, .. } => {
                (*optimal_force, *min_control, *max_control)
            }
        }
    }
}

struct Cx<'a> {
    path: &'a Path,
    at: String,
    /// The actuator came from an OpenSim file: fields by their XML tags (`bodyA`).
    xml: bool,
}

impl Cx<'_> {
    fn err(&self, field: &str, reason: impl Into<String>) -> SinewError {
        let field = match (self.xml, field) {
            (true, "body_a") => "bodyA",
            (true, "body_b") => "bodyB",
            (_, f) => f,
        };
        SinewError::Invalid {
            path: self.path.to_path_buf(),
            field: format!("{}.{field}", self.at),
            reason: reason.into(),
        }
    }
    /// A finite non-zero vector, normalised.
    fn unit(&self, field: &str, v: [f64; 3]) -> Result<Vector3<f64>> {
        let v = self.finite3(field, v)?;
        if v.norm() == 0.0 {
            return Err(self.err(field, "must not be the zero vector"));
        }
        Ok(v.normalize())
    }
    fn finite3(&self, field: &str, v: [f64; 3]) -> Result<Vector3<f64>> {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(self.err(&format!("{field}[{i}]"), format!("must be a finite number, got {}", v[i])));
        }
        Ok(Vector3::from(v))
    }
    /// A body by name: `Some(index)`, or `None` for ground when `ground` is allowed.
    fn body(&self, tree: &Tree, field: &str, name: &str, ground: bool) -> Result<Option<usize>> {
        if name == GROUND {
            if ground {
                return Ok(None);
            }
            return Err(self.err(field, "must be a body of the model, not `ground` (a force on ground moves nothing)"));
        }
        match tree.bodies.iter().position(|b| b.name == name) {
            Some(b) => Ok(Some(b)),
            None => {
                let known: Vec<&str> = tree.bodies.iter().map(|b| b.name.as_str()).collect();
                Err(self.err(
                    field,
                    format!(
                        "unknown body `{name}` (the model's bodies: {}{})",
                        if ground { "ground, " } else { "" },
                        known.join(", ")
                    ),
                ))
            }
        }
    }
}

/// Where an actuator of a list is, for errors: `actuators[i]` in a problem file, or its
/// element `ForceSet/objects/<Class>[<name>]` in an OpenSim actuator file.
fn label(spec: &ActuatorSpec, i: usize, xml: bool) -> String {
    if xml {
        format!("ForceSet/objects/{}[{}]", spec.class(), spec.name())
    } else {
        format!("actuators[{i}]")
    }
}

/// Validate the `actuators` list against the model's tree (bodies and independent
/// coordinates) and its muscle names (a name is unique among muscles and actuators: both
/// name columns of the outputs); `path` names the file in errors.
pub fn validate(specs: &[ActuatorSpec], tree: &Tree, muscles: &[String], path: &Path) -> Result<Actuators> {
    let coords = tree.coordinate_names();
    let items = specs
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            let cx = Cx { path, at: label(spec, i, false), xml: false };
            actuator(spec, &specs[..i], &coords, tree, muscles, &cx, &|k| label(&specs[k], k, false))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Actuators { items })
}

/// Check the actuators `specs[from..]` that came from the OpenSim actuator file `path` (after
/// the problem's own, `specs[..from]`) as [`validate`] does, the errors naming that file and
/// each actuator's XML element (`ForceSet/objects/CoordinateActuator[FX].coordinate`).
pub(crate) fn check_appended(
    specs: &[ActuatorSpec],
    from: usize,
    tree: &Tree,
    muscles: &[String],
    path: &Path,
) -> Result<()> {
    let coords = tree.coordinate_names();
    for (i, spec) in specs.iter().enumerate().skip(from) {
        let cx = Cx { path, at: label(spec, i, true), xml: true };
        actuator(spec, &specs[..i], &coords, tree, muscles, &cx, &|k| label(&specs[k], k, k >= from))?;
    }
    Ok(())
}

/// One actuator, checked against the earlier ones `before` (names unique; `name_of` says
/// where they are), the coordinates, the tree and the muscle names.
fn actuator(
    spec: &ActuatorSpec,
    before: &[ActuatorSpec],
    coords: &[String],
    tree: &Tree,
    muscles: &[String],
    cx: &Cx,
    name_of: &dyn Fn(usize) -> String,
) -> Result<Actuator> {
    let name = spec.name();
    if name.is_empty() || name.chars().any(|c| c.is_whitespace() || c.is_control() || c == ',') {
        return Err(cx.err("name", format!("`{name}` must be non-empty without blanks or commas (it names columns)")));
    }
    if let Some(k) = before.iter().position(|s| s.name() == name) {
        return Err(cx.err("name", format!("`{name}` is also the name of {}: names must be unique", name_of(k))));
    }
    if muscles.iter().any(|m| m == name) {
        return Err(cx.err("name", format!("`{name}` is also a muscle's name: names must be unique")));
    }
    let (optimal_force, lo, hi) = spec.scale();
    if !(optimal_force.is_finite() && optimal_force > 0.0) {
        return Err(cx.err("optimal_force", format!("must be finite and > 0, got {optimal_force}")));
    }
    let min_control = lo.unwrap_or(f64::NEG_INFINITY);
    let max_control = hi.unwrap_or(f64::INFINITY);
    for (field, v) in [("min_control", lo), ("max_control", hi)] {
        if v.is_some_and(|x| x.is_nan()) {
            return Err(cx.err(field, "must be a number (leave it out for no bound)"));
        }
    }
    if min_control > max_control {
        return Err(cx.err("max_control", format!("{max_control} is below min_control {min_control}")));
    }
    let kind = match spec {
        ActuatorSpec::CoordinateActuator { coordinate, .. } => {
            let k = super::coordinate_index(coords, coordinate).map_err(|why| cx.err("coordinate", why))?;
            ActuatorKind::Coordinate { coordinate: k }
        }
        ActuatorSpec::PointActuator { body, point, point_is_global, direction, force_is_global, .. } => {
            ActuatorKind::Point {
                body: cx.body(tree, "body", body, false)?.expect("ground refused"),
                point: cx.finite3("point", *point)?,
                point_is_global: *point_is_global,
                direction: cx.unit("direction", *direction)?,
                force_is_global: *force_is_global,
            }
        }
        ActuatorSpec::TorqueActuator { body_a, body_b, axis, torque_is_global, .. } => {
            let a = cx.body(tree, "body_a", body_a, true)?;
            let b = cx.body(tree, "body_b", body_b, true)?;
            if a == b {
                return Err(cx.err("body_b", format!("is body_a (`{body_a}`): the torques would cancel")));
            }
            ActuatorKind::Torque {
                body_a: a,
                body_b: b,
                axis: cx.unit("axis", *axis)?,
                torque_is_global: *torque_is_global,
            }
        }
    };
    Ok(Actuator { name: name.to_string(), kind, optimal_force, min_control, max_control })
}

/// The suffix of a reserve actuator's name: `<coordinate>_reserve`.
pub const RESERVE_SUFFIX: &str = "_reserve";

/// Reserve actuators on every coordinate (`--reserves F_OPT [--reserve-weight W]`): one
/// OpenSim `CoordinateActuator` per coordinate named `<coordinate>_reserve` with unbounded
/// controls (OpenSim's default), as OpenSim's static optimisation creates them on every
/// unconstrained coordinate (it names them `<coordinate>_actuator`; sinew's `_reserve` says
/// what they are for). A weight `W` on the control squared is the actuator of optimal force
/// `F_OPT/√W`: the cost `W x²` with actuation `x F_OPT` is `x'²` with `x' = √W x` and
/// actuation `x' F_OPT/√W`. `F_OPT = 0` adds none. Errors name the setting (`optimal_force`
/// or `weight`).
pub fn reserve_specs(
    coordinates: &[String],
    optimal_force: f64,
    weight: Option<f64>,
) -> std::result::Result<Vec<ActuatorSpec>, FieldError> {
    if !(optimal_force.is_finite() && optimal_force >= 0.0) {
        return Err(FieldError::new("optimal_force", format!("must be finite and ≥ 0, got {optimal_force}")));
    }
    let weight = weight.unwrap_or(1.0);
    if !(weight.is_finite() && weight > 0.0) {
        return Err(FieldError::new("weight", format!("must be finite and > 0, got {weight}")));
    }
    if optimal_force == 0.0 {
        return Ok(Vec::new());
    }
    Ok(coordinates
        .iter()
        .map(|c| ActuatorSpec::CoordinateActuator {
            name: format!("{c}{RESERVE_SUFFIX}"),
            coordinate: c.clone(),
            optimal_force: optimal_force / weight.sqrt(),
            min_control: None,
            max_control: None,
        })
        .collect())
}
