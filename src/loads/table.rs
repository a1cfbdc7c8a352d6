//! Load tables: time series by column name, read from a CSV file (a header line `t, name, …`
//! then rows) or an OpenSim `.sto` file (a header ending in `endheader`, then a tab-separated
//! `time` column and named columns), interpolated by a natural cubic spline per column (as
//! reference tables are) and held constant outside the table.
//!
//! Every table is read by [`read_named_columns`], the one function to route through a shared
//! motion reader.

use crate::math::CubicSpline as Spline;
use crate::error::{Result, SinewError};
use crate::math::Scalar;
use std::path::Path;

/// A tabulated quantity of time, `y(t)`, smooth (C²) between the samples.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeSeries(Spline);

impl TimeSeries {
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
}

/// The columns of one table: sample times (s) and named columns of samples.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTable {
    /// Sample times (s), strictly increasing.
    pub time: Vec<f64>,
    /// `(name, samples)` in file order (the time column excluded).
    pub columns: Vec<(String, Vec<f64>)>,
}

impl NamedTable {
    /// The series of column `name`, if the table has it.
    pub fn series(&self, name: &str) -> Option<TimeSeries> {
        self.columns.iter().find(|(c, _)| c == name).map(|(_, y)| TimeSeries(Spline::new(self.time.clone(), y.clone())))
    }

    /// Column names (the time column excluded).
    pub fn names(&self) -> Vec<&str> {
        self.columns.iter().map(|(c, _)| c.as_str()).collect()
    }
}

/// Read a table of named columns (CSV, or `.sto` by extension). The first column is time
/// (s). Errors name the file, the row and column, and the reason.
pub fn read_named_columns(path: &Path) -> Result<NamedTable> {
    let text = crate::problem::read_text(path)?;
    let bad = |field: String, reason: String| SinewError::Invalid { path: path.to_path_buf(), field, reason };
    let sto = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("sto") || e.eq_ignore_ascii_case("mot"));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    if sto {
        // Skip the .sto header block.
        if !lines.by_ref().any(|l| l.trim() == "endheader") {
            return Err(bad("header".into(), "an .sto file needs a header ending in `endheader`".into()));
        }
    }
    let split = |l: &str| -> Vec<String> {
        if sto {
            l.split_whitespace().map(str::to_string).collect()
        } else {
            l.split(',').map(|s| s.trim().to_string()).collect()
        }
    };
    let header = split(lines.next().ok_or_else(|| bad("header".into(), "the file has no header line".into()))?);
    if header.len() < 2 {
        return Err(bad("header".into(), "needs a time column and at least one named column".into()));
    }
    if header.iter().any(|h| h.parse::<f64>().is_ok()) {
        return Err(bad(
            "header".into(),
            format!("`{}` is not a header line: name the columns (`t, <name>, …`)", header.join(", ")),
        ));
    }
    for (k, h) in header.iter().enumerate().skip(1) {
        if header[..k].contains(h) {
            return Err(bad("header".into(), format!("column `{h}` appears twice")));
        }
    }
    let mut time = Vec::new();
    let mut cols = vec![Vec::new(); header.len() - 1];
    for (row, line) in lines.enumerate() {
        let vals = split(line);
        if vals.len() != header.len() {
            return Err(bad(
                format!("row {}", row + 1),
                format!("has {} values, the header has {} columns", vals.len(), header.len()),
            ));
        }
        for (c, v) in vals.iter().enumerate() {
            let field = || format!("row {} column {}", row + 1, header[c]);
            let x: f64 = v.parse().map_err(|_| bad(field(), format!("`{v}` is not a number")))?;
            if !x.is_finite() {
                return Err(bad(field(), "must be finite".into()));
            }
            if c == 0 {
                if time.last().is_some_and(|&last| x <= last) {
                    return Err(bad(field(), "times must increase strictly".into()));
                }
                time.push(x);
            } else {
                cols[c - 1].push(x);
            }
        }
    }
    if time.len() < 2 {
        return Err(bad("rows".into(), "needs at least two samples".into()));
    }
    Ok(NamedTable { time, columns: header.into_iter().skip(1).zip(cols).collect() })
}
