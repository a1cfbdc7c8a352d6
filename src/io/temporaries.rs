//! The temporary files of atomic writes ([`super::atomic`]): named, tracked while they live,
//! removed when the process is stopped by a signal, and swept when a later run finds them
//! left behind by a process that died.
//!
//! * **Names.** `.<file name>.tmp<pid>-<n>` beside the target, `n` from a process-wide
//!   counter: no two calls, in this or another process, share one.
//! * **Live temporaries.** Each one is registered (`LiveTemporary`) from just before it is
//!   created until it is renamed into place or removed. The registry is a fixed table of
//!   slots with the paths stored inline, so that a signal handler can walk it without
//!   allocating or locking (`remove_live_temporaries` is async-signal-safe).
//! * **Signals.** [`remove_temporaries_on_signal`] installs handlers for SIGINT, SIGTERM and
//!   SIGHUP that remove every live temporary and then let the signal take its default course
//!   (the process ends with the signal's status, 130 for Ctrl-C).
//! * **Leftovers.** A process killed outright (SIGKILL, a power cut) leaves its temporaries.
//!   `sweep_stale_temporaries` removes those in a folder whose writer is gone: the process
//!   id in the name is not alive on this machine *and* nobody holds the file's lock (a writer
//!   holds an advisory lock on its temporary until it is renamed, which also protects the
//!   temporaries of a live writer on another machine sharing the folder).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};

/// Marker in the names of temporary files (`.<name>.tmp<pid>-<counter>`).
pub const TEMP_MARKER: &str = ".tmp";

/// A temporary name beside `path` that no other call, in this or another process, uses:
/// `.<file name>.tmp<pid>-<n>` with `n` from a process-wide counter.
pub(crate) fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(format!("{TEMP_MARKER}{}-{n}", std::process::id()));
    path.with_file_name(name)
}

/// The process id in a temporary's file name (`.<name>.tmp<pid>-<n>`), if it is one.
pub(crate) fn temporary_owner(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?;
    let (_, tail) = rest.rsplit_once(TEMP_MARKER)?;
    let (pid, n) = tail.split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !(digits(pid) && digits(n)) {
        return None;
    }
    pid.parse().ok()
}

/// Slots of the live-temporary table (more live temporaries at once are not registered; the
/// sweep of a later run still finds them).
const SLOTS: usize = 64;
/// Longest path kept in a slot (bytes, with the terminating NUL).
const PATH_BYTES: usize = 4096;

const FREE: u8 = 0;
const WRITING: u8 = 1;
const LIVE: u8 = 2;
const REMOVING: u8 = 3;

/// One entry of the live-temporary table: a state and a NUL-terminated path. The path is
/// written only by the thread that moved the state from `FREE` to `WRITING`, and read only
/// while the state is `LIVE` or `REMOVING`.
struct Slot {
    state: AtomicU8,
    path: std::cell::UnsafeCell<[u8; PATH_BYTES]>,
}

// SAFETY: the path buffer is handed between threads by the state's acquire/release
// transitions described on `Slot`.
unsafe impl Sync for Slot {}

static TABLE: [Slot; SLOTS] =
    [const { Slot { state: AtomicU8::new(FREE), path: std::cell::UnsafeCell::new([0; PATH_BYTES]) } }; SLOTS];

/// A registered temporary: removed by [`remove_live_temporaries`] (a signal) while this lives;
/// dropping it unregisters the path (after the file was renamed into place or removed).
#[derive(Debug)]
pub(crate) struct LiveTemporary {
    slot: Option<usize>,
}

impl LiveTemporary {
    /// Register `path` (before creating the file).
    pub(crate) fn register(path: &Path) -> LiveTemporary {
        let Some(bytes) = sys::path_bytes(path) else { return LiveTemporary { slot: None } };
        if bytes.len() >= PATH_BYTES || bytes.contains(&0) {
            return LiveTemporary { slot: None };
        }
        for (i, s) in TABLE.iter().enumerate() {
            if s.state.compare_exchange(FREE, WRITING, Ordering::Acquire, Ordering::Relaxed).is_ok() {
                // SAFETY: this thread owns the slot while it is WRITING.
                let buf = unsafe { &mut *s.path.get() };
                buf[..bytes.len()].copy_from_slice(bytes);
                buf[bytes.len()] = 0;
                s.state.store(LIVE, Ordering::Release);
                return LiveTemporary { slot: Some(i) };
            }
        }
        LiveTemporary { slot: None }
    }
}

impl Drop for LiveTemporary {
    fn drop(&mut self) {
        if let Some(i) = self.slot {
            // A failed exchange means a signal handler is removing it: the process is ending.
            let _ = TABLE[i].state.compare_exchange(LIVE, FREE, Ordering::AcqRel, Ordering::Relaxed);
        }
    }
}

/// Remove every registered temporary (async-signal-safe: no allocation, no lock; `unlink`
/// only). Returns how many were removed.
pub(crate) fn remove_live_temporaries() -> usize {
    remove_live_under(b"")
}

/// [`remove_live_temporaries`] for the paths that start with `prefix`.
fn remove_live_under(prefix: &[u8]) -> usize {
    let mut removed = 0;
    for s in &TABLE {
        // SAFETY (both reads): a LIVE slot holds a NUL-terminated path that nobody writes
        // while it is LIVE or REMOVING.
        if s.state.load(Ordering::Acquire) != LIVE || !unsafe { (*s.path.get()).starts_with(prefix) } {
            continue;
        }
        if s.state.compare_exchange(LIVE, REMOVING, Ordering::AcqRel, Ordering::Relaxed).is_ok() {
            removed += usize::from(sys::unlink(unsafe { &*s.path.get() }));
        }
    }
    removed
}

