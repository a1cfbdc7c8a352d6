//! Shards and merge: the part file `study-part-K-of-N.json` (written from a
//! record store and read one job at a time, so neither holds a part in memory) and
//! [`merge_parts`], which checks every part and joins them into the report one full run
//! gives. [`Merger`] is the merge itself (also of records gathered from workers,
//! [`merge_records`]): every record checked against the study, none missing, none twice.

use super::aggregate::{check_header, check_record, summarise};
use super::report::StoredReport;
use super::store::{RecordStore, SpillFile};
use super::types::{RunRecord, StudyHeader, StudyReport};
use crate::error::{Result, SinewError};
use serde::de::{DeserializeSeed, Error as _, MapAccess, SeqAccess, Visitor};
use serde::ser::{Error as _, SerializeSeq, SerializeStruct};
use serde::{Serialize, Serializer};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The `format` of part files.
pub const PART_FORMAT: &str = "sinew-study-part";

/// Parse `K/N` (0-based `K < N`), as in `--shard $SLURM_ARRAY_TASK_ID/4`.
pub fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("expected K/N with 0 ≤ K < N (0-based, e.g. `--shard $SLURM_ARRAY_TASK_ID/4`), got `{s}`");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

/// File name of shard `k` of `n`.
pub fn part_file_name(k: usize, n: usize) -> String {
    format!("study-part-{k}-of-{n}.json")
}

/// What a part file says besides its jobs.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PartMeta {
    /// `(K, N)`.
    pub shard: (usize, usize),
    /// Wall time of the shard (s).
    pub wall_time_s: f64,
    /// The study.
    pub header: StudyHeader,
}

/// The checks of a part file as it is read, and the callbacks (errors are kept here, the
/// parser only stops).
struct PartReader<'a> {
    path: &'a Path,
    on_header: &'a mut dyn FnMut(&StudyHeader) -> Result<()>,
    on_job: &'a mut dyn FnMut(usize, RunRecord) -> Result<()>,
    error: RefCell<Option<SinewError>>,
}

impl PartReader<'_> {
    fn inv(&self, field: String, reason: String) -> SinewError {
        SinewError::Invalid { path: self.path.to_path_buf(), field, reason }
    }
    /// Keep `e` and stop the parser.
    fn fail<E: serde::de::Error>(&self, e: SinewError) -> E {
        let msg = e.to_string();
        *self.error.borrow_mut() = Some(e);
        E::custom(msg)
    }
    /// Check job `i` of the part against the header and the shard, and hand it on.
    fn job(&mut self, header: &StudyHeader, (k, n): (usize, usize), i: usize, j: RunRecord) -> Result<()> {
        let j = check_record(header, j).map_err(|e| e.within(&format!("jobs[{i}]")).in_file(self.path))?;
        if j.index % n != k {
            return Err(
                self.inv(format!("jobs[{i}].index"), format!("job {} does not belong to shard {k}/{n}", j.index))
            );
        }
        (self.on_job)(i, j)
    }
}

/// The jobs of a part: each checked and handed on as it is parsed when the header and shard
/// came first (as sinew writes them), else kept to be checked at the end.
struct JobsSeed<'r, 'a> {
    reader: &'r mut PartReader<'a>,
    known: Option<(&'r StudyHeader, (usize, usize))>,
    later: &'r mut Vec<RunRecord>,
}

impl<'de> DeserializeSeed<'de> for JobsSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for JobsSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a list of run records")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<(), A::Error> {
        let mut i = 0;
        while let Some(j) = seq.next_element::<RunRecord>()? {
            match self.known {
                Some((header, shard)) => self.reader.job(header, shard, i, j).map_err(|e| self.reader.fail(e))?,
                None => self.later.push(j),
            }
            i += 1;
        }
        Ok(())
    }
}

