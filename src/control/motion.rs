//! A measured motion in the model's coordinates, prepared as OpenSim's tools prepare one
//! (opensim.md §3, issue 38):
//!
//! * **unfiltered**: the samples at the file's times;
//! * **low-passed**: the table padded by odd reflection, resampled at its smallest step when
//!   the times are uneven, and filtered forward and backward ([`Lowpass::filter_table`]); the
//!   padding is kept.
//!
//! A natural quintic spline per coordinate through the whole (padded) table
//! ([`QuinticSpline`]) gives `q_d`, `q̇_d`, `q̈_d` and `q⃛_d`, all continuous. When the filter
//! resampled uneven times much finer than the file's own rate (an RRA or CMC result holds the
//! integrator's steps: 19 µs among 1 ms ones, so 50 rows per file row), the spline's knots are
//! every `k`-th row, `k = ⌊h_median / Δt_min⌋` (`knot_stride`), with both ends kept: the
//! low-passed signal is resolved at the file's median step `h_median` already. On the RRA
//! walk the two splines agree in value to 2e-15 rad and in acceleration to 1.3e-5 (relative):
//! the filter's round-off at 52 kHz, which a spline through every row turns into noise in
//! `q̈` and more in `q⃛` (the closed loop needed 2.4 times the evaluations), and fitting 50
//! times the knots took a second (tests/suite/motion.rs). The frames stay the filtered
//! table's rows: the **frames** are the table's times from the last one at or before the window's start to the
//! last one at or before its end (OpenSim's `Storage::findIndex`): with a filter the first
//! frame can lie just before the requested start (OpenSim's InverseDynamicsTool and
//! StaticOptimization evaluate there too). Reading a motion file and matching its columns to
//! the model's coordinates is the boundary's ([`crate::io::motion`]).

use super::ReferenceSample;
use crate::math::filter::TableGrid;
use crate::math::{Lowpass, QuinticFit, QuinticSpline};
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
    /// Rows of the (filtered) table per spline knot ([`knot_stride`]).
    stride: usize,
}

impl Motion {
    /// The motion of `samples` (times strictly increasing, at least one; their uniformity and
    /// the filter's settings checked by the caller), low-passed by `lowpass`, with frames inside
    /// `window` (default the samples' span; a window inside that span is the caller's check).
    pub fn new(samples: MotionSamples, lowpass: Option<Lowpass>, window: Option<(f64, f64)>) -> Motion {
        let MotionSamples { path, coordinates, time, q, ignored, in_degrees } = samples;
        let window = window.unwrap_or((time[0], time[time.len() - 1]));
        // Every coordinate's spline through the same knots: one factorisation for all.
        let through_knots = |fit: &QuinticFit, knots: &[usize], c: &[f64]| {
            let y: Vec<f64> = knots.iter().map(|&r| c[r]).collect();
            fit.spline(&y)
        };
        let (grid, table, splines, stride) = match &lowpass {
            Some(f) => {
                // The knots' system is factored beside the resampling spline's, and each
                // coordinate's knot spline fitted where its column was filtered.
                let median_step_s = median_step(&time);
                let (grid, (stride, knots, fit)) = TableGrid::with(&time, |grid_s, dt_s| {
                    let stride = knot_stride(median_step_s, dt_s);
                    let knots = knot_rows(grid_s.len(), stride);
                    let fit = QuinticFit::new(knots.iter().map(|&r| grid_s[r]).collect());
                    (stride, knots, fit)
                });
                let columns: Vec<&[f64]> = q.iter().map(Vec::as_slice).collect();
                let filtered = f.filter_columns_then(&grid, &columns, |c| through_knots(&fit, &knots, c));
                let (table, splines) = filtered.into_iter().unzip();
                (grid.into_time(), table, splines, stride)
            }
            None => {
                let knots = knot_rows(time.len(), 1);
                let fit = QuinticFit::new(knots.iter().map(|&r| time[r]).collect());
                let splines = q.iter().map(|c| through_knots(&fit, &knots, c)).collect();
                (time, q, splines, 1)
            }
        };
        // The frames and their samples: the table's rows `first ..= last`, kept in place.
        let (first, last) = (find_index(&grid, window.0), find_index(&grid, window.1));
        let rows = |mut v: Vec<f64>| {
            v.truncate(last + 1);
            v.drain(..first);
            v
        };
        let frames = rows(grid);
        let q = table.into_iter().map(rows).collect();
        Motion { path, coordinates, time: frames, q, ignored, lowpass, in_degrees, window, splines, stride }
    }

