//! Coordinates and constraints: which OpenSim coordinates stay in `q`, which are frozen
//! (locked, prescribed by a constant, or of a dropped joint) and which follow another through
//! a `CoordinateCouplerConstraint` (`q_dep = s f(q_ind)`, any one-coordinate function: the
//! tree applies the chain rule through it, so `M`, `c`, `g` and the moment arms come out in
//! the independent coordinates). Also OpenSim's motion type of every coordinate, which
//! decides the units of a `CoordinateLimitForce`.

use super::joints::{builtin_rotational, supported, JointDesc};
use super::xml::{child, elements, name, objects, text, Node};
use super::Reader;
use crate::error::Result;
use crate::io::problem::schema::{CoordinateSpec, CoupledSpec};
use crate::model::{CoordinateFunction, FunctionSpec};
use std::collections::HashMap;

/// What a coordinate name stands for after locking and coupling.
#[derive(Clone, Debug)]
pub(super) enum Coord {
    /// In `q`.
    Free,
    /// Frozen at a value (rad or m).
    Locked(f64),
    /// A function of a free coordinate (recorded in the problem's coordinate list).
    Coupled,
}

/// OpenSim's `Coordinate::getMotionType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum MotionType {
    Rotational,
    Translational,
    Coupled,
}

/// The coordinates of the model.
pub(super) struct Coordinates {
    /// The problem's coordinates (independent and coupled), in file order.
    pub specs: Vec<CoordinateSpec>,
    /// Every OpenSim coordinate name.
    pub map: HashMap<String, Coord>,
    /// OpenSim's motion type of every coordinate.
    pub motion: HashMap<String, MotionType>,
}

/// Whether a `TransformAxis` function is a `LinearFunction` of slope exactly ±1 (what makes
/// OpenSim call its coordinate rotational or translational).
fn unit_slope(ta: Node) -> bool {
    match elements(ta).find(|e| !matches!(e.tag(), "coordinates" | "axis")) {
        None => true,
        Some(f) => {
            let f = if f.has_tag("function") { elements(f).next() } else { Some(f) };
            f.filter(|f| f.has_tag("LinearFunction"))
                .and_then(|f| text(f, "coefficients"))
                .and_then(|c| c.split_whitespace().next().and_then(|s| s.parse::<f64>().ok()))
                .is_some_and(|s| s.abs() == 1.0)
        }
    }
}

/// OpenSim's motion type of each coordinate of a `CustomJoint`: scanning rotation1..3 then
/// translation1..3, a unit-slope linear axis sets the type (the last one wins), any other
/// function makes it coupled unless already set.
fn custom_motion_types(j: Node, out: &mut HashMap<String, MotionType>) {
    let Some(st) = child(j, "SpatialTransform") else { return };
    let axes: Vec<Node> = elements(st).filter(|e| e.has_tag("TransformAxis")).collect();
    for prefix in ["rotation", "translation"] {
        for k in 1..=3 {
            let Some(ta) = axes.iter().find(|a| name(**a) == format!("{prefix}{k}")) else { continue };
            for c in text(*ta, "coordinates").unwrap_or("").split_whitespace() {
                if unit_slope(*ta) {
                    let t = if prefix == "rotation" { MotionType::Rotational } else { MotionType::Translational };
                    out.insert(c.to_string(), t);
                } else {
                    out.entry(c.to_string()).or_insert(MotionType::Coupled);
                }
            }
        }
    }
}

