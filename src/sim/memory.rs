//! Memory for a run kept in memory ([`super::TraceRecorder`]): what its records take, what
//! the machine has, and the refusal when the first exceeds the second, so that a long run is
//! a clear error before it starts instead of an abort (or the out-of-memory killer) hours in.

use crate::error::SinewError;
use crate::sim::StepRecord;

/// Heap bytes an allocator spends on one allocation besides its size (glibc's chunk header
/// and alignment, rounded up).
const ALLOCATION_OVERHEAD_BYTES: usize = 16;

/// Bytes one in-memory record of a run takes: the struct, its nine vectors (three of `n`
/// coordinates, five of `m` muscles with static optimisation's activations, the load columns)
/// and their allocations.
pub(crate) fn record_bytes(n: usize, m: usize, load_columns: usize) -> usize {
    std::mem::size_of::<StepRecord>() + 8 * (3 * n + 5 * m + load_columns) + 9 * ALLOCATION_OVERHEAD_BYTES
}

/// Bytes this process may still allocate: the smaller of the system's available memory
/// (`MemAvailable` of `/proc/meminfo`, plus free swap) and the room left under a cgroup v2
/// limit (`memory.max` − `memory.current`). `None` when neither can be read (not Linux).
pub fn available_bytes() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().map(|text| {
        let field = |name: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(name))
                .and_then(|rest| rest.split_whitespace().next())
                .and_then(|kb| kb.parse::<u64>().ok())
                .map_or(0, |kb| kb.saturating_mul(1024))
        };
        field("MemAvailable:").saturating_add(field("SwapFree:"))
    });
    let read = |p: &str| std::fs::read_to_string(p).ok().and_then(|s| s.trim().parse::<u64>().ok());
    let cgroup = match (read("/sys/fs/cgroup/memory.max"), read("/sys/fs/cgroup/memory.current")) {
        (Some(max), Some(current)) => Some(max.saturating_sub(current)),
        _ => None,
    };
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// The share of the available memory one run kept in memory may take: the rest stays for the
/// caller (a Python session holds more than this run) and for the machine's other work.
pub const AVAILABLE_SHARE: f64 = 0.5;

/// Refuse a run of `records` records of `per_record` bytes each when they need more than
/// [`AVAILABLE_SHARE`] of the memory available ([`available_bytes`]); `Ok` when the memory
/// cannot be known.
pub(crate) fn check_in_memory_run(problem: &str, records: usize, per_record: usize) -> Result<(), SinewError> {
    let need = (records as u64).saturating_mul(per_record as u64);
    let Some(have) = available_bytes() else { return Ok(()) };
    if need as f64 <= AVAILABLE_SHARE * have as f64 {
        return Ok(());
    }
    Err(SinewError::OutOfMemory {
        context: format!("{problem}: a run kept in memory"),
        reason: format!(
            "its {records} records need about {} ({per_record} bytes each), more than half of the {} available: shorten the run or enlarge the step (t_end, dt), or run it from the command line, which streams its records to files",
            gigabytes(need),
            gigabytes(have)
        ),
    })
}

/// `bytes` for a message, in GB (10⁹ bytes).
pub(crate) fn gigabytes(bytes: u64) -> String {
    format!("{:.2} GB", bytes as f64 / 1e9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_larger_than_memory_is_refused_and_a_small_one_is_not() {
        assert!(check_in_memory_run("p", 10, 1000).is_ok());
        if available_bytes().is_some() {
            let e = check_in_memory_run("p", usize::MAX / 2, 1200).unwrap_err();
            assert!(matches!(e, SinewError::OutOfMemory { .. }));
            assert!(e.to_string().contains("records need about"), "{e}");
        }
        assert!(record_bytes(3, 8, 0) > std::mem::size_of::<StepRecord>() + 8 * (9 + 32));
    }
}
