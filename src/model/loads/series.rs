//! A tabulated quantity of time (a load table's column), interpolated by a natural cubic
//! spline (as reference tables are) and held constant outside the table. The tables are read
//! by the boundary ([`crate::io::table`]).

use crate::math::{CubicSpline, Scalar};

/// A tabulated quantity of time, `y(t)`, smooth (C²) between the samples.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeSeries(CubicSpline);

impl TimeSeries {
    /// The series through the samples `y` at the strictly increasing times `time` (s).
    pub fn new(time: Vec<f64>, y: Vec<f64>) -> Self {
        TimeSeries(CubicSpline::new(time, y))
    }

    /// `y(t)`; on dual numbers `t = (t, 1)` the tangent is `dy/dt`. The table's first
    /// sample time belongs to the table (the right derivative), so a run that starts there
    /// sees a smooth load through its first step; before it and from the last sample on the
    /// value is held.
    pub fn eval<T: Scalar>(&self, t: T) -> T {
        let (t0, t1) = self.0.span();
        let x = t.re();
        let [y, dy, _, _] = if x >= t0 && x < t1 { self.0.segment(x) } else { self.0.eval(x) };
        t.lift(y, dy)
    }

    /// The three series of a vector at `t` ([`TimeSeries::eval`] of each), with one search for
    /// the segment when they share their sample times (as a table's columns do): the others
    /// take it where it holds their `t` (the segment their own search would find).
    pub(crate) fn eval3<T: Scalar>(c: &[TimeSeries; 3], t: T) -> [T; 3] {
        let x = t.re();
        let (t0, t1) = c[0].0.span();
        if !(x >= t0 && x < t1) {
            return [c[0].eval(t), c[1].eval(t), c[2].eval(t)];
        }
        let k = c[0].0.interval(x);
        std::array::from_fn(|i| {
            if c[i].0.holds(k, x) {
                let [y, dy, _, _] = c[i].0.segment_at(k, x);
                t.lift(y, dy)
            } else {
                c[i].eval(t)
            }
        })
    }
}
