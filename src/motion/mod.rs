//! Measured motions: OpenSim `.mot` / `.sto` files (and CSV tables with a header) read into
//! the model's coordinates, low-passed and interpolated smoothly enough to drive the
//! backstepping law; OpenSim result files out; static optimisation along a motion
//! ([`static_opt`]).
//!
//! Pipeline of a motion reference (opensim.md §3):
//! 1. [`table::read_table`]: header, labels, rows (times strictly increasing).
//! 2. [`Motion::from_table`]: columns matched **by name** to the model's coordinates, plain
//!    (`r_elbow_flex`) or as OpenSim 4 state paths (`/jointset/r_elbow/r_elbow_flex/value`);
//!    rotations in degrees when `inDegrees=yes` (radians when it says `no` or is missing),
//!    translations (prismatic coordinates) in metres whatever `inDegrees` says. Extra
//!    columns are ignored and listed; a missing coordinate is an error naming it.
//! 3. Optional zero-phase Butterworth low-pass ([`crate::math::Lowpass`], e.g. 6 Hz as OpenSim's
//!    tools use for arm26), which needs uniformly spaced times.
//! 4. A quintic spline per coordinate ([`spline::QuinticSpline`]): `q_d`, `q̇_d`, `q̈_d`,
//!    `q⃛_d`, continuous.

pub mod results;
pub mod static_opt;
pub mod table;

use crate::control::{ReferenceSample, ReferenceSpec};
use crate::error::Result;
use crate::model::{JointKind, Model};
use crate::problem::Problem;
pub use crate::math::Lowpass;
use crate::math::QuinticSpline;
use std::path::{Path, PathBuf};
pub use table::{read_table, write_table, Table, TableKind};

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

/// A motion in the model's coordinates: the (filtered) samples and their smooth interpolant.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// The file it came from.
    pub path: PathBuf,
    /// Coordinate names, in the order of `q`.
    pub coordinates: Vec<String>,
    /// Sample times (s).
    pub time: Vec<f64>,
    /// Samples per coordinate (rad or m), after the low-pass filter if any.
    pub q: Vec<Vec<f64>>,
    /// Columns of the file that are not coordinates of the model (ignored).
    pub ignored: Vec<String>,
    /// The filter applied, if any.
    pub lowpass: Option<Lowpass>,
    /// Whether the file's rotations were in degrees.
    pub in_degrees: bool,
    splines: Vec<QuinticSpline>,
}

impl Motion {
    /// Read `path` and match its columns to `model`'s coordinates (see the module docs).
    pub fn read(path: &Path, model: &Model, lowpass: Option<Lowpass>) -> Result<Motion> {
        let table = read_table(path)?;
        Self::from_table(&table, &coordinate_columns(model), lowpass)
    }

    /// Match `table`'s columns to `coords` (by name), convert to rad / m, filter, interpolate.
    pub fn from_table(table: &Table, coords: &[CoordinateColumn], lowpass: Option<Lowpass>) -> Result<Motion> {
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
                    missing.join(", "),
                    table.labels.join(", ")
                ),
            ));
        }
        let ignored: Vec<String> =
            table.labels.iter().zip(&used).filter(|(_, u)| !**u).map(|(l, _)| l.clone()).collect();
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
            f.validate_for(h).map_err(|(field, why)| table.error(field, why))?;
            for col in q.iter_mut() {
                *col = f.filtfilt(col, h);
            }
        }
        let splines = q.iter().map(|col| QuinticSpline::new(t0, h, col)).collect();
        Ok(Motion {
            path: table.path.clone(),
            coordinates: coords.iter().map(|c| c.name.clone()).collect(),
            time: table.time.clone(),
            q,
            ignored,
            lowpass,
            in_degrees,
            splines,
        })
    }

    /// First and last sample time (s).
    pub fn span(&self) -> (f64, f64) {
        (self.time[0], *self.time.last().unwrap_or(&self.time[0]))
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        let (a, b) = self.span();
        b - a
    }

    /// `q_d(t)` and three derivatives; `t` is time since the motion's first sample (the
    /// simulation starts at 0), held at the ends outside the motion.
    pub fn sample_into(&self, t: f64, out: &mut ReferenceSample) {
        let t = t + self.time[0];
        for (i, sp) in self.splines.iter().enumerate() {
            let [q, qd, qdd, qddd] = sp.eval(t);
            out.q[i] = q;
            out.qd[i] = qd;
            out.qdd[i] = qdd;
            out.qddd[i] = qddd;
        }
    }

    /// The last sample (rad or m).
    pub fn last(&self) -> Vec<f64> {
        self.q.iter().map(|c| *c.last().unwrap_or(&0.0)).collect()
    }

    /// A one-line note on the columns ignored, if any (for the CLI).
    pub fn note(&self) -> Option<String> {
        (!self.ignored.is_empty()).then(|| {
            format!(
                "note: {}: ignored {} column(s) that are not coordinates of the model: {}",
                self.path.display(),
                self.ignored.len(),
                self.ignored.join(", ")
            )
        })
    }
}

/// `problem` with the motion at `motion` (a path as given on the command line, relative to
/// the working directory) as its reference, low-passed at `lowpass_hz` if given, validated
/// again: the run lasts the motion and starts at its first frame (unless the problem file
/// fixes the initial state).
pub fn with_motion(problem: &Problem, motion: &Path, lowpass_hz: Option<f64>) -> Result<Problem> {
    let file = std::path::absolute(motion).unwrap_or_else(|_| motion.to_path_buf());
    let mut f = problem.file.clone();
    f.reference = ReferenceSpec::Motion { file, lowpass_hz, lowpass_order: None };
    Problem::from_parsed(f, &problem.path)
}