    /// First and last frame time (s).
    pub(crate) fn span(&self) -> (f64, f64) {
        (self.time[0], *self.time.last().unwrap_or(&self.time[0]))
    }

    /// From the first frame to the last (s).
    pub fn duration(&self) -> f64 {
        let (a, b) = self.span();
        b - a
    }

    /// The length of the window (s): how long a run along the motion lasts.
    pub(crate) fn window_length(&self) -> f64 {
        self.window.1 - self.window.0
    }

    /// `q_d(t)` and three derivatives; `t` is time since the motion's first frame (the
    /// simulation starts at 0), held at the ends outside the (padded) table.
    pub fn sample_into(&self, t: f64, out: &mut ReferenceSample) {
        self.sample_at(t + self.time[0], out);
    }

    /// `q_d` and three derivatives at the motion's own time `t` (s), e.g. a frame's.
    pub fn sample_at(&self, t: f64, out: &mut ReferenceSample) {
        // Every coordinate's spline has the same knots (one fit, [`Motion::new`]): one search.
        let k = self.splines.first().map_or(0, |sp| sp.interval(t));
        for (i, sp) in self.splines.iter().enumerate() {
            let [q, qd, qdd, qddd] = sp.eval_in(k, t);
            out.q[i] = q;
            out.qd[i] = qd;
            out.qdd[i] = qdd;
            out.qddd[i] = qddd;
        }
    }

    /// The frames at the spline's knot spacing: every `k`-th frame from the first, and the last
    /// (all of them unless the filter resampled uneven times, module docs). A scan of the
    /// reference for events between frames (e.g. [`crate::report::path_switches`]) need look
    /// no finer: the spline is one polynomial between knots.
    pub(crate) fn knot_frames(&self) -> Vec<f64> {
        knot_rows(self.time.len(), self.stride).into_iter().map(|r| self.time[r]).collect()
    }

    /// Coordinate `i`'s `q_d` at the motion's own time `t` (rad or m).
    pub(crate) fn coordinate_at(&self, i: usize, t: f64) -> f64 {
        self.splines[i].eval(t)[0]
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

/// The spline's knot stride for a table at `step_s` (its smallest step) from a file whose median
/// step is `median_step_s`: `⌊median/step⌋`, at least 1 (module docs).
pub(crate) fn knot_stride(median_step_s: f64, step_s: f64) -> usize {
    let k = (median_step_s / step_s).floor();
    if k.is_finite() && k >= 1.0 {
        k as usize
    } else {
        1
    }
}

/// Rows `0, k, 2k, …` of a table of `len` rows, and always its last.
fn knot_rows(len: usize, stride: usize) -> Vec<usize> {
    let mut rows: Vec<usize> = (0..len).step_by(stride.max(1)).collect();
    if len > 0 && rows.last() != Some(&(len - 1)) {
        rows.push(len - 1);
    }
    rows
}

/// The median step between consecutive times (s; infinite for fewer than two).
fn median_step(t: &[f64]) -> f64 {
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return f64::INFINITY;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// OpenSim's `Storage::findIndex`: the last index whose time is at or before `t` (0 if none).
pub(crate) fn find_index(time: &[f64], t: f64) -> usize {
    time.partition_point(|x| *x <= t).saturating_sub(1)
}
