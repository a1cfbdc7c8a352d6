//! `trajectory.csv`: one row per record of a run (the columns in README "Outputs of
//! `simulate`"), streamed to disk as the run goes ([`CsvTrace`]) or written from a trace in
//! memory ([`write_trace_csv`]).

use crate::error::{Result, SinewError};
use crate::io::atomic::AtomicFile;
use crate::model::MotionType;
use crate::resolver::ResolveStatus;
use crate::sim::{Observer, RunInfo, StepRecord, Trace};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The header of `trajectory.csv` for these coordinates (names and motion types) and muscle
/// names, then the external-load columns.
pub(crate) fn csv_header_with_loads(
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

/// [`csv_header_with_loads`], then the actuator columns (the actuations, then their rates;
/// [`crate::model::Actuators::column_names`]; none without actuators).
pub(crate) fn csv_header_full(
    joint_names: &[String],
    motion_types: &[MotionType],
    muscle_names: &[String],
    load_columns: &[String],
    actuator_columns: &[String],
) -> String {
    let mut h = csv_header_with_loads(joint_names, motion_types, muscle_names, load_columns);
    for c in actuator_columns {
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
/// `so_distance` (`{:.6e}`), through [`crate::io::numfmt`]. The row is made in `line` (a
/// buffer reused from row to row: no allocation per row).
pub(crate) fn write_csv_row<W: Write>(
    out: &mut W,
    line: &mut Vec<u8>,
    r: &StepRecord,
    motion_types: &[MotionType],
) -> std::io::Result<()> {
    use crate::io::numfmt::{push_fixed, push_sci};
    let extra = r.loads.len() + 2 * r.actuator_force.len();
    let s = line;
    s.clear();
    s.reserve(24 * (4 * r.q.len() + 4 * r.s.len() + extra + 10));
    push_fixed(s, r.t, 6);
    for v in [&r.q, &r.qd, &r.q_ref] {
        for x in v.iter() {
            s.push(b',');
            push_sci(s, *x, 10);
        }
    }
    for (x, t) in r.q.iter().zip(motion_types) {
        if let Some((_, factor)) = readable(*t) {
            s.push(b',');
            push_fixed(s, x * factor, 6);
        }
    }
    for v in [&r.s, &r.phi, &r.u, &r.activation] {
        for x in v.iter() {
            s.push(b',');
            push_sci(s, *x, 10);
        }
    }
    let status = match &r.status {
        ResolveStatus::Solved => "solved",
        ResolveStatus::Saturated => "saturated",
        ResolveStatus::Failed(_) => "failed",
    };
    for x in [r.v, r.v_rate_design, r.v_rate_actual, r.zeta_rate_error] {
        s.push(b',');
        push_sci(s, x, 10);
    }
    s.push(b',');
    s.extend_from_slice(status.as_bytes());
    s.push(b',');
    push_sci(s, r.residual, 4);
    s.push(b',');
    push_fixed(s, r.solve_us, 2);
    s.push(b',');
    push_sci(s, r.so_distance, 7);
    for x in r.loads.iter().chain(r.actuator_force.iter()).chain(r.actuator_rate.iter()) {
        s.push(b',');
        push_sci(s, *x, 10);
    }
    s.push(b'\n');
    out.write_all(s)
}

/// Write `trace` as `trajectory.csv`: one row per record, a header naming every column
/// (coordinates in rad or m, with `_deg` / `_mm` copies for reading by eye).
pub fn write_trace_csv<W: Write>(trace: &Trace, mut out: W) -> std::io::Result<()> {
    let types = &trace.joint_motion_types;
    let header =
        csv_header_full(&trace.joint_names, types, &trace.muscle_names, &trace.load_columns, &trace.actuator_columns);
    writeln!(out, "{header}")?;
    let mut line = Vec::new();
    for r in &trace.steps {
        write_csv_row(&mut out, &mut line, r, types)?;
    }
    Ok(())
}

/// Records per batch handed to the writer thread of a [`CsvTrace`].
const BATCH_RECORDS: usize = 256;
/// Batches on their way to the writer at most (the loop waits when the writer falls behind,
/// so memory stays bounded).
const BATCHES_IN_FLIGHT: usize = 4;

/// What the loop sends the writer thread.
enum ToWriter {
    /// The header line and the coordinates' motion types (the rows' `_deg` columns).
    Header(String, Vec<MotionType>),
    /// A batch and how many of its records are filled.
    Rows(Vec<StepRecord>, usize),
}

type Out = std::io::BufWriter<AtomicFile>;

/// Streams `trajectory.csv` as the run goes (memory does not grow with `t_end`) through the
/// one output writer, `AtomicFile`: rows go to a temporary sibling of the target (or
/// straight into a FIFO or device), [`CsvTrace::commit`] moves it into place, and a
/// `CsvTrace` dropped without commit removes the temporary file. The rows are formatted on a
/// thread of their own (the loop copies each record into a recycled batch and goes on), the
/// same bytes as `write_csv_row` in order.
pub struct CsvTrace {
    path: PathBuf,
    batch: Vec<StepRecord>,
    filled: usize,
    to_writer: Option<std::sync::mpsc::SyncSender<ToWriter>>,
    spare: std::sync::mpsc::Receiver<Vec<StepRecord>>,
    writer: Option<std::thread::JoinHandle<(Out, std::io::Result<()>)>>,
    /// The writer's first error, as soon as it happens.
    error: std::sync::Arc<std::sync::Mutex<Option<std::io::Error>>>,
}

impl CsvTrace {
    /// Start writing `path` (through a temporary sibling).
    pub fn create(path: &Path) -> Result<CsvTrace> {
        let out = std::io::BufWriter::with_capacity(1 << 16, AtomicFile::create(path)?);
        let (to_writer, rows) = std::sync::mpsc::sync_channel::<ToWriter>(BATCHES_IN_FLIGHT);
        let (give_back, spare) = std::sync::mpsc::channel();
        let error = std::sync::Arc::new(std::sync::Mutex::new(None));
        let seen = error.clone();
        let writer = std::thread::Builder::new()
            .name("sinew-csv".into())
            .spawn(move || {
                let mut out = out;
                let mut result = Ok(());
                let mut types = Vec::new();
                let mut line = Vec::new();
                for msg in rows {
                    let done = match &msg {
                        ToWriter::Header(h, t) => {
                            types.clone_from(t);
                            writeln!(out, "{h}")
                        }
                        ToWriter::Rows(batch, k) => {
                            batch[..*k].iter().try_for_each(|r| write_csv_row(&mut out, &mut line, r, &types))
                        }
                    };
                    if let (Err(e), true) = (done, result.is_ok()) {
                        *seen.lock().unwrap_or_else(|p| p.into_inner()) =
                            Some(std::io::Error::new(e.kind(), e.to_string()));
                        result = Err(e);
                    }
                    if let ToWriter::Rows(batch, _) = msg {
                        let _ = give_back.send(batch);
                    }
                }
                (out, result)
            })
            .map_err(|source| SinewError::Io { path: path.to_path_buf(), action: "write", source })?;
        Ok(CsvTrace {
            path: path.to_path_buf(),
            batch: Vec::with_capacity(BATCH_RECORDS),
            filled: 0,
            to_writer: Some(to_writer),
            spare,
            writer: Some(writer),
            error,
        })
    }

    fn io(&self, source: std::io::Error) -> SinewError {
        SinewError::Io { path: self.path.clone(), action: "write", source }
    }

    /// Hand the filled part of the batch to the writer.
    fn send_batch(&mut self) {
        if self.filled == 0 {
            return;
        }
        let next = self.spare.try_recv().unwrap_or_else(|_| Vec::with_capacity(BATCH_RECORDS));
        let batch = std::mem::replace(&mut self.batch, next);
        let k = std::mem::take(&mut self.filled);
        if let Some(tx) = &self.to_writer {
            let _ = tx.send(ToWriter::Rows(batch, k));
        }
    }

    /// Wait for the writer to write everything sent; its file and result.
    fn join(&mut self) -> Option<(Out, std::io::Result<()>)> {
        self.send_batch();
        drop(self.to_writer.take());
        self.writer.take().and_then(|w| w.join().ok())
    }

    /// Flush and move the file into place (also after a failed run: the rows up to the
    /// failure are kept).
    pub fn commit(mut self) -> Result<()> {
        let Some((out, written)) = self.join() else {
            return Err(self.io(std::io::Error::other("the trajectory writer thread panicked")));
        };
        written.map_err(|e| self.io(e))?;
        let file = out.into_inner().map_err(|e| self.io(e.into_error()))?;
        file.commit()
    }
}

impl Drop for CsvTrace {
    fn drop(&mut self) {
        // Not committed: the writer ends, and its file (the temporary) is removed.
        let _ = self.join();
    }
}

impl Observer for CsvTrace {
    fn start(&mut self, info: &RunInfo) {
        let header = csv_header_full(
            &info.joint_names,
            &info.joint_motion_types,
            &info.muscle_names,
            &info.load_columns,
            &info.actuator_columns,
        );
        if let Some(tx) = &self.to_writer {
            // A failure here shows again at a later record.
            let _ = tx.send(ToWriter::Header(header, info.joint_motion_types.clone()));
        }
    }
    /// The run's last record came: the writer gets the last rows and ends (the file is put
    /// in place by [`CsvTrace::commit`]).
    fn finish(&mut self) {
        self.send_batch();
        drop(self.to_writer.take());
    }

    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if let Some(e) = self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(self.io(e));
        }
        match self.batch.get_mut(self.filled) {
            Some(r) => r.clone_from(rec),
            None => self.batch.push(rec.clone()),
        }
        self.filled += 1;
        if self.filled == BATCH_RECORDS {
            self.send_batch();
        }
        Ok(())
    }
}
