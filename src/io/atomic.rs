//! Writing result files safely, one writer for every command and format (`AtomicFile`,
//! [`write_atomic`]).
//!
//! * **Regular files** (existing or not) are written to a temporary sibling with a name
//!   unique to this call (`temporary_sibling`), flushed to disk and renamed into place. An
//!   interrupted or failed write never leaves a half-written file over a good one, two runs
//!   writing into the same folder never share a temporary file, and a failed write removes
//!   its temporary file; so does a signal ([`super::temporaries`]).
//! * **Symbolic links** are followed: the file they point at is replaced (beside it, so the
//!   rename stays on its file system) and the link stays a link.
//! * **Anything else** — a FIFO, a character or block device such as `/dev/stdout` or
//!   `/dev/null`, a socket — is written through, in place, as a shell's `>` would: it is
//!   never replaced by a regular file.
//! * **Flushing.** The flush to disk (`fsync`) comes before the rename, so that even after a
//!   power cut a file is either the old one or the whole new one. A program that writes
//!   several files and then exits can take the flushes off its critical path with
//!   [`defer_flushes`]: each file's flush and rename then run on a thread of their own while
//!   the program goes on (the flushes overlap, and a file system commits concurrent flushes
//!   together), and [`DeferredFlushes::finish`] waits for all of them.
//! * **Early flushes.** Under [`defer_flushes`], a file written in many pieces (a table
//!   streamed during a run) is also flushed to disk while it grows: every
//!   [`EARLY_FLUSH_BYTES`] written, a thread of its own flushes what is there so far (one such
//!   flush at a time per file). The flush before the rename then has only the rest to write:
//!   on a virtual disk whose flush costs ~2 ms per MB, the run's computation hides most of it.
//!   The early flushes are extra; the flush before the rename is always made.

use crate::error::{Result, SinewError};
pub(crate) use crate::io::temporaries::temporary_sibling;
pub use crate::io::temporaries::TEMP_MARKER;
use crate::io::temporaries::{sweep_stale_temporaries, try_lock, LiveTemporary};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// Symbolic links followed from an output path before giving up (Linux's `MAXSYMLINKS`).
const MAX_SYMLINKS: usize = 40;

/// Bytes (256 KiB) written to a file under [`defer_flushes`] between two of its early
/// flushes (see the module docs).
pub const EARLY_FLUSH_BYTES: u64 = 1 << 18;

/// Create `dir` (and parents), and remove the temporaries that dead processes left in it
/// (`sweep_stale_temporaries`): every command calls this for its output folder before it
/// writes there.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| SinewError::Io {
        path: dir.to_path_buf(),
        action: "create directory",
        source,
    })?;
    sweep_stale_temporaries(dir);
    Ok(())
}

/// Where a write to a path lands.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Destination {
    /// A regular file, existing or not, at this path (symbolic links followed): replaced
    /// atomically through a temporary sibling.
    File(PathBuf),
    /// A file that is not a regular file (FIFO, device, socket; symbolic links followed):
    /// written through in place.
    Special(PathBuf),
}

/// The destination of a write to `path`: symbolic links followed (relative ones from the
/// link's folder, at most 40); a missing path or a dangling link's target is a
/// new regular file; a folder counts as a regular file (replacing it then fails).
pub(crate) fn destination(path: &Path) -> std::io::Result<Destination> {
    let mut p = path.to_path_buf();
    for _ in 0..=MAX_SYMLINKS {
        let md = match std::fs::symlink_metadata(&p) {
            Ok(md) => md,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Destination::File(p)),
            Err(e) => return Err(e),
        };
        let t = md.file_type();
        if t.is_symlink() {
            let link = std::fs::read_link(&p)?;
            p = match p.parent() {
                Some(parent) if link.is_relative() => parent.join(link),
                _ => link,
            };
        } else if t.is_file() || t.is_dir() {
            return Ok(Destination::File(p));
        } else {
            return Ok(Destination::Special(p));
        }
    }
    Err(std::io::Error::other(format!("more than {MAX_SYMLINKS} levels of symbolic links")))
}

/// One output being written: a temporary beside the destination, renamed into place by
/// [`AtomicFile::commit`] (or the special file itself, written through). Dropped without
/// commit, it removes its temporary and leaves the destination as it was.
#[derive(Debug)]
pub(crate) struct AtomicFile {
    /// The path as given (named in errors).
    path: PathBuf,
    /// Where the bytes go: the file written (the temporary, or the special file).
    file: Option<File>,
    /// For a regular destination: the temporary, its registration and the destination.
    replace: Option<Replace>,
    /// Bytes written so far, and at the start of the running or last early flush.
    written: u64,
    flushed_at: u64,
    /// The running early flush, if any (see the module docs).
    early: Option<std::thread::JoinHandle<()>>,
}

