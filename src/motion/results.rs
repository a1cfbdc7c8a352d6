//! A run's results as OpenSim files: `motion.mot` (the simulated `q`, rotations in degrees,
//! coordinate names, `inDegrees=yes`), `activation.sto` and `force.sto` (muscle names as
//! columns), which OpenSim's `TimeSeriesTable`/`Storage` and GUI load with the same model.
//! Recorded by an [`Observer`] of the loop (one row per record).

use super::table::{write_table, TableKind};
use crate::error::Result;
use crate::model::Model;
use crate::sim::{Observer, RunInfo, StepRecord};
use std::path::{Path, PathBuf};

/// File names written by [`OpenSimResults::write`].
pub const MOTION_FILE: &str = "motion.mot";
/// Activations of a run.
pub const ACTIVATION_FILE: &str = "activation.sto";
/// Muscle forces of a run.
pub const FORCE_FILE: &str = "force.sto";

/// Collects `q`, activations and forces of every record.
#[derive(Clone, Debug, Default)]
pub struct OpenSimResults {
    coordinates: Vec<String>,
    /// Per coordinate: rad → deg factor (1 for translations).
    scale: Vec<f64>,
    muscles: Vec<String>,
    time: Vec<f64>,
    q: Vec<Vec<f64>>,
    activation: Vec<Vec<f64>>,
    force: Vec<Vec<f64>>,
}

impl OpenSimResults {
    /// A recorder for `model` (translations stay in metres in `motion.mot`).
    pub fn new(model: &Model) -> Self {
        let cols = super::coordinate_columns(model);
        OpenSimResults {
            scale: cols.iter().map(|c| if c.translational { 1.0 } else { 1f64.to_degrees() }).collect(),
            coordinates: cols.into_iter().map(|c| c.name).collect(),
            muscles: model.muscles.iter().map(|m| m.name.clone()).collect(),
            ..OpenSimResults::default()
        }
    }

    /// Records so far.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// No records yet.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Write `motion.mot`, `activation.sto` and `force.sto` into `dir` (atomically each);
    /// returns the files written.
    pub fn write(&self, dir: &Path, name: &str) -> Result<Vec<PathBuf>> {
        let files = [
            (MOTION_FILE, TableKind::Motion, &self.coordinates, &self.q, format!("{name}_motion")),
            (ACTIVATION_FILE, TableKind::Storage, &self.muscles, &self.activation, format!("{name}_activation")),
            (FORCE_FILE, TableKind::Storage, &self.muscles, &self.force, format!("{name}_force")),
        ];
        let mut out = Vec::new();
        for (file, kind, labels, rows, title) in files {
            let p = dir.join(file);
            write_table(&p, &title, kind, labels, &self.time, rows)?;
            out.push(p);
        }
        Ok(out)
    }
}

impl Observer for OpenSimResults {
    fn start(&mut self, info: &RunInfo) {
        let k = info.records.min(1 << 20);
        self.time.reserve(k);
        self.q.reserve(k);
        self.activation.reserve(k);
        self.force.reserve(k);
    }

    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        self.time.push(rec.t);
        self.q.push(rec.q.iter().zip(&self.scale).map(|(q, s)| q * s).collect());
        self.activation.push(rec.activation.iter().copied().collect());
        self.force.push(rec.phi.iter().copied().collect());
        Ok(())
    }
}
