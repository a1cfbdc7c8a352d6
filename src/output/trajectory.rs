//! `trajectory.csv`: one row per record of a run (the columns in README "Outputs of
//! `simulate`"), streamed to disk as the run goes ([`CsvTrace`]) or written from a trace in
//! memory ([`write_trace_csv`]).

use crate::error::{Result, SinewError};
use crate::model::MotionType;
use crate::resolver::ResolveStatus;
use crate::sim::{Observer, RunInfo, StepRecord, Trace};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The header of `trajectory.csv` for these coordinates (names and motion types) and muscle
/// names, then the external-load columns.
pub fn csv_header_with_loads(
    joint_names: &[String],
    motion_types: &[MotionType],
    muscle_names: &[String],
    load_columns: &[String],
) -> String {
    let mut h = csv_header(joint_names, motion_types, muscle_names);
    for c in load_columns {
        h.push(',');
        h.push_str(c);
    }
    h
}

/// The unit suffix and factor of a coordinate's copy for reading by eye: degrees for a
/// rotational coordinate, millimetres for a translational one; a coupled coordinate has no
/// copy (its own value is already in `q_<name>_value`).
fn readable(t: MotionType) -> Option<(&'static str, f64)> {
    match t {
        MotionType::Rotational => Some(("deg", 1f64.to_degrees())),
        MotionType::Translational => Some(("mm", 1e3)),
        MotionType::Coupled => None,
    }
}

/// The header of `trajectory.csv` for these coordinates (names and motion types) and muscle
/// names. A coordinate's columns carry its unit: `q_<j>_rad`, `qdot_<j>_rad_s`,
/// `qref_<j>_rad` for a rotational one, `_m`, `_m_s` for a translational one (`_value`,
/// `_value_s` for a coupled one), then the copies `q_<j>_deg` / `q_<j>_mm`.
pub fn csv_header(joint_names: &[String], motion_types: &[MotionType], muscle_names: &[String]) -> String {
    let mut h: Vec<String> = vec!["t_s".into()];
    let coords = || joint_names.iter().zip(motion_types);
    for (j, t) in coords() {
        h.push(format!("q_{j}_{}", t.unit_suffix()));
    }
    for (j, t) in coords() {
        h.push(format!("qdot_{j}_{}_s", t.unit_suffix()));
    }
    for (j, t) in coords() {
        h.push(format!("qref_{j}_{}", t.unit_suffix()));
    }
    for (j, t) in coords() {
        if let Some((unit, _)) = readable(*t) {
            h.push(format!("q_{j}_{unit}"));
        }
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

/// Write one record as a `trajectory.csv` row (with its newline) into `out` for coordinates
/// of `motion_types`: time and the readable copies (degrees, millimetres) as `{:.6}`, every
/// other value as `{:.9e}` but the residual (`{:.3e}`), the solve time (`{:.2}`) and
/// `so_distance` (`{:.6e}`), through [`crate::io::numfmt`].
pub fn write_csv_row<W: Write>(out: &mut W, r: &StepRecord, motion_types: &[MotionType]) -> std::io::Result<()> {
    use crate::io::numfmt::{push_fixed, push_sci};
    let mut s: Vec<u8> = Vec::with_capacity(24 * (4 * r.q.len() + 4 * r.s.len() + r.loads.len() + 10));
    push_fixed(&mut s, r.t, 6);
    for v in [&r.q, &r.qd, &r.q_ref] {
        for x in v.iter() {
            s.push(b',');
            push_sci(&mut s, *x, 10);
        }
    }
    for (x, t) in r.q.iter().zip(motion_types) {
        if let Some((_, factor)) = readable(*t) {
            s.push(b',');
            push_fixed(&mut s, x * factor, 6);
        }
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
/// (coordinates in rad or m, with `_deg` / `_mm` copies for reading by eye).
pub fn write_trace_csv<W: Write>(trace: &Trace, mut out: W) -> std::io::Result<()> {
    let types = &trace.joint_motion_types;
    writeln!(out, "{}", csv_header_with_loads(&trace.joint_names, types, &trace.muscle_names, &trace.load_columns))?;
    for r in &trace.steps {
        write_csv_row(&mut out, r, types)?;
    }
    Ok(())
}

/// Streams `trajectory.csv` as the run goes (memory does not grow with `t_end`): rows go to a
/// temporary sibling of the target, [`CsvTrace::commit`] moves it into place, and a
/// `CsvTrace` dropped without commit removes the temporary file.
pub struct CsvTrace {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
    motion_types: Vec<MotionType>,
}

impl CsvTrace {
    /// Start writing `path` (through a temporary sibling).
    pub fn create(path: &Path) -> Result<CsvTrace> {
        let tmp = crate::io::atomic::temporary_sibling(path);
        let file = std::fs::File::create(&tmp).map_err(|source| SinewError::Io {
            path: tmp.clone(),
            action: "write",
            source,
        })?;
        Ok(CsvTrace {
            path: path.to_path_buf(),
            tmp,
            out: Some(std::io::BufWriter::new(file)),
            motion_types: Vec::new(),
        })
    }

    fn io(&self, source: std::io::Error) -> SinewError {
        SinewError::Io { path: self.path.clone(), action: "write", source }
    }

    /// Flush and move the file into place (also after a failed run: the rows up to the
    /// failure are kept).
    pub fn commit(mut self) -> Result<()> {
        let out = self.out.take().expect("a CsvTrace is committed once");
        let file = out.into_inner().map_err(|e| self.io(e.into_error()))?;
        file.sync_all().map_err(|e| self.io(e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| self.io(e))
    }
}

impl Drop for CsvTrace {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

impl Observer for CsvTrace {
    fn start(&mut self, info: &RunInfo) {
        self.motion_types.clone_from(&info.joint_motion_types);
        let header =
            csv_header_with_loads(&info.joint_names, &info.joint_motion_types, &info.muscle_names, &info.load_columns);
        if let Some(out) = self.out.as_mut() {
            // A failure here shows again at the first record.
            let _ = writeln!(out, "{header}");
        }
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        let r = match self.out.as_mut() {
            Some(out) => write_csv_row(out, rec, &self.motion_types),
            None => Ok(()),
        };
        r.map_err(|e| self.io(e))
    }
}
