//! The one error type of the library. Every variant names the file (when there is one), the
//! field path inside it and the reason, so a user can fix the input without reading code.

use std::path::PathBuf;

/// Errors raised at the boundary (problem and study files, CLI arguments, infeasible setups).
/// Per-evaluation solver trouble is *not* an error: it is recorded as data (see
/// [`crate::resolver::ResolveStatus`]).
#[derive(Debug, thiserror::Error)]
pub enum SinewError {
    /// The file could not be read or written.
    #[error("{path}: cannot {action}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// "read", "write", ...
        action: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid JSON or does not match the schema (unknown field, wrong type).
    #[error("{path}: field `{field}`: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Field path inside the file, e.g. `muscles[2].f_max` (`.` for the top level).
        field: String,
        /// What is wrong, with line and column when known.
        reason: String,
    },
    /// The file parsed but a value is not acceptable (NaN, negative mass, unknown name, ...).
    #[error("{path}: field `{field}`: {reason}")]
    Invalid {
        /// The file (or `<memory>` for problems built in code).
        path: PathBuf,
        /// Field path, e.g. `bodies[0].inertia`.
        field: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The request cannot be carried out with this model (e.g. the initial posture cannot be
    /// held within the muscle limits).
    #[error("{context}: {reason}")]
    Infeasible {
        /// What was being attempted (and for which problem).
        context: String,
        /// Why it failed, with the numbers.
        reason: String,
    },
}

/// Result alias.
pub type Result<T> = std::result::Result<T, SinewError>;
