//! Observers of a run: the loop reports each recorded step to an [`Observer`] and knows
//! nothing about files or terminals. Recording the trace in memory ([`TraceRecorder`]), a
//! thinned trace for figures ([`Decimated`]), streaming `trajectory.csv`
//! ([`crate::output::trajectory::CsvTrace`]), the summary ([`crate::report::SummaryBuilder`]) and progress
//! bars (in the binary) are all observers. Every method has a do-nothing default.

use super::trace::{StepRecord, Trace};
use crate::error::Result;
use crate::resolver::ResolverKind;

/// What a run is about, given to [`Observer::start`].
#[derive(Clone, Debug)]
pub struct RunInfo {
    /// Problem name.
    pub problem: String,
    /// Resolver.
    pub resolver: ResolverKind,
    /// Number of records the run will make if it finishes (steps + 1).
    pub records: usize,
    /// Coordinate names (order of `q`).
    pub joint_names: Vec<String>,
    /// What each coordinate measures (order of `q`): its units in outputs.
    pub joint_motion_types: Vec<crate::model::MotionType>,
    /// Muscle names.
    pub muscle_names: Vec<String>,
    /// Integration step (s).
    pub dt_s: f64,
    /// The `load_<name>_…` columns of [`StepRecord::loads`] (empty without loads).
    pub load_columns: Vec<String>,
    /// The actuators' names (empty without actuators).
    pub actuator_names: Vec<String>,
    /// Their optimal forces `F_opt` (N·m or N): a record's control is `f / F_opt`.
    pub actuator_optimal_force: Vec<f64>,
    /// Their `trajectory.csv` columns, after the loads' (`model::Actuators::column_names`).
    pub actuator_columns: Vec<String>,
}

/// Receives the records of a run as they are made.
pub trait Observer {
    /// Before the first step.
    fn start(&mut self, _info: &RunInfo) {}
    /// One record (at the start of every step, and once at `t_end`). An error ends the run
    /// with that error (e.g. a full disk).
    fn record(&mut self, _rec: &StepRecord) -> Result<()> {
        Ok(())
    }
    /// After the last record, or when the run fails.
    fn finish(&mut self) {}
    /// Whether record number `index` (0-based; [`RunInfo::records`] in all) needs its
    /// `so_distance` (a static-optimisation solve, costly next to an evaluation). Records
    /// nobody asks for carry NaN there. Default: no.
    fn wants_so_distance(&self, _index: usize) -> bool {
        false
    }
    /// Whether the observer looks at the records between the first and the last. When it
    /// does not, an adaptive run interpolates none of them from its dense output and
    /// reports only records `0` and `records − 1` (the final state). Default: yes; `()`
    /// (no observer) says no.
    fn wants_records(&self) -> bool {
        true
    }
}

impl Observer for () {
    fn wants_records(&self) -> bool {
        false
    }
}

/// An optional observer: `None` observes nothing (and wants no records).
impl<T: Observer> Observer for Option<T> {
    fn start(&mut self, info: &RunInfo) {
        if let Some(o) = self {
            o.start(info)
        }
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        self.as_mut().map_or(Ok(()), |o| o.record(rec))
    }
    fn finish(&mut self) {
        if let Some(o) = self {
            o.finish()
        }
    }
    fn wants_so_distance(&self, index: usize) -> bool {
        self.as_ref().is_some_and(|o| o.wants_so_distance(index))
    }
    fn wants_records(&self) -> bool {
        self.as_ref().is_some_and(|o| o.wants_records())
    }
}

impl<T: Observer + ?Sized> Observer for &mut T {
    fn start(&mut self, info: &RunInfo) {
        (**self).start(info)
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        (**self).record(rec)
    }
    fn finish(&mut self) {
        (**self).finish()
    }
    fn wants_so_distance(&self, index: usize) -> bool {
        (**self).wants_so_distance(index)
    }
    fn wants_records(&self) -> bool {
        (**self).wants_records()
    }
}

macro_rules! tuple_observer {
    ($($name:ident . $idx:tt),+) => {
        impl<$($name: Observer),+> Observer for ($($name,)+) {
            fn start(&mut self, info: &RunInfo) {
                $(self.$idx.start(info);)+
            }
            fn record(&mut self, rec: &StepRecord) -> Result<()> {
                $(self.$idx.record(rec)?;)+
                Ok(())
            }
            fn finish(&mut self) {
                $(self.$idx.finish();)+
            }
            fn wants_so_distance(&self, index: usize) -> bool {
                $(self.$idx.wants_so_distance(index))||+
            }
            fn wants_records(&self) -> bool {
                $(self.$idx.wants_records())||+
            }
        }
    };
}
tuple_observer!(A.0, B.1);
tuple_observer!(A.0, B.1, C.2);
tuple_observer!(A.0, B.1, C.2, D.3);
tuple_observer!(A.0, B.1, C.2, D.3, E.4);
tuple_observer!(A.0, B.1, C.2, D.3, E.4, F.5);

