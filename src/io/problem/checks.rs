//! The checks every section of a problem file shares: the error context (the file), finite
//! and positive numbers, names that become column and folder names, unit axes, rotations.

use crate::error::{Result, SinewError};
use crate::model::ParallelElement;
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// The largest coordinate of a point, offset or axis, and the largest angle or gravity
/// component, accepted from a problem file (m, rad, m/s²): a million metres is far beyond any
/// body, and with masses up to [`MAX_MASS_KG`] every entry of `M(q)` (≈ m·l²) stays finite.
pub(super) const MAX_COORDINATE: f64 = 1e6;
/// The largest body mass accepted (kg).
pub(super) const MAX_MASS_KG: f64 = 1e9;
/// The largest entry of an inertia tensor accepted (kg·m²): a body of [`MAX_MASS_KG`] at
/// [`MAX_COORDINATE`] from its joint.
pub(super) const MAX_INERTIA_KG_M2: f64 = 1e21;

/// Why `x` is not a usable positive setting.
pub(super) fn positive_reason(x: f64) -> String {
    if x.is_finite() && x > 0.0 {
        format!(
            "must be between {:e} and {:e} (its reciprocal and square must stay finite), got {x:e}",
            crate::math::MIN_POSITIVE_SETTING,
            crate::math::MAX_SETTING
        )
    } else {
        format!("must be positive and finite, got {x}")
    }
}

pub(super) struct Ctx<'a> {
    pub path: &'a Path,
}

impl Ctx<'_> {
    pub fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> SinewError {
        SinewError::Invalid { path: self.path.to_path_buf(), field: field.into(), reason: reason.into() }
    }
    pub fn finite(&self, field: &str, x: f64) -> Result<f64> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(field, format!("must be a finite number, got {x}")))
        }
    }
    /// A positive setting whose reciprocal and square stay finite
    /// ([`crate::math::usable_positive`]).
    pub fn positive(&self, field: &str, x: f64) -> Result<f64> {
        if crate::math::usable_positive(x) {
            Ok(x)
        } else {
            Err(self.err(field, positive_reason(x)))
        }
    }
    /// A point, offset, axis or angle triple: finite and at most [`MAX_COORDINATE`] in size.
    pub(crate) fn vec3(&self, field: &str, v: [f64; 3]) -> Result<Vector3<f64>> {
        for (i, x) in v.iter().enumerate() {
            self.bounded(&format!("{field}[{i}]"), *x, MAX_COORDINATE, "")?;
        }
        Ok(Vector3::from(v))
    }
    /// A finite value of size at most `max` (`unit` for the message).
    pub fn bounded(&self, field: &str, x: f64, max: f64, unit: &str) -> Result<f64> {
        self.finite(field, x)?;
        if x.abs() > max {
            return Err(self.err(
                field,
                format!(
                    "{} is too large (at most {max:e}{unit} in size: larger values make the mass matrix or the forces overflow)",
                    crate::io::numfmt::readable(x)
                ),
            ));
        }
        Ok(x)
    }
}

/// Characters a name may not contain: they separate or quote fields in the CSV and `.sto`
/// outputs (or are control characters).
pub(super) fn bad_name_char(c: char) -> bool {
    matches!(c, ',' | ';' | '"' | '\'' | '\t') || c.is_control()
}

/// Joint, body and muscle names become CSV/`.sto` column names: non-empty, no separators,
/// quotes or control characters, no surrounding spaces.
pub(super) fn check_name(cx: &Ctx, field: &str, name: &str) -> Result<()> {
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
pub(super) fn check_path_component(cx: &Ctx, field: &str, name: &str) -> Result<()> {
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

pub(super) fn check_parallel(cx: &Ctx, field: &str, pe: &ParallelElement) -> Result<()> {
    cx.positive(&format!("{field}.onset"), pe.onset)?;
    cx.positive(&format!("{field}.width"), pe.width)?;
    Ok(())
}

/// A non-zero finite axis (of any size: a direction), normalised without overflow (scaled by
/// its largest entry first).
pub(super) fn unit_axis(cx: &Ctx, field: &str, a: [f64; 3]) -> Result<Vector3<f64>> {
    for (i, x) in a.iter().enumerate() {
        cx.finite(&format!("{field}[{i}]"), *x)?;
    }
    let v = Vector3::from(a);
    let scale = v.amax();
    if scale == 0.0 {
        return Err(cx.err(field, "must be a non-zero vector"));
    }
    Ok((v / scale).normalize())
}

/// Rotation matrix of body-fixed X-Y-Z rotations (rad): `R = Rx(a) Ry(b) Rz(c)`, as OpenSim's
/// frame `orientation`.
pub(crate) fn body_fixed_xyz(o: Vector3<f64>) -> Matrix3<f64> {
    let r = |axis: Vector3<f64>, t: f64| {
        *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), t).matrix()
    };
    r(Vector3::x(), o.x) * r(Vector3::y(), o.y) * r(Vector3::z(), o.z)
}

pub(super) fn names<'a>(it: impl Iterator<Item = &'a String>) -> String {
    it.map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
}
