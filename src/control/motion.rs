//! A measured motion in the model's coordinates: the (optionally low-passed) samples on a
//! uniform time grid and a quintic spline per coordinate ([`QuinticSpline`]), which gives
//! `q_d`, `q̇_d`, `q̈_d` and `q⃛_d`, all continuous. Reading a motion file and matching its
//! columns to the model's coordinates is the boundary's ([`crate::io::motion`]).

use super::ReferenceSample;
use crate::math::{Lowpass, QuinticSpline};
use std::path::PathBuf;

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
    /// The motion through the samples `q` (one vector per coordinate, rad or m) at the
    /// uniformly spaced times `time` (step `h = (t_last − t_first)/(len − 1)`, checked by the
    /// caller), low-passed by `lowpass` (its settings checked for this step by the caller).
    #[allow(clippy::too_many_arguments)]
    pub fn from_samples(
        path: PathBuf,
        coordinates: Vec<String>,
        time: Vec<f64>,
        mut q: Vec<Vec<f64>>,
        ignored: Vec<String>,
        lowpass: Option<Lowpass>,
        in_degrees: bool,
    ) -> Motion {
        let n = time.len();
        let t0 = time[0];
        let h = (time[n - 1] - t0) / (n - 1) as f64;
        if let Some(f) = &lowpass {
            for col in q.iter_mut() {
                *col = f.filtfilt(col, h);
            }
        }
        let splines = q.iter().map(|col| QuinticSpline::new(t0, h, col)).collect();
        Motion { path, coordinates, time, q, ignored, lowpass, in_degrees, splines }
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
                crate::error::listed(&self.ignored)
            )
        })
    }
}