/// Keeps every record in memory (what [`crate::run::simulate::simulate()`] returns), by default with the
/// `so_distance` of every record. A run whose records would not fit in the memory available
/// is refused at its start (`memory::check_in_memory_run`: the first record returns
/// the error), and a failed allocation of the record list is an error, not an abort.
#[derive(Debug)]
pub struct TraceRecorder {
    /// The records so far.
    pub trace: Trace,
    /// Ask for the `so_distance` of every record (default `true`).
    pub so_distance: bool,
    /// Bytes per record the caller will need besides the records (e.g. the arrays a Python
    /// caller copies them into), counted in the memory check (default 0).
    pub extra_bytes_per_record: usize,
    /// The refusal of [`Observer::start`], returned at the first record.
    refused: Option<crate::SinewError>,
}

impl Default for TraceRecorder {
    fn default() -> Self {
        TraceRecorder { trace: Trace::default(), so_distance: true, extra_bytes_per_record: 0, refused: None }
    }
}

impl TraceRecorder {
    /// A recorder that does not ask for `so_distance` (NaN in its records unless another
    /// observer asks): the loop then solves no static optimisation per record.
    pub fn without_so_distance() -> Self {
        TraceRecorder { so_distance: false, ..TraceRecorder::default() }
    }

    /// A recorder whose caller needs `bytes` more per record (counted in the memory check).
    pub fn with_extra_bytes_per_record(bytes: usize) -> Self {
        TraceRecorder { extra_bytes_per_record: bytes, ..TraceRecorder::default() }
    }
}

impl Observer for TraceRecorder {
    fn start(&mut self, info: &RunInfo) {
        self.trace.joint_names = info.joint_names.clone();
        self.trace.joint_motion_types = info.joint_motion_types.clone();
        self.trace.muscle_names = info.muscle_names.clone();
        self.trace.load_columns = info.load_columns.clone();
        self.trace.actuator_columns = info.actuator_columns.clone();
        let (n, m) = (info.joint_names.len(), info.muscle_names.len());
        // With actuators a record also holds their actuations and rates (the actuator
        // columns) and the muscles' generalized force (n).
        let actuated = if info.actuator_columns.is_empty() { 0 } else { info.actuator_columns.len() + n };
        let per_record =
            super::memory::record_bytes(n, m, info.load_columns.len() + actuated) + self.extra_bytes_per_record;
        self.refused = super::memory::check_in_memory_run(&info.problem, info.records, per_record).err();
        if self.refused.is_none() && self.trace.steps.try_reserve_exact(info.records).is_err() {
            self.refused = Some(out_of_memory(&info.problem, info.records));
        }
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if let Some(e) = self.refused.take() {
            return Err(e);
        }
        if self.trace.steps.try_reserve(1).is_err() {
            return Err(out_of_memory("a run kept in memory", self.trace.steps.len() + 1));
        }
        self.trace.steps.push(rec.clone());
        Ok(())
    }
    fn wants_so_distance(&self, _index: usize) -> bool {
        self.so_distance
    }
}

/// The error of a record list that cannot grow to `records` records.
fn out_of_memory(what: &str, records: usize) -> crate::SinewError {
    crate::SinewError::OutOfMemory {
        context: what.to_string(),
        reason: format!("cannot allocate the list of {records} records: shorten the run or enlarge the step"),
    }
}

/// Keeps about `max_records` evenly spaced records (always the first and the last), so that
/// figures of arbitrarily long runs take bounded memory; asks for the `so_distance` of the
/// records it keeps.
#[derive(Debug)]
pub struct Decimated {
    max_records: usize,
    records: usize,
    every: usize,
    seen: usize,
    last: Option<StepRecord>,
    trace: Trace,
}

impl Decimated {
    /// Keep at most about `max_records` records (at least 2).
    pub fn new(max_records: usize) -> Self {
        Decimated {
            max_records: max_records.max(2),
            records: 0,
            every: 1,
            seen: 0,
            last: None,
            trace: Trace::default(),
        }
    }

    /// The kept records as a trace (the final record included).
    pub fn into_trace(mut self) -> Trace {
        if let Some(last) = self.last.take() {
            self.trace.steps.push(last);
        }
        self.trace
    }
}

impl Observer for Decimated {
    fn start(&mut self, info: &RunInfo) {
        self.trace.joint_names = info.joint_names.clone();
        self.trace.joint_motion_types = info.joint_motion_types.clone();
        self.trace.muscle_names = info.muscle_names.clone();
        self.trace.load_columns = info.load_columns.clone();
        self.trace.actuator_columns = info.actuator_columns.clone();
        self.every = info.records.div_ceil(self.max_records - 1).max(1);
        self.records = info.records;
    }
    fn wants_so_distance(&self, index: usize) -> bool {
        index.is_multiple_of(self.every) || index + 1 == self.records
    }
    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if self.seen.is_multiple_of(self.every) {
            self.trace.steps.push(rec.clone());
            self.last = None;
        } else {
            match &mut self.last {
                Some(l) => l.clone_from(rec),
                None => self.last = Some(rec.clone()),
            }
        }
        self.seen += 1;
        Ok(())
    }
}