#[derive(Debug)]
struct Replace {
    tmp: PathBuf,
    live: LiveTemporary,
    target: PathBuf,
}

impl AtomicFile {
    /// Start writing `path` (see the module docs for where the bytes go).
    pub fn create(path: &Path) -> Result<AtomicFile> {
        let io = |source| SinewError::Io { path: path.to_path_buf(), action: "write", source };
        match destination(path).map_err(io)? {
            Destination::Special(target) => {
                let file = std::fs::OpenOptions::new().write(true).open(&target).map_err(io)?;
                Ok(AtomicFile {
                    path: path.to_path_buf(),
                    file: Some(file),
                    replace: None,
                    written: 0,
                    flushed_at: 0,
                    early: None,
                })
            }
            Destination::File(target) => {
                let tmp = temporary_sibling(&target);
                let live = LiveTemporary::register(&tmp);
                let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(io)?;
                // The lock tells a sweep in another process that this temporary is in use.
                try_lock(&file);
                Ok(AtomicFile {
                    path: path.to_path_buf(),
                    file: Some(file),
                    replace: Some(Replace { tmp, live, target }),
                    written: 0,
                    flushed_at: 0,
                    early: None,
                })
            }
        }
    }

    /// The temporary being written (`None` for a special file, written in place).
    pub fn temporary(&self) -> Option<&Path> {
        self.replace.as_ref().map(|r| r.tmp.as_path())
    }

    /// Put the file in place: flush it to disk and rename the temporary over the destination
    /// (on a thread of its own under [`defer_flushes`]; the error, if any, then comes from
    /// [`DeferredFlushes::finish`]). A special file has nothing more to do.
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("an AtomicFile is committed once");
        let Some(Replace { tmp, live, target }) = self.replace.take() else { return Ok(()) };
        let path = self.path.clone();
        let early = self.early.take();
        let job = move || {
            // The early flush's outcome does not matter: this flush covers the whole file.
            if let Some(e) = early {
                let _ = e.join();
            }
            let done = file.sync_all().and_then(|()| std::fs::rename(&tmp, &target));
            drop(file);
            if done.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            drop(live);
            done.map_err(|source| SinewError::Io { path, action: "write", source })
        };
        defer_or_run(job)
    }
}

impl AtomicFile {
    /// After `n` more bytes were written: start an early flush of the temporary when
    /// [`EARLY_FLUSH_BYTES`] were written since the last one began, flushes are deferred and
    /// no early flush of this file is running (see the module docs).
    fn wrote(&mut self, n: usize) {
        self.written += n as u64;
        if self.written - self.flushed_at < EARLY_FLUSH_BYTES || self.replace.is_none() || !flushes_deferred() {
            return;
        }
        if self.early.as_ref().is_some_and(|e| !e.is_finished()) {
            return;
        }
        let Some(Ok(file)) = self.file.as_ref().map(File::try_clone) else { return };
        self.flushed_at = self.written;
        // The previous early flush is done; without a thread, no early flush.
        self.early =
            std::thread::Builder::new().name("sinew-early-flush".into()).spawn(move || drop(file.sync_data())).ok();
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.as_mut().expect("an AtomicFile is written before its commit").write(buf)?;
        self.wrote(n);
        Ok(n)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.file.as_mut().expect("an AtomicFile is written before its commit").write_all(buf)?;
        self.wrote(buf.len());
        Ok(())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().map_or(Ok(()), |f| f.flush())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        drop(self.file.take());
        if let Some(e) = self.early.take() {
            let _ = e.join();
        }
        if let Some(r) = self.replace.take() {
            let _ = std::fs::remove_file(&r.tmp);
        }
    }
}

/// Write `bytes` to `path` through one `AtomicFile`: a regular file is replaced atomically
/// (its temporary written, flushed and renamed over it); on any failure the temporary is
/// removed and `path` is left as it was. A FIFO or device is written through.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// [`write_atomic`] of what `write` writes (buffered), for files too large to build in memory
/// first. An error of `write` leaves `path` as it was.
pub(crate) fn write_atomic_with(path: &Path, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let f = AtomicFile::create(path)?;
    let mut w = std::io::BufWriter::new(f);
    if let Err(e) = write(&mut w).and_then(|()| w.flush()) {
        // Dropping the file removes its temporary.
        return Err(SinewError::Io { path: path.to_path_buf(), action: "write", source: e });
    }
    let f = w.into_inner().map_err(|e| SinewError::Io {
        path: path.to_path_buf(),
        action: "write",
        source: e.into_error(),
    })?;
    f.commit()
}

/// Write a value as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).expect("summaries serialise");
    write_atomic(path, (text + "\n").as_bytes())
}

type FlushJob = std::thread::JoinHandle<Result<()>>;

/// The flushes running under [`defer_flushes`] (`None` when flushes are not deferred).
static DEFERRED: Mutex<Option<Vec<FlushJob>>> = Mutex::new(None);

