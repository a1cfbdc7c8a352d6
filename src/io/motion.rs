//! Measured motions in: an OpenSim `.mot` / `.sto` file (or a CSV table with a header) read
//! into the model's coordinates (opensim.md §3):
//! 1. [`read_table`]: header, labels, rows (times strictly increasing).
//! 2. [`motion_from_table`]: columns matched **by name** to the model's coordinates, plain
//!    (`r_elbow_flex`) or as OpenSim 4 state paths (`/jointset/r_elbow/r_elbow_flex/value`);
//!    rotations in degrees when `inDegrees=yes` (radians when it says `no` or is missing),
//!    translations (prismatic coordinates) in metres whatever `inDegrees` says. Extra
//!    columns are ignored and listed; a missing coordinate is an error naming it.
//! 3. The times must be uniformly spaced (the filter and the spline assume it); the core
//!    [`Motion`] then applies the optional zero-phase Butterworth low-pass
//!    ([`crate::math::Lowpass`], e.g. 6 Hz as OpenSim's tools use) and the quintic spline.

use super::table::{read_table, Table};
use crate::control::Motion;
use crate::error::Result;
use crate::math::Lowpass;
use crate::model::{JointKind, Model};
use std::path::Path;

/// Largest deviation of a sample time from the uniform grid, as a fraction of the step, for
/// the table to count as uniformly sampled (`.mot` files print times with 8 decimals).
pub const UNIFORM_TIME_TOL: f64 = 1e-3;

/// One coordinate of the model as a motion column: its name and whether it is a
/// translation (metres, never converted from degrees).
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateColumn {
    /// Coordinate name.
    pub name: String,
    /// Driven by a prismatic joint (m) rather than a revolute one (rad).
    pub translational: bool,
}

/// The model's coordinates (the order of `q`) as motion columns.
pub fn coordinate_columns(model: &Model) -> Vec<CoordinateColumn> {
    let names = model.tree.coordinate_names();
    names
        .into_iter()
        .enumerate()
        .map(|(c, name)| {
            let translational = model
                .tree
                .joints
                .iter()
                .find(|j| j.coordinate == Some(c))
                .is_some_and(|j| j.kind == JointKind::Prismatic);
            CoordinateColumn { name, translational }
        })
        .collect()
}

/// Read the motion at `path` into `model`'s coordinates (see the module docs).
pub fn read_motion(path: &Path, model: &Model, lowpass: Option<Lowpass>) -> Result<Motion> {
    let table = read_table(path)?;
    motion_from_table(&table, &coordinate_columns(model), lowpass)
}

/// Match `table`'s columns to `coords` (by name), convert to rad / m, filter, interpolate.
pub fn motion_from_table(table: &Table, coords: &[CoordinateColumn], lowpass: Option<Lowpass>) -> Result<Motion> {
    let in_degrees = table.in_degrees().unwrap_or(false);
    let mut used = vec![false; table.labels.len()];
    let mut missing = Vec::new();
    let mut q = Vec::with_capacity(coords.len());
    for c in coords {
        let path_suffix = format!("/{}/value", c.name);
        let deg_name = format!("{}_deg", c.name);
        let found = table.labels.iter().enumerate().find_map(|(k, l)| {
            if *l == c.name || (l.starts_with('/') && l.ends_with(&path_suffix)) {
                Some((k, in_degrees))
            } else if table.header.is_empty() && *l == deg_name {
                // A CSV column `<coordinate>_deg` is in degrees.
                Some((k, true))
            } else {
                None
            }
        });
        match found {
            None => missing.push(c.name.clone()),
            Some((k, deg)) => {
                if used[k] {
                    return Err(table.error(
                        format!("column {}", table.labels[k]),
                        format!("matches more than one coordinate (at least `{}`)", c.name),
                    ));
                }
                used[k] = true;
                let scale = if deg && !c.translational { 1f64.to_radians() } else { 1.0 };
                q.push(table.columns[k].iter().map(|v| v * scale).collect::<Vec<f64>>());
            }
        }
    }
    if !missing.is_empty() {
        return Err(table.error(
            "columns",
            format!(
                "no column for coordinate(s) {} (the file has: {}; a coordinate's column is its name or \
                 `/jointset/<joint>/<coordinate>/value`)",
                crate::error::listed(&missing),
                crate::error::listed(&table.labels)
            ),
        ));
    }
    let ignored: Vec<String> = table.labels.iter().zip(&used).filter(|(_, u)| !**u).map(|(l, _)| l.clone()).collect();
    let n = table.time.len();
    let t0 = table.time[0];
    let h = table.duration() / (n - 1) as f64;
    for (k, t) in table.time.iter().enumerate() {
        let dev = (t - (t0 + k as f64 * h)).abs();
        if dev > UNIFORM_TIME_TOL * h {
            return Err(table.error(
                format!("row {} column time", k + 1),
                format!(
                    "a motion needs uniformly spaced times (the filter and the spline assume it): {t} s is {dev:.3e} s off \
                     the grid t₀ + k·{h:.6} s (resample the motion first)"
                ),
            ));
        }
    }
    if let Some(f) = &lowpass {
        f.validate_for(h).map_err(|e| e.in_file(&table.path))?;
    }
    Ok(Motion::from_samples(
        table.path.clone(),
        coords.iter().map(|c| c.name.clone()).collect(),
        table.time.clone(),
        q,
        ignored,
        lowpass,
        in_degrees,
    ))
}

/// Largest rotation (rad) a motion read in radians may reach before [`degrees_note`] suspects
/// degrees: a full turn, which no anatomical coordinate makes.
pub const FULL_TURN_RAD: f64 = std::f64::consts::TAU;

/// A note when `motion` was read in radians (no `inDegrees=yes`, no `_deg` column) but a
/// rotational coordinate goes beyond a full turn ([`FULL_TURN_RAD`]): its values are almost
/// certainly degrees (an elbow at "90 rad"). `coords` says which coordinates are rotations.
pub fn degrees_note(motion: &Motion, coords: &[CoordinateColumn]) -> Option<String> {
    if motion.in_degrees {
        return None;
    }
    let suspicious: Vec<(String, f64)> = coords
        .iter()
        .zip(&motion.q)
        .filter(|(c, _)| !c.translational)
        .filter_map(|(c, q)| {
            let peak = q.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            (peak > FULL_TURN_RAD).then(|| (c.name.clone(), peak))
        })
        .collect();
    let (name, peak) = suspicious.first()?;
    let names: Vec<&String> = suspicious.iter().map(|(n, _)| n).collect();
    Some(format!(
        "warning: {}: rotations are read in radians (the header has no inDegrees=yes), but {} reach more than a full turn ({name} up to {peak:.4} rad): if the file is in degrees, add `inDegrees=yes` to its header (or name CSV columns `<coordinate>_deg`)",
        motion.path.display(),
        crate::error::listed(&names)
    ))
}
