//! Where a study's records are: random access by job index to records held in memory, in a
//! `runs/` folder (one file per job) or in a spill file (a merge's records, read once from the
//! part files). Reports are built by reading records back one at a time, so that a study of
//! 10⁵ jobs aggregates and writes its report in memory independent of the number of jobs.

use super::aggregate::check_record;
use super::run::run_file_name_of;
use super::types::{RunRecord, StudyHeader};
use crate::error::{Result, SinewError};
use crate::io::parse_json;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::sync::Mutex;

/// Random access to the records of one study, by job index.
pub trait RecordStore: Sync {
    /// The record of job `index` (`None` when absent); an error when it cannot be read.
    fn record(&self, index: usize) -> Result<Option<RunRecord>>;
}

/// Records in memory, by job index.
#[derive(Clone, Debug, Default)]
pub(crate) struct MemoryRecords(pub Vec<Option<RunRecord>>);

impl MemoryRecords {
    /// `total` slots; each record goes to its index (out-of-range indices are dropped; of two
    /// with one index the later wins).
    pub fn place(total: usize, records: impl IntoIterator<Item = RunRecord>) -> Self {
        let mut slots = vec![None; total];
        for r in records {
            if r.index < total {
                let i = r.index;
                slots[i] = Some(r);
            }
        }
        MemoryRecords(slots)
    }
}

impl RecordStore for MemoryRecords {
    fn record(&self, index: usize) -> Result<Option<RunRecord>> {
        Ok(self.0.get(index).cloned().flatten())
    }
}

/// Records sorted by job index (a report's `runs`), searched by index.
pub(crate) struct SortedRecords<'a>(pub &'a [RunRecord]);

impl RecordStore for SortedRecords<'_> {
    fn record(&self, index: usize) -> Result<Option<RunRecord>> {
        Ok(self.0.binary_search_by_key(&index, |r| r.index).ok().map(|k| self.0[k].clone()))
    }
}

/// The `runs/` folder of a study run: one file per job ([`super::run_file_name`]), read and
/// checked against the header on every access; optionally only one shard's jobs.
pub(crate) struct RunsDir {
    /// The folder (`DIR/runs`).
    pub dir: PathBuf,
    /// The study's header (names the files, checks the records).
    pub header: StudyHeader,
    /// Only the jobs of shard `(K, N)`.
    pub shard: Option<(usize, usize)>,
}

impl RunsDir {
    /// The file of job `index`.
    pub fn path(&self, index: usize) -> PathBuf {
        let ns = self.header.seeds.len();
        let variant = &self.header.variants[index / ns].name;
        self.dir.join(run_file_name_of(index, variant, self.header.seeds[index % ns]))
    }
}

impl RecordStore for RunsDir {
    fn record(&self, index: usize) -> Result<Option<RunRecord>> {
        if index >= self.header.total_jobs || self.shard.is_some_and(|(k, n)| index % n != k) {
            return Ok(None);
        }
        let path = self.path(index);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(SinewError::Io { path, action: "read", source }),
        };
        let rec: RunRecord = parse_json(&text, &path)?;
        check_record(&self.header, rec).map(Some).map_err(|e| e.in_file(&path))
    }
}

/// Records spilled to a temporary file as they are read (each job's canonical JSON text),
/// with their offsets: a merge reads every part once and then has random access by index.
/// The file is removed when the store is dropped.
pub(crate) struct SpillFile {
    path: PathBuf,
    file: Mutex<std::fs::File>,
    /// Per job: (offset, length) of its text.
    at: Vec<Option<(u64, u32)>>,
    end: u64,
}

impl SpillFile {
    /// A new spill file for `total` jobs in the system's temporary folder.
    pub fn new(total: usize) -> Result<SpillFile> {
        let path = crate::io::atomic::temporary_sibling(&std::env::temp_dir().join("sinew-merge-records"));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|source| SinewError::Io { path: path.clone(), action: "create", source })?;
        Ok(SpillFile { path, file: Mutex::new(file), at: vec![None; total], end: 0 })
    }

    /// Whether job `index` has a record.
    pub fn has(&self, index: usize) -> bool {
        self.at.get(index).is_some_and(|a| a.is_some())
    }

    /// Append the record of job `r.index` (`index < total`).
    pub fn push(&mut self, r: &RunRecord) -> Result<()> {
        let text = serde_json::to_vec(r).expect("run records serialise");
        let io = |source| SinewError::Io { path: self.path.clone(), action: "write", source };
        let mut f = self.file.lock().unwrap_or_else(|e| e.into_inner());
        f.seek(SeekFrom::Start(self.end)).map_err(io)?;
        f.write_all(&text).map_err(io)?;
        drop(f);
        self.at[r.index] = Some((self.end, text.len() as u32));
        self.end += text.len() as u64;
        Ok(())
    }
}

impl RecordStore for SpillFile {
    fn record(&self, index: usize) -> Result<Option<RunRecord>> {
        let Some(Some((offset, len))) = self.at.get(index).copied() else { return Ok(None) };
        let mut buf = vec![0u8; len as usize];
        let io = |source| SinewError::Io { path: self.path.clone(), action: "read", source };
        {
            let mut f = self.file.lock().unwrap_or_else(|e| e.into_inner());
            f.seek(SeekFrom::Start(offset)).map_err(io)?;
            f.read_exact(&mut buf).map_err(io)?;
        }
        let rec: RunRecord = serde_json::from_slice(&buf).map_err(|e| SinewError::Parse {
            path: self.path.clone(),
            field: format!("job {index}"),
            reason: e.to_string(),
        })?;
        Ok(Some(rec))
    }
}

impl Drop for SpillFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