/// Install handlers for SIGINT, SIGTERM and SIGHUP that remove every live temporary before
/// the signal ends the process (for a program that writes outputs; the library never calls
/// it). A signal that is ignored (e.g. SIGHUP under `nohup`) stays ignored.
pub fn remove_temporaries_on_signal() {
    sys::install_handlers();
}

/// Take the advisory lock a writer holds on its temporary (`flock`, exclusive); `false` when
/// another open file holds it. Writers call it on their new temporary; the sweep on a
/// candidate.
pub(crate) fn try_lock(file: &std::fs::File) -> bool {
    sys::try_lock(file)
}

/// The operating-system calls (POSIX; elsewhere nothing is registered, no handler is
/// installed and nothing is swept).
#[cfg(unix)]
mod sys {
    use std::path::Path;

    pub(crate) fn path_bytes(path: &Path) -> Option<&[u8]> {
        use std::os::unix::ffi::OsStrExt;
        Some(path.as_os_str().as_bytes())
    }

    /// `unlink` of a NUL-terminated path; whether it removed a file.
    pub(crate) fn unlink(path: &[u8]) -> bool {
        // SAFETY: `path` is NUL-terminated (the slot invariant).
        unsafe { libc::unlink(path.as_ptr().cast()) == 0 }
    }

    extern "C" fn on_signal(sig: libc::c_int) {
        super::remove_live_temporaries();
        // SAFETY: `signal` and `raise` are async-signal-safe; with the default disposition
        // back in place the signal ends the process as it would have without this handler.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
    }

    pub(crate) fn install_handlers() {
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // SAFETY: installing a handler that only calls async-signal-safe functions.
            unsafe {
                let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                let old = libc::signal(sig, handler);
                if old == libc::SIG_IGN {
                    libc::signal(sig, libc::SIG_IGN);
                }
            }
        }
    }

    /// Whether process `pid` is alive on this machine (`kill(pid, 0)`: it exists, or exists
    /// and belongs to someone else).
    pub(crate) fn process_alive(pid: u32) -> bool {
        let Ok(pid) = libc::pid_t::try_from(pid) else { return false };
        if pid <= 0 {
            return false;
        }
        // SAFETY: signal 0 checks for the process without sending anything.
        let rc = unsafe { libc::kill(pid, 0) };
        rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }

    pub(crate) fn try_lock(file: &std::fs::File) -> bool {
        use std::os::fd::AsRawFd;
        // SAFETY: flock on a file descriptor we own.
        unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) == 0 }
    }
}

#[cfg(not(unix))]
mod sys {
    use std::path::Path;
    pub(crate) fn path_bytes(_: &Path) -> Option<&[u8]> {
        None
    }
    pub(crate) fn unlink(_: &[u8]) -> bool {
        false
    }
    pub(crate) fn install_handlers() {}
    pub(crate) fn process_alive(_: u32) -> bool {
        true
    }
    pub(crate) fn try_lock(_: &std::fs::File) -> bool {
        true
    }
}

/// Remove the temporaries in `dir` left by processes that are gone (see the module docs):
/// the name's process id is not alive here and the file's lock is free. Errors are ignored
/// (a folder that cannot be read has nothing to sweep); returns the files removed.
pub(crate) fn sweep_stale_temporaries(dir: &Path) -> Vec<PathBuf> {
    let own = std::process::id();
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return removed };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(temporary_owner) else { continue };
        if pid == own || sys::process_alive(pid) || !e.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        let path = e.path();
        let Ok(f) = std::fs::OpenOptions::new().read(true).open(&path) else { continue };
        if try_lock(&f) && std::fs::remove_file(&path).is_ok() {
            removed.push(path);
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owner_is_read_from_temporary_names_only() {
        assert_eq!(temporary_owner(".trajectory.csv.tmp1234-0"), Some(1234));
        assert_eq!(temporary_owner(".a.tmp.b.tmp77-12"), Some(77));
        assert_eq!(temporary_owner("trajectory.csv.tmp1234-0"), None);
        assert_eq!(temporary_owner(".notes.tmp"), None);
        assert_eq!(temporary_owner(".x.tmp12-"), None);
        assert_eq!(temporary_owner(".x.tmp1a-2"), None);
        let t = temporary_sibling(Path::new("/d/out.sto"));
        assert_eq!(temporary_owner(t.file_name().unwrap().to_str().unwrap()), Some(std::process::id()));
    }

    #[test]
    fn registered_temporaries_are_removed_and_unregistered_ones_kept() {
        let d = std::env::temp_dir().join(format!("sinew-live-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let (a, b) = (d.join(".a.tmp1-0"), d.join(".b.tmp1-1"));
        let ga = LiveTemporary::register(&a);
        std::fs::write(&a, b"a").unwrap();
        let gb = LiveTemporary::register(&b);
        std::fs::write(&b, b"b").unwrap();
        drop(gb);
        // (Only this test's folder: other tests of this process write temporaries too.)
        use std::os::unix::ffi::OsStrExt;
        assert_eq!(remove_live_under(d.as_os_str().as_bytes()), 1);
        assert!(!a.exists());
        assert!(b.exists(), "an unregistered temporary is not touched");
        drop(ga);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
