//! Writing result files safely: each file is written to a temporary sibling with a name unique
//! to this call (process id + a process-wide counter), flushed to disk and renamed into place.
//! An interrupted or failed write never leaves a half-written file over a good one, two runs
//! writing into the same folder never share a temporary file, and a failed write removes its
//! temporary file.

use crate::error::{Result, SinewError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Marker in the names of temporary files (`.<name>.tmp<pid>-<counter>`).
pub const TEMP_MARKER: &str = ".tmp";

/// Create `dir` (and parents).
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| SinewError::Io {
        path: dir.to_path_buf(),
        action: "create directory",
        source,
    })
}

/// A temporary name beside `path` that no other call, in this or another process, uses:
/// `.<file name>.tmp<pid>-<n>` with `n` from a process-wide counter.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(format!("{TEMP_MARKER}{}-{n}", std::process::id()));
    path.with_file_name(name)
}

/// Write `bytes` to `path` atomically: a new temporary sibling ([`temporary_sibling`]) is
/// written, synced to disk and renamed over `path`. On any failure the temporary file is
/// removed and `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// [`write_atomic`] of what `write` writes (buffered), for files too large to build in memory
/// first. An error of `write` leaves `path` as it was.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let tmp = temporary_sibling(path);
    let written = (|| -> std::io::Result<()> {
        let f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut w = std::io::BufWriter::new(f);
        write(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()
    })();
    if let Err(source) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(SinewError::Io { path: path.to_path_buf(), action: "write", source });
    }
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        SinewError::Io { path: path.to_path_buf(), action: "write", source }
    })
}

/// Write a value as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).expect("summaries serialise");
    write_atomic(path, (text + "\n").as_bytes())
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
