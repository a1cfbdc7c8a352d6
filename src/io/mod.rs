//! The boundary: every file format sinew reads or writes, converted into core types here and
//! nowhere else — problem files ([`problem`]), OpenSim models ([`osim`]), motions and tables
//! (`.mot`/`.sto`/CSV, [`table`], [`motion`]), load lists ([`loads`]), OpenSim ExternalLoads
//! ([`external_loads`]), actuator lists ([`actuators`]; OpenSim's actuator files in
//! [`osim`]), study files
//! ([`study`]), number formatting (`numfmt`) and atomic writes ([`atomic`], their temporaries in
//! [`temporaries`]).

pub mod actuators;
pub mod atomic;
pub mod external_loads;
pub mod loads;
pub mod motion;
pub(crate) mod numfmt;
pub mod osim;
pub mod problem;
pub mod study;
pub mod table;
pub mod temporaries;

use crate::error::{Result, SinewError};
use std::path::Path;

/// Parse JSON text with field paths in errors; text after the value is an error.
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let field = e.path().to_string();
        SinewError::Parse { path: path.to_path_buf(), field, reason: e.into_inner().to_string() }
    })?;
    end_of_json(de, path)?;
    Ok(value)
}

/// Nothing but white space may follow a JSON value (e.g. a merge-conflict marker): the
/// error names `path`.
pub(crate) fn end_of_json<'de, R: serde_json::de::Read<'de>>(
    de: &mut serde_json::Deserializer<R>,
    path: &Path,
) -> Result<()> {
    de.end().map_err(|e| SinewError::Parse {
        path: path.to_path_buf(),
        field: ".".into(),
        reason: format!("unexpected text after the JSON value: {e}"),
    })
}

/// The index in `q` of the independent coordinate `name` among `coords`, or why not (for a
/// field naming a coordinate).
pub(crate) fn coordinate_index(coords: &[String], name: &str) -> std::result::Result<usize, String> {
    coords.iter().position(|c| c == name).ok_or_else(|| {
        format!("`{name}` is not an independent coordinate (the model's coordinates: {})", coords.join(", "))
    })
}

/// Read a file to a string.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| SinewError::Io { path: path.to_path_buf(), action: "read", source })
}
