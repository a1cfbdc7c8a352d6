//! A run's results as OpenSim files: `motion.mot` (the simulated `q`, rotations in degrees,
//! coordinate names, `inDegrees=yes`), `activation.sto` and `force.sto` (muscle names as
//! columns, then one column per actuator under its name: its control `f / F_opt` and its
//! actuation `f`), which OpenSim's `TimeSeriesTable`/`Storage` and GUI load with the same model.
//! Recorded by an [`Observer`] of the loop (one row per record). And the tables of static
//! optimisation along a motion, as OpenSim's `StaticOptimization` writes them.

use crate::error::Result;
use crate::io::motion::coordinate_columns;
use crate::io::table::{write_table, TableKind};
use crate::model::Model;
use crate::sim::{Observer, RunInfo, StepRecord};
use crate::static_opt::along::MotionStaticOpt;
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
    /// Muscle names, then actuator names.
    muscles: Vec<String>,
    /// The actuators' optimal forces (N·m or N; their control is `f / F_opt`).
    optimal_force: Vec<f64>,
    time: Vec<f64>,
    q: Vec<Vec<f64>>,
    activation: Vec<Vec<f64>>,
    force: Vec<Vec<f64>>,
}

impl OpenSimResults {
    /// A recorder for `model` (translations stay in metres in `motion.mot`).
    pub fn new(model: &Model) -> Self {
        let cols = coordinate_columns(model);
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
        if self.optimal_force.is_empty() && !info.actuator_names.is_empty() {
            self.muscles.extend(info.actuator_names.iter().cloned());
            self.optimal_force.clone_from(&info.actuator_optimal_force);
        }
        let k = info.records.min(1 << 20);
        self.time.reserve(k);
        self.q.reserve(k);
        self.activation.reserve(k);
        self.force.reserve(k);
    }

    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        self.time.push(rec.t);
        self.q.push(rec.q.iter().zip(&self.scale).map(|(q, s)| q * s).collect());
        let controls = rec.actuator_force.iter().zip(&self.optimal_force).map(|(f, o)| f / o);
        self.activation.push(rec.activation.iter().copied().chain(controls).collect());
        self.force.push(rec.phi.iter().chain(rec.actuator_force.iter()).copied().collect());
        Ok(())
    }
}

/// Activations written by `sinew static-opt`.
pub const ACTIVATION_STO: &str = "static_optimization_activation.sto";
/// Forces written by `sinew static-opt`.
pub const FORCE_STO: &str = "static_optimization_force.sto";
/// The activation figure of `sinew static-opt`.
pub const ACTIVATION_PNG: &str = "static_optimization_activation.png";

/// Write `static_optimization_activation.sto` and `static_optimization_force.sto` of `so` into
/// `dir` (OpenSim's format, muscle names as columns, then one column per actuator under its
/// name as OpenSim writes them: its control in the activation table, its actuation `x F_opt`
/// in the force table); returns the files written.
pub fn write_static_opt_tables(so: &MotionStaticOpt, dir: &Path, name: &str) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut labels = so.muscle_names.clone();
    labels.extend(so.actuator_names.iter().cloned());
    let widen = |rows: &[Vec<f64>], actuators: &[Vec<f64>]| -> Vec<Vec<f64>> {
        rows.iter()
            .zip(actuators.iter().chain(std::iter::repeat(&Vec::new())))
            .map(|(row, a)| row.iter().chain(a.iter()).copied().collect())
            .collect()
    };
    for (file, rows, title) in [
        (
            ACTIVATION_STO,
            widen(&so.activation, &so.actuator_control),
            format!("{name}_StaticOptimization_activation"),
        ),
        (FORCE_STO, widen(&so.force, &so.actuator_force), format!("{name}_StaticOptimization_force")),
    ] {
        let p = dir.join(file);
        write_table(&p, &title, TableKind::Storage, &labels, &so.time, &rows)?;
        out.push(p);
    }
    Ok(out)
}
