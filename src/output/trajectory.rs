//! `trajectory.csv`: one row per record of a run (the columns in README "Outputs of
//! `simulate`"), streamed to disk as the run goes ([`CsvTrace`]) or written from a trace in
//! memory ([`write_trace_csv`]).

use crate::error::{Result, SinewError};
use crate::io::atomic::AtomicFile;
use crate::resolver::ResolveStatus;
use crate::sim::{Observer, RunInfo, StepRecord, Trace};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The header of `trajectory.csv` for these coordinate and muscle names, then the
/// external-load columns.
pub fn csv_header_with_loads(joint_names: &[String], muscle_names: &[String], load_columns: &[String]) -> String {
    let mut h = csv_header(joint_names, muscle_names);
    for c in load_columns {
        h.push(',');
        h.push_str(c);
    }
    h
}

/// The header of `trajectory.csv` for these coordinate and muscle names.
pub fn csv_header(joint_names: &[String], muscle_names: &[String]) -> String {
    let mut h: Vec<String> = vec!["t_s".into()];
    for j in joint_names {
        h.push(format!("q_{j}_rad"));
    }
    for j in joint_names {
        h.push(format!("qdot_{j}_rad_s"));
    }
    for j in joint_names {
        h.push(format!("qref_{j}_rad"));
    }
    for j in joint_names {
        h.push(format!("q_{j}_deg"));
    }
    for (prefix, unit) in [("S", "m"), ("force", "n"), ("u", "m_s"), ("activation", "1")] {
        for m in muscle_names {
            h.push(format!("{prefix}_{m}_{unit}"));
        }
    }
    h.extend(
        ["V", "Vdot_design", "Vdot_actual", "zeta_rate_error", "status", "residual", "solve_us", "so_distance"]
            .iter()
            .map(|s| s.to_string()),
    );
    h.join(",")
}

/// Write one record as a `trajectory.csv` row (with its newline) into `out`: time and angles
/// in degrees as `{:.6}`, every other value as `{:.9e}` but the residual (`{:.3e}`), the
/// solve time (`{:.2}`) and `so_distance` (`{:.6e}`), through [`crate::io::numfmt`].
pub fn write_csv_row<W: Write>(out: &mut W, r: &StepRecord) -> std::io::Result<()> {
    use crate::io::numfmt::{push_fixed, push_sci};
    let mut s: Vec<u8> = Vec::with_capacity(24 * (4 * r.q.len() + 4 * r.s.len() + r.loads.len() + 10));
    push_fixed(&mut s, r.t, 6);
    for v in [&r.q, &r.qd, &r.q_ref] {
        for x in v.iter() {
            s.push(b',');
            push_sci(&mut s, *x, 10);
        }
    }
    for x in r.q.iter() {
        s.push(b',');
        push_fixed(&mut s, x.to_degrees(), 6);
    }
    for v in [&r.s, &r.phi, &r.u, &r.activation] {
        for x in v.iter() {
            s.push(b',');
            push_sci(&mut s, *x, 10);
        }
    }
    let status = match &r.status {
        ResolveStatus::Solved => "solved",
        ResolveStatus::Saturated => "saturated",
        ResolveStatus::Failed(_) => "failed",
    };
    for x in [r.v, r.v_rate_design, r.v_rate_actual, r.zeta_rate_error] {
        s.push(b',');
        push_sci(&mut s, x, 10);
    }
    s.push(b',');
    s.extend_from_slice(status.as_bytes());
    s.push(b',');
    push_sci(&mut s, r.residual, 4);
    s.push(b',');
    push_fixed(&mut s, r.solve_us, 2);
    s.push(b',');
    push_sci(&mut s, r.so_distance, 7);
    for x in &r.loads {
        s.push(b',');
        push_sci(&mut s, *x, 10);
    }
    s.push(b'\n');
    out.write_all(&s)
}

/// Write `trace` as `trajectory.csv`: one row per record, a header naming every column
/// (angles in rad, with `_deg` copies for reading by eye).
pub fn write_trace_csv<W: Write>(trace: &Trace, mut out: W) -> std::io::Result<()> {
    writeln!(out, "{}", csv_header_with_loads(&trace.joint_names, &trace.muscle_names, &trace.load_columns))?;
    for r in &trace.steps {
        write_csv_row(&mut out, r)?;
    }
    Ok(())
}

/// Streams `trajectory.csv` as the run goes (memory does not grow with `t_end`) through the
/// one output writer, [`AtomicFile`]: rows go to a temporary sibling of the target (or
/// straight into a FIFO or device), [`CsvTrace::commit`] moves it into place, and a
/// `CsvTrace` dropped without commit removes the temporary file.
pub struct CsvTrace {
    path: PathBuf,
    out: Option<std::io::BufWriter<AtomicFile>>,
}

impl CsvTrace {
    /// Start writing `path` (through a temporary sibling).
    pub fn create(path: &Path) -> Result<CsvTrace> {
        let file = AtomicFile::create(path)?;
        Ok(CsvTrace { path: path.to_path_buf(), out: Some(std::io::BufWriter::new(file)) })
    }

    fn io(&self, source: std::io::Error) -> SinewError {
        SinewError::Io { path: self.path.clone(), action: "write", source }
    }

    /// Flush and move the file into place (also after a failed run: the rows up to the
    /// failure are kept).
    pub fn commit(mut self) -> Result<()> {
        let out = self.out.take().expect("a CsvTrace is committed once");
        let file = out.into_inner().map_err(|e| self.io(e.into_error()))?;
        file.commit()
    }
}

impl Observer for CsvTrace {
    fn start(&mut self, info: &RunInfo) {
        let header = csv_header_with_loads(&info.joint_names, &info.muscle_names, &info.load_columns);
        if let Some(out) = self.out.as_mut() {
            // A failure here shows again at the first record.
            let _ = writeln!(out, "{header}");
        }
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        let r = match self.out.as_mut() {
            Some(out) => write_csv_row(out, rec),
            None => Ok(()),
        };
        r.map_err(|e| self.io(e))
    }
}
