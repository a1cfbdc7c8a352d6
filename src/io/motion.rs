//! Measured motions in: an OpenSim `.mot` / `.sto` file (or a CSV table with a header) read
//! into the model's coordinates (opensim.md §3):
//! 1. [`read_table`]: header, labels, rows (times strictly increasing).
//! 2. [`motion_from_table`]: columns matched **by name** to the model's coordinates, plain
//!    (`r_elbow_flex`) or as OpenSim 4 state paths (`/jointset/r_elbow/r_elbow_flex/value`);
//!    converted as OpenSim's `SimbodyEngine::scaleRotationalDofColumns` does, by each
//!    coordinate's motion type ([`MotionType`], OpenSim's `Coordinate::getMotionType`): a
//!    rotational coordinate is in degrees when `inDegrees=yes` (radians when it says `no` or
//!    is missing); translational coordinates (metres) and coupled ones (their own value)
//!    are never converted, whatever `inDegrees` says. Extra columns are ignored and listed;
//!    a missing coordinate is an error naming it.
//! 3. The times must be (nearly) uniformly spaced; the core [`Motion`] then applies the
//!    optional zero-phase Butterworth low-pass as OpenSim's tools do ([`crate::math::Lowpass`],
//!    e.g. 6 Hz; uneven printed times are resampled first) and the quintic spline, and takes
//!    the frames inside the window (OpenSim's initial and final time, default the file's).

use super::table::{read_table, Table};
use crate::control::motion::MotionSamples;
use crate::control::Motion;
use crate::error::Result;
use crate::math::Lowpass;
use crate::model::{Model, MotionType};
use std::path::Path;

/// Largest deviation of a sample time from the uniform grid, as a fraction of the step, for
/// the table to count as a sampled motion. Printed times jitter (a 600 Hz file printed to 4
/// decimals is up to 3 % off its grid): the spline takes the times as they are and the filter
/// resamples them as OpenSim does; a larger gap is a missing stretch of the motion.
pub const UNIFORM_TIME_TOL: f64 = 0.1;

/// A low-passed motion's times may be uneven (the filter resamples them, as OpenSim's
/// `Storage::lowpassIIR`), but a step more than this many times the median step is a gap.
pub const MAX_STEP_RATIO: f64 = 1.5;

/// One coordinate of the model as a motion column: its name and its motion type (which
/// decides whether a file in degrees is converted).
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateColumn {
    /// Coordinate name.
    pub name: String,
    /// What the coordinate measures: only rotational columns are ever in degrees.
    pub motion: MotionType,
}

/// The model's coordinates (the order of `q`) as motion columns.
pub fn coordinate_columns(model: &Model) -> Vec<CoordinateColumn> {
    model
        .tree
        .coordinate_names()
        .into_iter()
        .zip(model.tree.motion_types())
        .map(|(name, motion)| CoordinateColumn { name, motion: *motion })
        .collect()
}

/// Read the motion at `path` into `model`'s coordinates (see the module docs).
pub fn read_motion(path: &Path, model: &Model, lowpass: Option<Lowpass>) -> Result<Motion> {
    read_motion_in(path, model, lowpass, (None, None))
}

/// [`read_motion`] with the frames inside the window `(t_start, t_end)` (s, the motion's own
/// times; each defaults to the file's first or last sample).
pub(crate) fn read_motion_in(path: &Path, model: &Model, lowpass: Option<Lowpass>, window: Window) -> Result<Motion> {
    let table = read_table(path)?;
    motion_in_window(&table, &coordinate_columns(model), lowpass, window)
}

/// Match `table`'s columns to `coords` (by name), convert to the model's units (rotational
/// columns from degrees when the file says so), filter, interpolate.
pub fn motion_from_table(table: &Table, coords: &[CoordinateColumn], lowpass: Option<Lowpass>) -> Result<Motion> {
    motion_in_window(table, coords, lowpass, (None, None))
}

/// OpenSim's initial and final time (s), each defaulting to the file's first or last sample.
pub(crate) type Window = (Option<f64>, Option<f64>);

/// [`motion_from_table`] with the frames inside the window (it must lie inside the file's
/// times and start before it ends).
pub fn motion_in_window(
    table: &Table,
    coords: &[CoordinateColumn],
    lowpass: Option<Lowpass>,
    window: Window,
) -> Result<Motion> {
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
                let scale = if deg { c.motion.per_display_unit() } else { 1.0 };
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
    if lowpass.is_some() {
        // The filter resamples uneven times as OpenSim's does (at the smallest step: the
        // variable steps of an RRA or CMC result); only a gap, a step well beyond the typical
        // one, is an error.
        let mut steps: Vec<f64> = table.time.windows(2).map(|w| w[1] - w[0]).collect();
        let (k, largest) =
            steps.iter().copied().enumerate().fold((0, 0.0), |a, (k, d)| if d > a.1 { (k, d) } else { a });
        steps.sort_by(f64::total_cmp);
        let typical = steps[steps.len() / 2];
        if largest > MAX_STEP_RATIO * typical {
            return Err(table.error(
                format!("row {} column time", k + 2),
                format!(
                    "a gap in the motion: {largest:.6} s since the row before, {:.1} times its typical step {typical:.6} s",
                    largest / typical
                ),
            ));
        }
    } else {
        for (k, t) in table.time.iter().enumerate() {
            let dev = (t - (t0 + k as f64 * h)).abs();
            if dev > UNIFORM_TIME_TOL * h {
                return Err(table.error(
                    format!("row {} column time", k + 1),
                    format!(
                        "a motion needs uniformly spaced times (up to printing jitter): {t} s is {dev:.3e} s off the grid \
                         t₀ + k·{h:.6} s (a gap in the motion? resample it first, or low-pass it (`lowpass_hz`, \
                         `--lowpass-hz`), which resamples uneven times as OpenSim's tools do)"
                    ),
                ));
            }
        }
    }
    if let Some(f) = &lowpass {
        f.validate_for(h).map_err(|e| e.in_file(&table.path))?;
    }
    let window = match window {
        (None, None) => None,
        (a, b) => Some(check_window(table, (a.unwrap_or(table.time[0]), b.unwrap_or(table.time[n - 1])))?),
    };
    let samples = MotionSamples {
        path: table.path.clone(),
        coordinates: coords.iter().map(|c| c.name.clone()).collect(),
        time: table.time.clone(),
        q,
        ignored,
        in_degrees,
    };
    Ok(Motion::new(samples, lowpass, window))
}

/// The window `(t_start, t_end)` must start before it ends and lie inside the file's times
/// (to a millionth of a step, the precision of printed times).
fn check_window(table: &Table, (t0, t1): (f64, f64)) -> Result<(f64, f64)> {
    let (first, last) = (table.time[0], table.time[table.time.len() - 1]);
    let slack = 1e-6 * table.duration() / (table.time.len().max(2) - 1) as f64;
    if !(t0.is_finite() && t1.is_finite() && t0 < t1) {
        return Err(table.error("t_start", format!("the window {t0} … {t1} s must start before it ends")));
    }
    if t0 < first - slack || t1 > last + slack {
        return Err(table.error(
            if t0 < first - slack { "t_start" } else { "t_end" },
            format!("the window {t0} … {t1} s is not inside the motion's times {first} … {last} s"),
        ));
    }
    Ok((t0, t1))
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
        .filter(|(c, _)| c.motion == crate::model::MotionType::Rotational)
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
