//! What a coordinate measures: its motion type, classified as OpenSim's
//! `Coordinate::getMotionType` does, and the units it is read, written and shown in.
//!
//! ## OpenSim's rule (opensim-core `CustomJoint::constructCoordinates`, measured on OpenSim 4.6)
//! A coordinate's type comes from the axes it drives *in its own joint*, scanned in OpenSim's
//! order (rotation1..3, then translation1..3):
//! * an axis driven through a `LinearFunction` of slope exactly ±1 (whatever the intercept)
//!   makes it Rotational (a rotation axis) or Translational (a translation axis), overwriting
//!   what earlier axes said, so the last such axis wins;
//! * any other function (another slope, a spline, a constant, a `MultiplierFunction`, a
//!   polynomial) makes it Coupled, only if no earlier axis classified it.
//!
//! Since the translations come after the rotations, the scan reduces to: Translational if the
//! coordinate drives a translation with slope ±1, otherwise Rotational if it drives a rotation
//! with slope ±1, otherwise Coupled. Every OpenSim knee (a rotation with slope 1, translations
//! through splines) is therefore Rotational; a rotation *and* a translation both with slope 1
//! give Translational. A `PinJoint`'s coordinate is Rotational and a `SliderJoint`'s
//! Translational, as the elementary sinew joints they import to. Axes a coordinate drives only
//! through a `CoordinateCouplerConstraint` (a dependent coordinate's joint) do not count: they
//! belong to another coordinate's joint.
//!
//! ## Units
//! In the model every coordinate is in SI: rad for a rotation, m for a translation, and the
//! coordinate's own value for a coupled one. Files and settings that say "degrees" (`.mot`
//! with `inDegrees=yes`, the `_deg` keys of problem files and summaries) hold what OpenSim's
//! `inDegrees` files hold ([`MotionType::from_display`]): degrees for rotational
//! coordinates, metres for translational ones and, as OpenSim never converts them, the
//! model's value for coupled ones.

use super::function::CoordinateFunction;
use super::rigid::JointKind;
use serde::{Deserialize, Serialize};

/// What a coordinate measures (OpenSim's `Coordinate::MotionType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MotionType {
    /// An angle (rad in the model, degrees where files say so).
    #[default]
    Rotational,
    /// A displacement (m, in every file).
    Translational,
    /// Neither a pure rotation nor a pure translation (a coordinate that moves its axes
    /// through splines or scaled functions): its own value, never converted.
    Coupled,
}

impl MotionType {
    /// OpenSim's classification of a coordinate from the axes it drives in its own joint:
    /// each axis's kind and its function of the coordinate (see the module docs). A coordinate
    /// that drives no axis of its own is Coupled.
    pub fn classify<'a>(axes: impl IntoIterator<Item = (JointKind, &'a CoordinateFunction)>) -> MotionType {
        let (mut rotation, mut translation) = (false, false);
        for (kind, f) in axes {
            if f.is_unit_slope_linear() {
                match kind {
                    JointKind::Revolute => rotation = true,
                    JointKind::Prismatic => translation = true,
                    JointKind::Fixed => {}
                }
            }
        }
        if translation {
            MotionType::Translational
        } else if rotation {
            MotionType::Rotational
        } else {
            MotionType::Coupled
        }
    }

    /// OpenSim's name (`Rotational`, `Translational`, `Coupled`).
    pub fn name(self) -> &'static str {
        match self {
            MotionType::Rotational => "Rotational",
            MotionType::Translational => "Translational",
            MotionType::Coupled => "Coupled",
        }
    }

    /// Model units per display unit: `π/180` for a rotational coordinate (display in
    /// degrees), 1 otherwise (metres, or a coupled coordinate's own value).
    pub(crate) fn per_display_unit(self) -> f64 {
        match self {
            MotionType::Rotational => 1f64.to_radians(),
            MotionType::Translational | MotionType::Coupled => 1.0,
        }
    }

    /// A value in display units (deg, m, or a coupled coordinate's own value) in the
    /// model's units (rad, m, the same).
    pub fn from_display(self, x: f64) -> f64 {
        match self {
            MotionType::Rotational => x.to_radians(),
            MotionType::Translational | MotionType::Coupled => x,
        }
    }

    /// A value in the model's units in display units (the inverse of
    /// [`MotionType::from_display`]).
    pub(crate) fn to_display(self, x: f64) -> f64 {
        match self {
            MotionType::Rotational => x.to_degrees(),
            MotionType::Translational | MotionType::Coupled => x,
        }
    }

    /// The display unit: `deg`, `m`, or empty for a coupled coordinate's own value.
    pub(crate) fn display_unit(self) -> &'static str {
        match self {
            MotionType::Rotational => "deg",
            MotionType::Translational => "m",
            MotionType::Coupled => "",
        }
    }

    /// The model's unit as a column-name suffix: `rad`, `m`, or `value` for a coupled
    /// coordinate's own value.
    pub(crate) fn unit_suffix(self) -> &'static str {
        match self {
            MotionType::Rotational => "rad",
            MotionType::Translational => "m",
            MotionType::Coupled => "value",
        }
    }
}

