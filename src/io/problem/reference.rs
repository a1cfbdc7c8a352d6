//! The reference section of a problem file ([`ReferenceSpec`]) into a [`Reference`]: a step
//! or minimum-jerk move in display units (the `_deg` keys: degrees for rotational coordinates,
//! metres for translational ones, [`MotionType::from_display`]), a CSV table, or an OpenSim
//! motion read by [`crate::io::motion`].

use super::checks::Ctx;
use super::schema::{ProblemFile, ReferenceSpec};
use crate::control::{Reference, SplineJoint};
use crate::error::{Result, SinewError};
use crate::io::motion::read_motion_in;
use crate::io::table::{read_table, Table};
use crate::math::filter::DEFAULT_ORDER;
use crate::math::{CubicSpline, Lowpass};
use crate::model::{Model, MotionType};
use std::path::{Path, PathBuf};

/// The reference of a problem file and the files it read: the problem file itself first, then
/// a reference table or motion.
pub(super) fn validate(cx: &Ctx, spec: &ReferenceSpec, model: &Model) -> Result<(Reference, Vec<PathBuf>)> {
    let reference = reference_of(spec, model, cx.path)?;
    let mut inputs = vec![cx.path.to_path_buf()];
    if let ReferenceSpec::Table { file: table } | ReferenceSpec::Motion { file: table, .. } = spec {
        inputs.push(cx.path.parent().unwrap_or(Path::new(".")).join(table));
    }
    Ok((reference, inputs))
}

/// `file` with the motion at `motion` (a path as given on the command line, relative to the
/// working directory) as its reference, low-passed at `lowpass_hz` if given: validated, the
/// run lasts the motion and starts at its first frame (unless the problem file fixes the
/// initial state).
pub fn with_motion(file: &ProblemFile, motion: &Path, lowpass_hz: Option<f64>) -> ProblemFile {
    let path = std::path::absolute(motion).unwrap_or_else(|_| motion.to_path_buf());
    let mut f = file.clone();
    f.reference = ReferenceSpec::Motion { file: path, lowpass_hz, lowpass_order: None, t_start: None, t_end: None };
    f
}

/// `file` with its motion reference's window set where `t_start` / `t_end` are given (OpenSim's
/// initial and final time, s); `None` when the reference is not a motion.
pub fn with_window(file: &ProblemFile, t_start: Option<f64>, t_end: Option<f64>) -> Option<ProblemFile> {
    let mut f = file.clone();
    let ReferenceSpec::Motion { t_start: a, t_end: b, .. } = &mut f.reference else { return None };
    *a = t_start.or(*a);
    *b = t_end.or(*b);
    Some(f)
}

/// The reference of the file form `spec` for `model`; the problem file `problem_path`
/// resolves a table's or motion's relative path and names the file in errors.
fn reference_of(spec: &ReferenceSpec, model: &Model, problem_path: &Path) -> Result<Reference> {
    let n = model.dof();
    let bad = |field: &str, reason: String| SinewError::Invalid {
        path: problem_path.to_path_buf(),
        field: format!("reference.{field}"),
        reason,
    };
    let check = |field: &str, v: &[f64]| -> Result<Vec<f64>> {
        if v.len() != n {
            return Err(bad(field, format!("has {} values, the model has {n} joints", v.len())));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad(&format!("{field}[{i}]"), "must be a finite number".into()));
        }
        // Display units: degrees for rotational coordinates, metres for translational ones.
        Ok(v.iter().zip(model.tree.motion_types()).map(|(x, t)| t.from_display(*x)).collect())
    };
    match spec {
        ReferenceSpec::Step { target_deg } => Ok(Reference::Step(check("target_deg", target_deg)?)),
        ReferenceSpec::MinimumJerk { from_deg, to_deg, start_s, duration_s } => {
            if !(duration_s.is_finite() && *duration_s > 0.0) {
                return Err(bad("duration_s", format!("must be positive and finite, got {duration_s}")));
            }
            if !start_s.is_finite() {
                return Err(bad("start_s", "must be finite".into()));
            }
            Ok(Reference::MinimumJerk {
                from: check("from_deg", from_deg)?,
                to: check("to_deg", to_deg)?,
                start: *start_s,
                duration: *duration_s,
            })
        }
        ReferenceSpec::Table { file } => {
            let path = problem_path.parent().unwrap_or(Path::new(".")).join(file);
            table_reference(&read_table(&path)?, model.tree.motion_types())
        }
        ReferenceSpec::Motion { file, lowpass_hz, lowpass_order, t_start, t_end } => {
            let path = problem_path.parent().unwrap_or(Path::new(".")).join(file);
            let lowpass = match (lowpass_hz, lowpass_order) {
                (None, None) => None,
                (None, Some(_)) => {
                    return Err(bad("lowpass_order", "needs `lowpass_hz` (the cut-off) as well".into()));
                }
                (Some(hz), order) => {
                    let f = Lowpass { cutoff_hz: *hz, order: order.unwrap_or(DEFAULT_ORDER) };
                    f.validate().map_err(|e| e.within("reference").in_file(problem_path))?;
                    Some(f)
                }
            };
            Ok(Reference::Motion(Box::new(read_motion_in(&path, model, lowpass, (*t_start, *t_end))?)))
        }
    }
}

/// The samples of a table reference: the time, then one column per joint in model order
/// (by position), of types `types`; a `_deg` suffix marks a column in display units (degrees
/// for a rotational coordinate, metres for a translational one), otherwise the model's (rad,
/// m).
fn table_reference(table: &Table, types: &[MotionType]) -> Result<Reference> {
    let n = types.len();
    if table.labels.len() != n {
        return Err(table.error(
            "header",
            format!("needs 1 time column and {n} joint columns, found {} columns", table.labels.len() + 1),
        ));
    }
    let splines = table
        .labels
        .iter()
        .zip(&table.columns)
        .zip(types)
        .map(|((label, col), t)| {
            let scale = if label.ends_with("_deg") { t.per_display_unit() } else { 1.0 };
            SplineJoint::new(CubicSpline::new(table.time.clone(), col.iter().map(|v| v * scale).collect()))
        })
        .collect();
    Ok(Reference::Table(splines))
}
