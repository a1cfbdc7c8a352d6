//! A measured motion in the model's coordinates, prepared as OpenSim's tools prepare one
//! (opensim.md §3, issue 38):
//!
//! * **unfiltered**: the samples at the file's times;
//! * **low-passed**: the table padded by odd reflection, resampled at its smallest step when
//!   the times are uneven, and filtered forward and backward ([`Lowpass::filter_table`]); the
//!   padding is kept.
//!
//! A natural quintic spline per coordinate through the whole (padded) table
//! ([`QuinticSpline`]) gives `q_d`, `q̇_d`, `q̈_d` and `q⃛_d`, all continuous, and the
//! **frames** are the table's times from the last one at or before the window's start to the
//! last one at or before its end (OpenSim's `Storage::findIndex`): with a filter the first
//! frame can lie just before the requested start (OpenSim's InverseDynamicsTool and
//! StaticOptimization evaluate there too). Reading a motion file and matching its columns to
//! the model's coordinates is the boundary's ([`crate::io::motion`]).

use super::ReferenceSample;
use crate::math::{Lowpass, QuinticSpline};
use std::path::PathBuf;

/// The samples of a motion file in the model's coordinates (rad or m), before filtering.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionSamples {
    /// The file they came from.
    pub path: PathBuf,
    /// Coordinate names, in the order of `q`.
    pub coordinates: Vec<String>,
    /// Sample times (s, strictly increasing).
    pub time: Vec<f64>,
    /// Samples per coordinate (rad or m).
    pub q: Vec<Vec<f64>>,
    /// Columns of the file that are not coordinates of the model (ignored).
    pub ignored: Vec<String>,
    /// Whether the file's rotations were in degrees.
    pub in_degrees: bool,
}

/// A motion in the model's coordinates: its frames and their smooth interpolant.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// The file it came from.
    pub path: PathBuf,
    /// Coordinate names, in the order of `q`.
    pub coordinates: Vec<String>,
    /// Frame times (s): the (filtered) table's times inside the window (module docs).
    pub time: Vec<f64>,
    /// Samples per coordinate at the frames (rad or m), after the low-pass filter if any.
    pub q: Vec<Vec<f64>>,
    /// Columns of the file that are not coordinates of the model (ignored).
    pub ignored: Vec<String>,
    /// The filter applied, if any.
    pub lowpass: Option<Lowpass>,
    /// Whether the file's rotations were in degrees.
    pub in_degrees: bool,
    /// The window asked for (s): OpenSim's initial and final time (default: the file's first
    /// and last sample).
    pub window: (f64, f64),
    splines: Vec<QuinticSpline>,
}

impl Motion {
    /// The motion of `samples` (times strictly increasing, at least one; their uniformity and
    /// the filter's settings checked by the caller), low-passed by `lowpass`, with frames inside
    /// `window` (default the samples' span; a window inside that span is the caller's check).
    pub fn new(samples: MotionSamples, lowpass: Option<Lowpass>, window: Option<(f64, f64)>) -> Motion {
        let MotionSamples { path, coordinates, time, q, ignored, in_degrees } = samples;
        let window = window.unwrap_or((time[0], time[time.len() - 1]));
        let (grid, table) = match &lowpass {
            Some(f) => {
                let t = f.filter_table(&time, &q);
                (t.time, t.columns)
            }
            None => (time, q),
        };
        let splines: Vec<QuinticSpline> = table.iter().map(|c| QuinticSpline::through(grid.clone(), c)).collect();
        let (first, last) = (find_index(&grid, window.0), find_index(&grid, window.1));
        let frames = grid[first..=last].to_vec();
        let q = table.iter().map(|c| c[first..=last].to_vec()).collect();
        Motion { path, coordinates, time: frames, q, ignored, lowpass, in_degrees, window, splines }
    }

    /// First and last frame time (s).
    pub fn span(&self) -> (f64, f64) {
        (self.time[0], *self.time.last().unwrap_or(&self.time[0]))
    }

    /// From the first frame to the last (s).
    pub fn duration(&self) -> f64 {
        let (a, b) = self.span();
        b - a
    }

    /// The length of the window (s): how long a run along the motion lasts.
    pub fn window_length(&self) -> f64 {
        self.window.1 - self.window.0
    }

    /// `q_d(t)` and three derivatives; `t` is time since the motion's first frame (the
    /// simulation starts at 0), held at the ends outside the (padded) table.
    pub fn sample_into(&self, t: f64, out: &mut ReferenceSample) {
        self.sample_at(t + self.time[0], out);
    }

    /// `q_d` and three derivatives at the motion's own time `t` (s), e.g. a frame's.
    pub fn sample_at(&self, t: f64, out: &mut ReferenceSample) {
        for (i, sp) in self.splines.iter().enumerate() {
            let [q, qd, qdd, qddd] = sp.eval(t);
            out.q[i] = q;
            out.qd[i] = qd;
            out.qdd[i] = qdd;
            out.qddd[i] = qddd;
        }
    }

    /// The last frame (rad or m).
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
                crate::error::listed(&self.ignored)
            )
        })
    }
}

/// OpenSim's `Storage::findIndex`: the last index whose time is at or before `t` (0 if none).
pub fn find_index(time: &[f64], t: f64) -> usize {
    time.partition_point(|x| *x <= t).saturating_sub(1)
}