impl<'de> Visitor<'de> for &mut PartReader<'_> {
    type Value = PartMeta;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a study part file")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> std::result::Result<PartMeta, A::Error> {
        const FIELDS: &[&str] = &["format", "shard", "wall_time_s", "header", "jobs"];
        let (mut shard, mut wall, mut header, mut format, mut jobs) = (None, None, None::<StudyHeader>, false, false);
        let mut later = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "format" => {
                    let f: String = map.next_value()?;
                    if f != PART_FORMAT {
                        let e = self.inv("format".into(), format!("expected `{PART_FORMAT}`, got `{f}`"));
                        return Err(self.fail(e));
                    }
                    format = true;
                }
                "shard" => {
                    let (k, n): (usize, usize) = map.next_value()?;
                    if n == 0 || k >= n {
                        let e = self.inv("shard".into(), format!("need [K, N] with 0 ≤ K < N, got [{k}, {n}]"));
                        return Err(self.fail(e));
                    }
                    shard = Some((k, n));
                }
                "wall_time_s" => wall = Some(map.next_value::<f64>()?),
                "header" => {
                    let h: StudyHeader = map.next_value()?;
                    check_header(&h).map_err(|e| self.fail(e.within("header").in_file(self.path)))?;
                    (self.on_header)(&h).map_err(|e| self.fail(e))?;
                    header = Some(h);
                }
                "jobs" => {
                    let known = header.as_ref().zip(shard);
                    map.next_value_seed(JobsSeed { reader: &mut *self, known, later: &mut later })?;
                    jobs = true;
                }
                other => return Err(A::Error::unknown_field(other, FIELDS)),
            }
        }
        let present = [(format, "format"), (shard.is_some(), "shard"), (wall.is_some(), "wall_time_s")];
        for (present, name) in present.into_iter().chain([(header.is_some(), "header"), (jobs, "jobs")]) {
            if !present {
                return Err(A::Error::missing_field(name));
            }
        }
        let (header, shard) = (header.expect("checked above"), shard.expect("checked above"));
        for (i, j) in later.into_iter().enumerate() {
            self.job(&header, shard, i, j).map_err(|e| self.fail(e))?;
        }
        Ok(PartMeta { shard, wall_time_s: wall.expect("checked above"), header })
    }
}

/// Read part file `path` one job at a time: `on_header` sees the checked header first, then
/// `on_job` each job (its position and the record, checked against the header and the
/// shard). Errors name the file and the field; memory holds one job at a time.
pub(crate) fn read_part_with(
    path: &Path,
    on_header: &mut dyn FnMut(&StudyHeader) -> Result<()>,
    on_job: &mut dyn FnMut(usize, RunRecord) -> Result<()>,
) -> Result<PartMeta> {
    let file = std::fs::File::open(path).map_err(|source| SinewError::Io {
        path: path.to_path_buf(),
        action: "read",
        source,
    })?;
    let mut de = serde_json::Deserializer::from_reader(std::io::BufReader::new(file));
    let mut reader = PartReader { path, on_header, on_job, error: RefCell::new(None) };
    let mut track = serde_path_to_error::Track::new();
    let parsed =
        serde::Deserializer::deserialize_map(serde_path_to_error::Deserializer::new(&mut de, &mut track), &mut reader);
    if let Some(e) = reader.error.take() {
        return Err(e);
    }
    let meta = parsed.map_err(|e| SinewError::Parse {
        path: path.to_path_buf(),
        field: track.path().to_string(),
        reason: e.to_string(),
    })?;
    crate::io::end_of_json(&mut de, path)?;
    Ok(meta)
}

/// The part file's JSON, its jobs read from a store one at a time.
struct PartJson<'a> {
    shard: (usize, usize),
    wall_time_s: f64,
    header: &'a StudyHeader,
    store: &'a dyn RecordStore,
    error: RefCell<Option<SinewError>>,
}

struct PartJobs<'a, 'b>(&'b PartJson<'a>);

impl Serialize for PartJobs<'_, '_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let p = self.0;
        let (k, n) = p.shard;
        let mut seq = s.serialize_seq(None)?;
        for i in (k..p.header.total_jobs).step_by(n) {
            match p.store.record(i) {
                Ok(Some(r)) => seq.serialize_element(&r)?,
                Ok(None) => {}
                Err(e) => {
                    let msg = e.to_string();
                    *p.error.borrow_mut() = Some(e);
                    return Err(S::Error::custom(msg));
                }
            }
        }
        seq.end()
    }
}

impl Serialize for PartJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("PartFile", 5)?;
        st.serialize_field("format", PART_FORMAT)?;
        st.serialize_field("shard", &self.shard)?;
        st.serialize_field("wall_time_s", &self.wall_time_s)?;
        st.serialize_field("header", self.header)?;
        st.serialize_field("jobs", &PartJobs(self))?;
        st.end()
    }
}