impl Reader<'_> {
    /// A coordinate's range: `None` when absent, empty or unbounded; an error when it does
    /// not hold two numbers (OpenSim would silently use [−10, 10]).
    fn range(&self, c: Node) -> Result<Option<[f64; 2]>> {
        if text(c, "range").is_none() {
            return Ok(None);
        }
        let v = self.parse_numbers(c, "range", Some(2), true)?;
        if v.iter().all(|x| x.is_finite()) {
            Ok(Some([v[0], v[1]]))
        } else {
            Ok(None)
        }
    }

    /// The coordinates of every joint (model order), with OpenSim's motion types.
    pub(super) fn coordinates(&mut self, descs: &[JointDesc]) -> Result<Coordinates> {
        let mut out = Coordinates { specs: Vec::new(), map: HashMap::new(), motion: HashMap::new() };
        for d in descs {
            if d.class == "CustomJoint" {
                custom_motion_types(d.node, &mut out.motion);
            }
            for (k, c) in d.coordinates.iter().enumerate() {
                let cname = name(*c).to_string();
                if let Some(rotational) = builtin_rotational(&d.class, k) {
                    let t = if rotational { MotionType::Rotational } else { MotionType::Translational };
                    out.motion.insert(cname.clone(), t);
                }
                let range = self.range(*c)?;
                let default = self.number(*c, "default_value", Some(0.0))?;
                // A dropped joint is welded, its coordinates held at their defaults (without
                // --skip-unsupported the joint is an error, raised with the joint).
                let frozen = if !supported(&d.class) || self.flag(*c, "locked", false) {
                    Some(default)
                } else {
                    self.prescribed(*c)?
                };
                if let Some(v) = frozen {
                    out.map.insert(cname.clone(), Coord::Locked(v));
                    self.summary.locked.push(cname);
                    continue;
                }
                out.map.insert(cname.clone(), Coord::Free);
                out.specs.push(CoordinateSpec { name: cname, range, default: Some(default), coupled: None });
            }
        }
        Ok(out)
    }

    /// A prescribed coordinate's frozen value: a constant function is a lock at that value;
    /// a function of time is unsupported (held at its value at t = 0 when skipped). Without a
    /// function OpenSim ignores the flag.
    fn prescribed(&mut self, c: Node) -> Result<Option<f64>> {
        if !self.flag(c, "prescribed", false) {
            return Ok(None);
        }
        let Some(f) = child(c, "prescribed_function").and_then(|p| elements(p).next()) else {
            return Ok(None);
        };
        let g = CoordinateFunction::from_spec(&self.function(f)?).map_err(|w| self.err(f, w))?;
        if let Some(v) = g.constant_value() {
            self.notes.push(format!("{}: prescribed by the constant {v}, frozen there.", name(c)));
            return Ok(Some(v));
        }
        self.unsupported(c, "a coordinate prescribed by a function of time (sinew has no time-driven coordinates)")?;
        self.notes.push(format!("{}: prescribed motion dropped; held at its value at t = 0.", name(c)));
        Ok(Some(g.value(0.0)))
    }

    /// `CoordinateCouplerConstraint`s: the dependent coordinate follows the independent one.
    pub(super) fn constraints(&mut self, model: Node, coords: &mut Coordinates) -> Result<()> {
        for c in objects(child(model, "ConstraintSet")) {
            // OpenSim 4 `isEnforced`, OpenSim 3 `isDisabled`.
            let enforced = self.flag(c, "isEnforced", true) && !self.flag(c, "isDisabled", false);
            if !enforced {
                self.skip(c);
                continue;
            }
            if !c.has_tag("CoordinateCouplerConstraint") {
                self.unsupported(c, &format!("constraint `{}`", c.tag()))?;
                continue;
            }
            self.coupler(c, coords)?;
        }
        Ok(())
    }

    fn coupler(&mut self, c: Node, coords: &mut Coordinates) -> Result<()> {
        let indep: Vec<&str> = text(c, "independent_coordinate_names").unwrap_or("").split_whitespace().collect();
        let dep = text(c, "dependent_coordinate_name").unwrap_or("").to_string();
        if indep.len() != 1 {
            return self.unsupported(
                c,
                &format!("a coupler of {} independent coordinates (functions of several coordinates)", indep.len()),
            );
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
            if !coords.map.contains_key(n) {
                return Err(self.err(c, format!("unknown coordinate `{n}`")));
            }
        }
        match coords.map[&ind].clone() {
            Coord::Free => {
                if matches!(coords.map[&dep], Coord::Locked(_)) {
                    return Err(self.err(c, format!("the dependent coordinate `{dep}` is locked")));
                }
                coords.map.insert(dep.clone(), Coord::Coupled);
                if let Some(s) = coords.specs.iter_mut().find(|s| s.name == dep) {
                    s.coupled = Some(CoupledSpec { independent: ind, function: f });
                }
                self.summary.coupled.push(dep);
            }
            Coord::Locked(v) => {
                let val = CoordinateFunction::from_spec(&f).map_err(|w| self.err(c, w))?.value(v);
                coords.map.insert(dep.clone(), Coord::Locked(val));
                coords.specs.retain(|s| s.name != dep);
                self.summary.locked.push(dep);
            }
            Coord::Coupled => {
                return Err(self.err(c, format!("`{ind}` is itself coupled: chains of couplers are not supported")))
            }
        }
        Ok(())
    }
}
