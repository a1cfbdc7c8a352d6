//! A report as a summary and the records it reads from ([`StoredReport`]), and the one view
//! every writer takes ([`ReportView`]): a report in memory ([`StudyReport`]) and a stored one
//! give the same `study.json`, byte for byte, the stored one reading its runs one at a time.

use super::aggregate::{run_change, ReportSummary};
use super::store::{RecordStore, SortedRecords};
use super::types::{RunChange, RunRecord, StudyHeader, StudyReport, VariantReport};
use crate::error::{Result, SinewError};
use serde::ser::{Error as _, SerializeSeq, SerializeStruct};
use serde::{Serialize, Serializer};
use std::cell::RefCell;

/// A report whose runs stay where they are (a `runs/` folder, a merge's spill file, memory).
pub struct StoredReport {
    /// Header, completeness, per-variant aggregates.
    pub summary: ReportSummary,
    /// The records.
    pub store: Box<dyn RecordStore>,
}

impl StoredReport {
    /// The report with every record read into memory.
    pub fn into_report(self) -> Result<StudyReport> {
        let mut runs = Vec::new();
        let mut run_changes = Vec::new();
        let s = self.summary;
        for i in 0..s.study.total_jobs {
            if let Some(r) = self.store.record(i)? {
                runs.push(r);
            }
        }
        for r in &runs {
            if let Some(c) = run_change(&s.study, self.store.as_ref(), r)? {
                run_changes.push(c);
            }
        }
        Ok(StudyReport {
            study: s.study,
            complete: s.complete,
            missing_jobs: s.missing_jobs,
            variants: s.variants,
            runs,
            run_changes,
            wall_time_s: s.wall_time_s,
            execution: s.execution,
        })
    }
}

/// What the writers of a report read: the summary's parts and the records.
pub struct ReportParts<'a> {
    /// The study.
    pub study: &'a StudyHeader,
    /// Every job present.
    pub complete: bool,
    /// Jobs not present.
    pub missing_jobs: &'a [usize],
    /// Per variant.
    pub variants: &'a [VariantReport],
    /// Wall time (s).
    pub wall_time_s: f64,
    /// The records, by job index.
    pub records: Box<dyn RecordStore + 'a>,
}

impl ReportParts<'_> {
    /// Call `f` with every run present, in job order, and its change against the baseline
    /// run of the same seed (when both completed).
    pub(crate) fn for_each_run(&self, mut f: impl FnMut(&RunRecord, Option<&RunChange>) -> Result<()>) -> Result<()> {
        for i in 0..self.study.total_jobs {
            if let Some(r) = self.records.record(i)? {
                let c = run_change(self.study, self.records.as_ref(), &r)?;
                f(&r, c.as_ref())?;
            }
        }
        Ok(())
    }
}

/// A study report, in memory or stored.
pub trait ReportView {
    /// Its parts.
    fn parts(&self) -> ReportParts<'_>;
}

impl ReportView for StudyReport {
    fn parts(&self) -> ReportParts<'_> {
        ReportParts {
            study: &self.study,
            complete: self.complete,
            missing_jobs: &self.missing_jobs,
            variants: &self.variants,
            wall_time_s: self.wall_time_s,
            records: Box::new(SortedRecords(&self.runs)),
        }
    }
}

impl ReportView for StoredReport {
    fn parts(&self) -> ReportParts<'_> {
        let s = &self.summary;
        ReportParts {
            study: &s.study,
            complete: s.complete,
            missing_jobs: &s.missing_jobs,
            variants: &s.variants,
            wall_time_s: s.wall_time_s,
            records: Box::new(Borrowed(self.store.as_ref())),
        }
    }
}

struct Borrowed<'a>(&'a dyn RecordStore);

impl RecordStore for Borrowed<'_> {
    fn record(&self, index: usize) -> Result<Option<RunRecord>> {
        self.0.record(index)
    }
}

/// Studies of more jobs than this have no `runs` and `run_changes` in `study.json` (they are
/// in `runs/` and `study.csv`; at 10⁵ jobs they would be hundreds of MB of JSON), and say so
/// with `"runs_listed": false`.
pub const REPORT_RUNS_MAX_JOBS: usize = 1000;

/// The JSON form of a report (`study.json`): `study`, `complete`, `missing_jobs`,
/// `variants`, `runs`, `run_changes` (up to [`REPORT_RUNS_MAX_JOBS`] jobs; above, instead,
/// `runs_listed: false`), `wall_time_s`, the runs read one at a time. A record that cannot
/// be read ends the serialisation with its error, kept in `error`.
pub(crate) struct ReportJson<'a> {
    /// The report.
    pub parts: &'a ReportParts<'a>,
    /// The first read error.
    pub error: RefCell<Option<SinewError>>,
}

impl<'a> ReportJson<'a> {
    /// The JSON form of `parts`.
    pub fn new(parts: &'a ReportParts<'a>) -> Self {
        ReportJson { parts, error: RefCell::new(None) }
    }
    /// The error that stopped serialisation, if any.
    pub(crate) fn take_error(&self) -> Option<SinewError> {
        self.error.borrow_mut().take()
    }
}

/// A sequence serialised from the store one item at a time.
struct Streamed<'a, 'b> {
    json: &'b ReportJson<'a>,
    changes: bool,
}

impl Serialize for Streamed<'_, '_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let p = self.json.parts;
        let mut seq = s.serialize_seq(None)?;
        let mut failed = None;
        for i in 0..p.study.total_jobs {
            let item = p.records.record(i).and_then(|r| match r {
                Some(r) if self.changes => run_change(p.study, p.records.as_ref(), &r).map(|c| c.map(Item::Change)),
                Some(r) => Ok(Some(Item::Run(Box::new(r)))),
                None => Ok(None),
            });
            match item {
                Ok(Some(Item::Run(r))) => seq.serialize_element(&r)?,
                Ok(Some(Item::Change(c))) => seq.serialize_element(&c)?,
                Ok(None) => {}
                Err(e) => {
                    failed = Some(e.to_string());
                    *self.json.error.borrow_mut() = Some(e);
                    break;
                }
            }
        }
        if let Some(msg) = failed {
            return Err(S::Error::custom(msg));
        }
        seq.end()
    }
}

enum Item {
    Run(Box<RunRecord>),
    Change(RunChange),
}

impl Serialize for ReportJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let p = self.parts;
        let mut st = s.serialize_struct("StudyReport", 7)?;
        st.serialize_field("study", p.study)?;
        st.serialize_field("complete", &p.complete)?;
        st.serialize_field("missing_jobs", p.missing_jobs)?;
        st.serialize_field("variants", p.variants)?;
        if p.study.total_jobs <= REPORT_RUNS_MAX_JOBS {
            st.serialize_field("runs", &Streamed { json: self, changes: false })?;
            st.serialize_field("run_changes", &Streamed { json: self, changes: true })?;
        } else {
            st.serialize_field("runs_listed", &false)?;
        }
        st.serialize_field("wall_time_s", &p.wall_time_s)?;
        st.end()
    }
}

impl Serialize for StudyReport {
    /// As `study.json` (`ReportJson`).
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let parts = self.parts();
        ReportJson::new(&parts).serialize(s)
    }
}
