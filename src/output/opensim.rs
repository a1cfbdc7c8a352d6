//! A run's results as OpenSim files: `motion.mot` (the simulated `q`, rotational coordinates in degrees,
//! coordinate names, `inDegrees=yes`), `activation.sto` and `force.sto` (muscle names as
//! columns), which OpenSim's `TimeSeriesTable`/`Storage` and GUI load with the same model.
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
    /// Per coordinate: model units → the file's (rad → deg for rotational coordinates; 1 for
    /// translational and coupled ones, which OpenSim never converts).
    scale: Vec<f64>,
    muscles: Vec<String>,
    time: Vec<f64>,
    q: Vec<Vec<f64>>,
    activation: Vec<Vec<f64>>,
    force: Vec<Vec<f64>>,
}

impl OpenSimResults {
    /// A recorder for `model` (`motion.mot` says `inDegrees=yes`: rotational coordinates in
    /// degrees, translations in metres, coupled coordinates as they are, as OpenSim reads it).
    pub fn new(model: &Model) -> Self {
        let cols = coordinate_columns(model);
        OpenSimResults {
            scale: cols.iter().map(|c| c.motion.to_display(1.0)).collect(),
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

/// Activations written by `sinew static-opt`.
pub const ACTIVATION_STO: &str = "static_optimization_activation.sto";
/// Forces written by `sinew static-opt`.
pub const FORCE_STO: &str = "static_optimization_force.sto";
/// The activation figure of `sinew static-opt`.
pub const ACTIVATION_PNG: &str = "static_optimization_activation.png";

/// Write `static_optimization_activation.sto` and `static_optimization_force.sto` of `so` into
/// `dir` (OpenSim's format, muscle names as columns); returns the files written.
pub fn write_static_opt_tables(so: &MotionStaticOpt, dir: &Path, name: &str) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    // With reserves, OpenSim's tables carry one more column per reserve actuator: its
    // control in the activation table and its torque in the force table.
    let reserved: Vec<usize> = match so.reserve_torque.first() {
        Some(_) => (0..so.coordinate_names.len())
            .filter(|j| so.reserve_optimal_force.get(*j).is_some_and(|f| *f > 0.0))
            .collect(),
        None => Vec::new(),
    };
    let mut labels = so.muscle_names.clone();
    labels.extend(reserved.iter().map(|j| format!("{}_reserve", so.coordinate_names[*j])));
    let widen =
        |rows: &[Vec<f64>], per_unit: bool| -> Vec<Vec<f64>> {
            rows.iter()
                .zip(so.reserve_torque.iter().chain(std::iter::repeat(&Vec::new())))
                .map(|(row, tr)| {
                    let mut r = row.clone();
                    r.extend(reserved.iter().map(|j| {
                        if per_unit {
                            tr[*j] / so.reserve_optimal_force[*j]
                        } else {
                            tr[*j]
                        }
                    }));
                    r
                })
                .collect()
        };
    for (file, rows, title) in [
        (ACTIVATION_STO, widen(&so.activation, true), format!("{name}_StaticOptimization_activation")),
        (FORCE_STO, widen(&so.force, false), format!("{name}_StaticOptimization_force")),
    ] {
        let p = dir.join(file);
        write_table(&p, &title, TableKind::Storage, &labels, &so.time, &rows)?;
        out.push(p);
    }
    Ok(out)
}
