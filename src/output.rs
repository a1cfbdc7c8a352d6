//! Writing result files safely: each file is written to a temporary sibling and renamed into
//! place, so an interrupted or failed run never leaves a half-written file over a good one.

use crate::error::{Result, SinewError};
use std::path::{Path, PathBuf};

/// Create `dir` (and parents).
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| SinewError::Io {
        path: dir.to_path_buf(),
        action: "create directory",
        source,
    })
}

/// A temporary name beside `path`, unique within the process and across processes
/// (`.<name>.tmp<pid>-<counter>`).
pub fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(format!(".tmp{}-{k}", std::process::id()));
    path.with_file_name(name)
}

/// Write `bytes` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp: PathBuf = {
        let mut name = path.file_name().map(|s| s.to_os_string()).unwrap_or_default();
        name.push(format!(".tmp{}", std::process::id()));
        path.with_file_name(name)
    };
    std::fs::write(&tmp, bytes).map_err(|source| SinewError::Io { path: tmp.clone(), action: "write", source })?;
    std::fs::rename(&tmp, path).map_err(|source| SinewError::Io { path: path.to_path_buf(), action: "write", source })
}

/// Write a value as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).expect("summaries serialise");
    write_atomic(path, (text + "\n").as_bytes())
}