/// Whether [`defer_flushes`] is on.
fn flushes_deferred() -> bool {
    DEFERRED.lock().unwrap_or_else(|e| e.into_inner()).is_some()
}

fn defer_or_run(job: impl FnOnce() -> Result<()> + Send + 'static) -> Result<()> {
    let mut pending = DEFERRED.lock().unwrap_or_else(|e| e.into_inner());
    let Some(list) = pending.as_mut() else {
        drop(pending);
        return job();
    };
    // `job` is kept when no thread can be made, and then run here.
    let slot = std::sync::Arc::new(Mutex::new(Some(job)));
    let theirs = slot.clone();
    let spawned = std::thread::Builder::new().name("sinew-flush".into()).spawn(move || {
        let job = theirs.lock().unwrap_or_else(|e| e.into_inner()).take();
        job.map_or(Ok(()), |j| j())
    });
    match spawned {
        Ok(handle) => {
            list.push(handle);
            Ok(())
        }
        Err(_) => {
            drop(pending);
            let job = slot.lock().unwrap_or_else(|e| e.into_inner()).take();
            job.map_or(Ok(()), |j| j())
        }
    }
}

/// From now on, `AtomicFile::commit` (and so [`write_atomic`]) hands each regular file's
/// flush and rename to a thread of its own and returns at once; the file appears when its
/// flush is done. For a program that writes its outputs and exits: it calls
/// [`DeferredFlushes::finish`] before it reports success (dropping the guard waits too), and
/// may wait earlier with [`wait_for_flushes`]. Process-wide; a library never calls it.
pub fn defer_flushes() -> DeferredFlushes {
    DEFERRED.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert_with(Vec::new);
    DeferredFlushes(())
}

/// Wait for the flushes handed off so far under [`defer_flushes`] (deferral stays on; without
/// it there is nothing to wait for). Returns the seconds waited, or the first error.
pub fn wait_for_flushes() -> Result<f64> {
    let clock = Instant::now();
    let jobs = std::mem::take(DEFERRED.lock().unwrap_or_else(|e| e.into_inner()).as_mut().unwrap_or(&mut Vec::new()));
    let mut first = Ok(());
    for j in jobs {
        let r = j.join().unwrap_or_else(|_| {
            Err(SinewError::Infeasible { context: "writing outputs".into(), reason: "a flush thread panicked".into() })
        });
        if first.is_ok() {
            first = r;
        }
    }
    first.map(|()| clock.elapsed().as_secs_f64())
}

/// The guard of [`defer_flushes`].
#[derive(Debug)]
pub struct DeferredFlushes(());

impl DeferredFlushes {
    /// Wait for every flush and end the deferral; the first error, if any.
    pub fn finish(self) -> Result<()> {
        let r = wait_for_flushes().map(|_| ());
        *DEFERRED.lock().unwrap_or_else(|e| e.into_inner()) = None;
        r
    }
}

impl Drop for DeferredFlushes {
    fn drop(&mut self) {
        let _ = wait_for_flushes();
        *DEFERRED.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sinew-output-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(TEMP_MARKER))
            .collect()
    }

    #[test]
    fn temp_names_are_unique_per_call() {
        let p = Path::new("/x/out.png");
        assert_ne!(temporary_sibling(p), temporary_sibling(p));
    }

    #[test]
    fn write_atomic_replaces_and_leaves_no_temp_file() {
        let d = scratch("replace");
        let f = d.join("a.txt");
        write_atomic(&f, b"one").unwrap();
        write_atomic(&f, b"two").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"two");
        assert!(leftovers(&d).is_empty());
    }

    #[test]
    fn failed_write_removes_its_temp_file_and_keeps_the_old_file() {
        let d = scratch("fail");
        // Renaming a file over a non-empty directory fails after the temporary file is written.
        let target = d.join("busy");
        std::fs::create_dir_all(target.join("inside")).unwrap();
        assert!(write_atomic(&target, b"data").is_err());
        assert!(leftovers(&d).is_empty(), "{:?}", leftovers(&d));
        // A missing folder fails before anything is written.
        assert!(write_atomic(&d.join("missing").join("f.txt"), b"x").is_err());
    }

    #[test]
    fn concurrent_writers_never_share_a_temp_file() {
        let d = scratch("threads");
        let f = d.join("shared.bin");
        std::thread::scope(|s| {
            for k in 0..8u8 {
                let f = &f;
                s.spawn(move || {
                    for _ in 0..5 {
                        write_atomic(f, &vec![k; 100_000]).unwrap();
                    }
                });
            }
        });
        let bytes = std::fs::read(&f).unwrap();
        assert_eq!(bytes.len(), 100_000);
        assert!(bytes.iter().all(|&b| b == bytes[0]), "one writer's content, whole");
        assert!(leftovers(&d).is_empty());
    }
}