/// Write the part file of shard `shard` at `path` (atomically), its jobs read from `store`.
pub(crate) fn write_part(
    path: &Path,
    shard: (usize, usize),
    wall_time_s: f64,
    header: &StudyHeader,
    store: &dyn RecordStore,
) -> Result<()> {
    let part = PartJson { shard, wall_time_s, header, store, error: RefCell::new(None) };
    let written = crate::io::atomic::write_atomic_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &part).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    });
    match part.error.take() {
        Some(e) => Err(e),
        None => written,
    }
}

/// The part files named by `inputs` (folders are searched for `study-part-K-of-N.json`).
fn part_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let rd =
                std::fs::read_dir(p).map_err(|source| SinewError::Io { path: p.clone(), action: "read", source })?;
            let mut found: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("study-part-") && n.ends_with(".json") && n.contains("-of-"))
                })
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(SinewError::Invalid {
                    path: p.clone(),
                    field: ".".into(),
                    reason: "no partial results (study-part-K-of-N.json) in this folder".into(),
                });
            }
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err(SinewError::Invalid {
            path: PathBuf::from("<arguments>"),
            field: "parts".into(),
            reason: "name at least one folder or partial result".into(),
        });
    }
    Ok(files)
}

/// At most this many missing jobs are listed in an error (the count is always given).
const MISSING_LISTED: usize = 20;

/// `[i, j, …]` of the first [`MISSING_LISTED`] indices, with the number left out.
fn listed(missing: &[usize]) -> String {
    let shown: Vec<String> = missing.iter().take(MISSING_LISTED).map(|i| i.to_string()).collect();
    let more = missing.len().saturating_sub(MISSING_LISTED);
    if more == 0 {
        format!("[{}]", shown.join(", "))
    } else {
        format!("[{}, … and {more} more]", shown.join(", "))
    }
}

/// A merge in progress: checked records of one study, each job once, spilled to disk as they
/// come (memory: a few bytes per job).
pub(crate) struct Merger {
    header: StudyHeader,
    spill: SpillFile,
    /// Per job: the source it came from (`u32::MAX`: none yet).
    from: Vec<u32>,
}

impl Merger {
    /// A merge of the study `header` (checked by [`check_header`]).
    pub fn new(header: StudyHeader) -> Result<Merger> {
        let total = header.total_jobs;
        Ok(Merger { spill: SpillFile::new(total)?, from: vec![u32::MAX; total], header })
    }

    /// The study.
    pub fn header(&self) -> &StudyHeader {
        &self.header
    }

    /// Add record `r` (checked by [`check_record`]) from source `source`; `Err(other)` when
    /// the job came already, from source `other`.
    pub fn add(&mut self, source: u32, r: &RunRecord) -> Result<std::result::Result<(), u32>> {
        let i = r.index;
        if self.from[i] != u32::MAX {
            return Ok(Err(self.from[i]));
        }
        self.spill.push(r)?;
        self.from[i] = source;
        Ok(Ok(()))
    }

    /// The jobs no source gave.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.header.total_jobs).filter(|&i| !self.spill.has(i)).collect()
    }

    /// The report of the records added, read back from the spill file.
    pub fn finish(self, wall_time_s: f64) -> Result<StoredReport> {
        let summary = summarise(self.header, &self.spill, wall_time_s)?;
        Ok(StoredReport { summary, store: Box::new(self.spill) })
    }
}

/// Merge the partial results found in `inputs` (folders holding `study-part-K-of-N.json`
/// files, or such files) into the report of the full study. Errors when a part is damaged
/// (named by file and field), when the parts come from different studies (headers or
/// fingerprints differ) or when jobs are missing or duplicated. Muscles are matched by name.
pub fn merge_parts(inputs: &[PathBuf]) -> Result<StudyReport> {
    merge_parts_stored(inputs)?.into_report()
}