/// `values` (display units, one per coordinate of type `types[k]`, see
/// [`MotionType::to_display`]) as text: `[a, b] deg` when every coordinate is rotational (the
/// form of an all-rotational model), otherwise each value with its unit,
/// `[1.147 deg, 0.058 m]`. Values are rounded to `decimals`.
pub(crate) fn display_values(values: &[f64], types: &[MotionType], decimals: i32) -> String {
    let scale = 10f64.powi(decimals);
    let shown: Vec<f64> = values.iter().map(|v| (v * scale).round() / scale).collect();
    if types.iter().all(|t| *t == MotionType::Rotational) {
        return format!("{shown:?} deg");
    }
    let items: Vec<String> = shown
        .iter()
        .zip(types)
        .map(
            |(v, t)| if t.display_unit().is_empty() { format!("{v:?}") } else { format!("{v:?} {}", t.display_unit()) },
        )
        .collect();
    format!("[{}]", items.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use CoordinateFunction as F;
    use JointKind::{Prismatic as T, Revolute as R};
    use MotionType::*;

    #[test]
    fn classification_follows_opensims_rule() {
        let lin = |slope: f64, intercept: f64| F::Linear { slope, intercept };
        let spline = F::Polynomial(vec![0.1, 0.0, 0.0]);
        // OpenSim 4.6 on synthetic one-coordinate CustomJoints (oracle motiontypes.json).
        let cases: Vec<(Vec<(JointKind, F)>, MotionType)> = vec![
            (vec![(R, F::Identity)], Rotational),
            (vec![(R, lin(2.0, 0.0))], Coupled),
            (vec![(R, lin(1.0, 0.3))], Rotational),
            (vec![(R, lin(-1.0, 0.0))], Rotational),
            (vec![(R, spline.clone())], Coupled),
            (vec![(R, F::Constant(0.2))], Coupled),
            (vec![(T, F::Identity)], Translational),
            (vec![(T, lin(2.0, 0.0))], Coupled),
            (vec![(T, spline.clone())], Coupled),
            (vec![(R, spline.clone()), (T, F::Identity)], Translational),
            (vec![(R, F::Identity), (T, spline.clone())], Rotational),
            (vec![(R, lin(2.0, 0.0)), (T, F::Identity)], Translational),
            (vec![(R, F::Identity), (T, F::Identity)], Translational),
            // The order of the sinew joints (translations first) does not matter.
            (vec![(T, spline.clone()), (T, spline.clone()), (R, F::Identity)], Rotational),
            (vec![(R, F::Scaled { scale: 1.0, inner: Box::new(F::Identity) })], Coupled),
            (vec![], Coupled),
        ];
        for (axes, expect) in cases {
            let got = MotionType::classify(axes.iter().map(|(k, f)| (*k, f)));
            assert_eq!(got, expect, "{axes:?}");
        }
    }

    #[test]
    fn display_units_round_trip() {
        for t in [Rotational, Translational, Coupled] {
            for x in [-1.3, 0.0, 0.95] {
                assert!((t.from_display(t.to_display(x)) - x).abs() < 1e-15);
                assert!((t.from_display(x) - x * t.per_display_unit()).abs() < 1e-15);
            }
        }
        assert_eq!(display_values(&[5.72958, 11.4592], &[Rotational, Rotational], 3), "[5.73, 11.459] deg");
        assert_eq!(
            display_values(&[5.72958, 0.95, 0.5], &[Rotational, Translational, Coupled], 3),
            "[5.73 deg, 0.95 m, 0.5]"
        );
    }
}
