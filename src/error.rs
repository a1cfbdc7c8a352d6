//! The one error type of the library. Every variant names the file (when there is one), the
//! field path inside it and the reason, so a user can fix the input without reading code.

use std::path::{Path, PathBuf};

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
    /// The request needs more memory than the machine has (estimated before it starts, or an
    /// allocation that failed).
    #[error("{context}: out of memory: {reason}")]
    OutOfMemory {
        /// What needed the memory.
        context: String,
        /// How much, and what to do instead.
        reason: String,
    },
}

/// Result alias.
pub type Result<T> = std::result::Result<T, SinewError>;

/// A rejected value inside a settings struct or a section of a file: the field (a path
/// relative to the struct, e.g. `adaptive.rtol`) and why. The boundary turns it into a
/// [`SinewError::Invalid`] naming the file ([`FieldError::in_file`]); a struct inside another
/// prefixes its field once ([`FieldError::within`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldError {
    /// Field path, relative to the struct that checked it.
    pub field: String,
    /// Why the value was rejected.
    pub reason: String,
}

impl FieldError {
    /// An error of `field` for `reason`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        FieldError { field: field.into(), reason: reason.into() }
    }

    /// The same error seen from the struct that holds this one under `prefix`:
    /// `prefix.field`.
    pub fn within(self, prefix: &str) -> Self {
        FieldError { field: format!("{prefix}.{}", self.field), reason: self.reason }
    }

    /// The error of the file (or source) `path`.
    pub fn in_file(self, path: &Path) -> SinewError {
        SinewError::Invalid { path: path.to_path_buf(), field: self.field, reason: self.reason }
    }
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for FieldError {}

/// The most characters of one piece of input (a table cell, a label) an error message quotes.
pub const MAX_QUOTED_CHARS: usize = 80;
/// The most items of a list (columns, names) an error message or note names.
pub const MAX_LISTED: usize = 10;

/// `text` for an error message: whole up to [`MAX_QUOTED_CHARS`] characters, else its start,
/// `…` and its length (a 10 MB cell does not make a 10 MB error line).
pub fn quoted(text: &str) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(MAX_QUOTED_CHARS) {
        None => std::borrow::Cow::Borrowed(text),
        Some((end, _)) => std::borrow::Cow::Owned(format!("{}… ({} characters)", &text[..end], text.chars().count())),
    }
}

/// Items joined by `, ` for a message: at most [`MAX_LISTED`] of them (each [`quoted`]), then
/// `… and N more`.
pub fn listed<S: AsRef<str>>(items: &[S]) -> String {
    let mut s: Vec<String> = items.iter().take(MAX_LISTED).map(|x| quoted(x.as_ref()).into_owned()).collect();
    if items.len() > MAX_LISTED {
        s.push(format!("… and {} more", items.len() - MAX_LISTED));
    }
    s.join(", ")
}

#[cfg(test)]
mod bounded_tests {
    use super::*;

    #[test]
    fn quoted_input_and_lists_are_bounded() {
        assert_eq!(quoted("abc"), "abc");
        let long = "x".repeat(10_000_000);
        let q = quoted(&long);
        assert!(q.len() < 200 && q.ends_with("(10000000 characters)"), "{q}");
        // Multi-byte characters are cut at a character boundary.
        assert!(quoted(&"é".repeat(100)).starts_with(&"é".repeat(MAX_QUOTED_CHARS)));
        let many: Vec<String> = (0..100_000).map(|i| format!("c{i}")).collect();
        let l = listed(&many);
        assert!(l.starts_with("c0, c1,") && l.ends_with("… and 99990 more"), "{l}");
        assert_eq!(listed(&["a", "b"]), "a, b");
    }
}