/// [`merge_parts`], the records left in a spill file (memory independent of the number of
/// jobs: each part is read one job at a time, and the report reads them back one at a time).
pub fn merge_parts_stored(inputs: &[PathBuf]) -> Result<StoredReport> {
    let files = part_files(inputs)?;
    // The first part's study, and which file it came from.
    let merger: RefCell<Option<(Merger, usize)>> = RefCell::new(None);
    let mut wall: f64 = 0.0;
    let mut shard_counts = Vec::new();
    for (fi, f) in files.iter().enumerate() {
        let inv = |field: &str, reason: String| SinewError::Invalid { path: f.clone(), field: field.into(), reason };
        let mut on_header = |h: &StudyHeader| -> Result<()> {
            let mut g = merger.borrow_mut();
            match &*g {
                Some((mg, first)) if mg.header() != h => Err(inv(
                    "header.fingerprint",
                    format!(
                        "part of a different study (`{}`, fingerprint {}) than {} (`{}`, fingerprint {})",
                        h.study,
                        h.fingerprint,
                        files[*first].display(),
                        mg.header().study,
                        mg.header().fingerprint
                    ),
                )),
                Some(_) => Ok(()),
                None => {
                    *g = Some((Merger::new(h.clone())?, fi));
                    Ok(())
                }
            }
        };
        let mut on_job = |k: usize, j: RunRecord| -> Result<()> {
            let mut g = merger.borrow_mut();
            let (mg, _) = g.as_mut().expect("the header comes before the jobs");
            match mg.add(fi as u32, &j)? {
                Ok(()) => Ok(()),
                Err(other) => Err(inv(
                    &format!("jobs[{k}]"),
                    format!(
                        "job {} (`{}` seed {}) is duplicated: also in {}",
                        j.index,
                        j.variant,
                        j.seed,
                        files[other as usize].display()
                    ),
                )),
            }
        };
        let meta = read_part_with(f, &mut on_header, &mut on_job)?;
        shard_counts.push(meta.shard.1);
        wall = wall.max(meta.wall_time_s);
    }
    let Some((merger, _)) = merger.into_inner() else {
        return Err(SinewError::Invalid {
            path: PathBuf::from("<arguments>"),
            field: "parts".into(),
            reason: "no partial results".into(),
        });
    };
    let missing = merger.missing();
    if !missing.is_empty() {
        let n = shard_counts[0];
        let shards: BTreeSet<usize> = missing.iter().map(|i| i % n).collect();
        let shards: Vec<String> = shards.iter().map(|k| format!("{k}/{n}")).collect();
        return Err(SinewError::Invalid {
            path: files[0].clone(),
            field: "jobs".into(),
            reason: format!(
                "{} of {} jobs are missing (indices {}): run shard(s) {} (0-based K/N) and merge again",
                missing.len(),
                merger.header().total_jobs,
                listed(&missing),
                shards.join(", ")
            ),
        });
    }
    merger.finish(wall)
}

/// Merge records gathered from workers (Python's `merge_records`), with the checks of
/// [`merge_parts`]: each record fits the study `header` (fingerprint, index, variant, seed,
/// muscles), no job comes twice and none is missing. Errors name `source` and the record
/// (`records[i]`, its position). `wall_time_s` is the report's (the caller's clock).
pub fn merge_records(
    header: StudyHeader,
    records: impl IntoIterator<Item = RunRecord>,
    source: &Path,
    wall_time_s: f64,
) -> Result<StoredReport> {
    let inv = |field: String, reason: String| SinewError::Invalid { path: source.to_path_buf(), field, reason };
    let mut merger = Merger::new(header)?;
    for (i, r) in records.into_iter().enumerate() {
        let r = check_record(merger.header(), r).map_err(|e| e.within(&format!("records[{i}]")).in_file(source))?;
        if let Err(other) = merger.add(i as u32, &r)? {
            return Err(inv(
                format!("records[{i}]"),
                format!("job {} (`{}` seed {}) is duplicated: also records[{other}]", r.index, r.variant, r.seed),
            ));
        }
    }
    let missing = merger.missing();
    if !missing.is_empty() {
        let h = merger.header();
        let ns = h.seeds.len();
        let named: Vec<String> = missing
            .iter()
            .take(MISSING_LISTED)
            .map(|&i| format!("{i} (`{}` seed {})", h.variants[i / ns].name, h.seeds[i % ns]))
            .collect();
        let more = missing.len().saturating_sub(MISSING_LISTED);
        return Err(inv(
            "records".into(),
            format!(
                "{} of {} jobs are missing: {}{}; run them and merge again",
                missing.len(),
                h.total_jobs,
                named.join(", "),
                if more > 0 { format!(" and {more} more") } else { String::new() }
            ),
        ));
    }
    merger.finish(wall_time_s)
}
