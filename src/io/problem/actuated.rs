//! Actuators given beside a problem (the command line's `--actuators FILE.xml` (repeatable),
//! `--replace-actuators` and `--reserves F_OPT [--reserve-weight W]`), patched into the file
//! form before the one validation, as OpenSim's tools take `force_set_files` and
//! `replace_force_set`.

use super::checks::Ctx;
use super::{tree, ProblemFile, ProblemSource};
use crate::error::{FieldError, Result};
use crate::io::actuators::{check_appended, reserve_specs, ActuatorSpec};
use std::path::{Path, PathBuf};

/// The actuators to add to a problem: read from OpenSim actuator files, and reserves on every
/// coordinate.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ActuatorPatch {
    /// Each OpenSim actuator file (`<OpenSimDocument><ForceSet>…`) with the actuators it
    /// applies, in the order given.
    pub files: Vec<(PathBuf, Vec<ActuatorSpec>)>,
    /// Replace the problem's own actuators (its `actuators` list, an `.osim`'s
    /// CoordinateActuator/PointActuator/TorqueActuator) instead of appending to them. OpenSim's
    /// `replace_force_set` replaces every force of the model, muscles and passive forces too;
    /// here the muscles and loads stay (they are what sinew resolves and applies).
    pub replace: bool,
    /// Reserves on every coordinate: their optimal force (N·m, or N on a translation) and the
    /// weight of their control squared ([`reserve_specs`]).
    pub reserves: Option<(f64, Option<f64>)>,
    /// What the files left out (actuators OpenSim does not apply) or read as OpenSim does
    /// although it looks like a mistake: one note per line, naming the file.
    pub notes: Vec<String>,
}

impl ActuatorPatch {
    /// Read the OpenSim actuator files `files` (errors name the file and the XML element)
    /// and check the reserve settings (the error names the setting, `optimal_force` or
    /// `weight`, for the caller to name its flag).
    pub fn read(
        files: &[PathBuf],
        replace: bool,
        reserves: Option<f64>,
        reserve_weight: Option<f64>,
    ) -> std::result::Result<ActuatorPatch, PatchError> {
        if let Some(f) = reserves {
            reserve_specs(&[], f, reserve_weight).map_err(PatchError::Reserves)?;
        }
        let mut patch =
            ActuatorPatch { replace, reserves: reserves.map(|f| (f, reserve_weight)), ..Default::default() };
        for path in files {
            let read = crate::io::osim::read_actuator_file(path).map_err(PatchError::File)?;
            for d in &read.disabled {
                patch.notes.push(format!("{}: left out {d} (appliesForce false)", path.display()));
            }
            for w in &read.warnings {
                patch.notes.push(format!("{}: {w}", path.display()));
            }
            patch.files.push((path.clone(), read.actuators));
        }
        Ok(patch)
    }

    /// Nothing to add or replace.
    pub fn is_empty(&self) -> bool {
        self.files.is_empty() && !self.replace && self.reserves.is_none()
    }

    /// The file form with the actuators patched in: the problem's own (unless
    /// [`ActuatorPatch::replace`]), then each file's, then the reserves on every coordinate of
    /// the tree (none when the tree itself is invalid: its validation says why).
    pub fn apply(&self, mut file: ProblemFile, path: &Path) -> ProblemFile {
        if self.replace {
            file.actuators.clear();
        }
        for (_, specs) in &self.files {
            file.actuators.extend(specs.iter().cloned());
        }
        if let Some((f, w)) = self.reserves {
            if let Ok(parts) = tree::validate(&Ctx { path }, &file) {
                let coords = parts.tree.coordinate_names();
                file.actuators.extend(reserve_specs(&coords, f, w).unwrap_or_default());
            }
        }
        file
    }

    /// Check the actuators that came from the files against the patched problem's tree and
    /// muscles, each error naming its file and XML element (the final validation would name
    /// the problem file and an index).
    pub fn check(&self, source: &ProblemSource) -> Result<()> {
        let Ok(parts) = tree::validate(&Ctx { path: &source.path }, &source.file) else { return Ok(()) };
        let muscles: Vec<String> = source.file.muscles.iter().map(|m| m.name.clone()).collect();
        let specs = &source.file.actuators;
        let reserves = match self.reserves {
            Some((f, _)) if f > 0.0 => parts.tree.dof(),
            _ => 0,
        };
        let from_files: usize = self.files.iter().map(|(_, s)| s.len()).sum();
        let mut from = specs.len() - from_files - reserves;
        for (path, read) in &self.files {
            check_appended(&specs[..from + read.len()], from, &parts.tree, &muscles, path)?;
            from += read.len();
        }
        Ok(())
    }
}

/// Why an [`ActuatorPatch`] cannot be read.
#[derive(Debug)]
pub enum PatchError {
    /// An actuator file (the error names it).
    File(crate::SinewError),
    /// The reserve settings (the field is `optimal_force` or `weight`).
    Reserves(FieldError),
}

impl ProblemSource {
    /// The source with the actuators of `patch` ([`ActuatorPatch::apply`]), the files' checked
    /// against the problem (errors name the actuator file and the XML element).
    pub fn with_actuators(self, patch: &ActuatorPatch) -> Result<ProblemSource> {
        if patch.is_empty() {
            return Ok(self);
        }
        let file = patch.apply(self.file, &self.path);
        let source = ProblemSource { file, path: self.path };
        patch.check(&source)?;
        Ok(source)
    }
}
