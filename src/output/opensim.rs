//! A run's results as OpenSim files: `motion.mot` (the simulated `q`, rotational coordinates in degrees,
//! coordinate names, `inDegrees=yes`), `activation.sto` and `force.sto` (muscle names as
//! columns, then one column per actuator under its name: its control `f / F_opt` and its
//! actuation `f`), which OpenSim's `TimeSeriesTable`/`Storage` and GUI load with the same model.
//! Recorded by an [`Observer`] of the loop (one row per record). And the tables of static
//! optimisation along a motion, as OpenSim's `StaticOptimization` writes them.

use crate::error::Result;
use crate::io::motion::coordinate_columns;
use crate::io::table::{write_table, TableKind, TableStream};
use crate::model::Model;
use crate::sim::{Observer, RunInfo, StepRecord};
use crate::static_opt::along::MotionStaticOpt;
use std::path::{Path, PathBuf};

/// File names written by [`OpenSimResults`].
pub const MOTION_FILE: &str = "motion.mot";
/// Activations of a run.
pub const ACTIVATION_FILE: &str = "activation.sto";
/// Muscle forces of a run.
pub const FORCE_FILE: &str = "force.sto";
/// Tracking errors of a run: `q_d − q` per coordinate in rad or m, OpenSim CMC's `pErr.sto`.
pub const TRACKING_ERROR_FILE: &str = "pErr.sto";

/// Streams `q`, activations, forces and tracking errors of every record into `motion.mot`,
/// `activation.sto`, `force.sto` and `pErr.sto` as the run goes (memory does not grow with the run's length): the files
/// are opened at the run's start ([`Observer::start`]) and put in place by
/// [`OpenSimResults::commit`]; dropped without commit, they leave no file behind.
pub struct OpenSimResults {
    coordinates: Vec<String>,
    /// Per coordinate: model units → the file's (rad → deg for rotational coordinates; 1 for
    /// translational and coupled ones, which OpenSim never converts).
    scale: Vec<f64>,
    /// Muscle names, then actuator names.
    muscles: Vec<String>,
    /// The actuators' optimal forces (N·m or N; their control is `f / F_opt`).
    optimal_force: Vec<f64>,
    dir: PathBuf,
    name: String,
    /// The four tables (motion, activation, force, tracking error) once the run started,
    /// written on a thread of their own.
    tables: Option<TablesBeside>,
    /// The first error (opening a file at the start), reported at the first record.
    error: Option<crate::SinewError>,
    rows: usize,
}

impl OpenSimResults {
    /// A recorder for `model` writing into `dir`, tables named after `name` (`motion.mot` says
    /// `inDegrees=yes`: rotational coordinates in degrees, translations in metres, coupled
    /// coordinates as they are, as OpenSim reads it).
    pub fn new(model: &Model, dir: &Path, name: &str) -> Self {
        let cols = coordinate_columns(model);
        OpenSimResults {
            scale: cols.iter().map(|c| c.motion.to_display(1.0)).collect(),
            coordinates: cols.into_iter().map(|c| c.name).collect(),
            muscles: model.muscles.iter().map(|m| m.name.clone()).collect(),
            dir: dir.to_path_buf(),
            name: name.to_string(),
            optimal_force: Vec::new(),
            tables: None,
            error: None,
            rows: 0,
        }
    }

    /// Records so far.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// No records yet.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Put `motion.mot`, `activation.sto`, `force.sto` and `pErr.sto` in place (atomically each); returns
    /// the files written.
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let Some(tables) = self.tables.take() else { return Ok(Vec::new()) };
        let mut out = Vec::new();
        for (t, file) in
            tables.finish()?.into_iter().zip([MOTION_FILE, ACTIVATION_FILE, FORCE_FILE, TRACKING_ERROR_FILE])
        {
            t.commit()?;
            out.push(self.dir.join(file));
        }
        Ok(out)
    }

    fn open(&self, records: usize) -> Result<TablesBeside> {
        let name = &self.name;
        let open = |file: &str, kind, labels: &[String], title: String| {
            TableStream::create(&self.dir.join(file), &title, kind, labels, records)
        };
        let tables = vec![
            open(MOTION_FILE, TableKind::Motion, &self.coordinates, format!("{name}_motion"))?,
            open(ACTIVATION_FILE, TableKind::Storage, &self.muscles, format!("{name}_activation"))?,
            open(FORCE_FILE, TableKind::Storage, &self.muscles, format!("{name}_force"))?,
            open(TRACKING_ERROR_FILE, TableKind::Storage, &self.coordinates, format!("{name}_pErr"))?,
        ];
        TablesBeside::new(tables, &self.dir.join(MOTION_FILE))
    }
}

impl Observer for OpenSimResults {
    fn start(&mut self, info: &RunInfo) {
        if self.optimal_force.is_empty() && !info.actuator_names.is_empty() {
            self.muscles.extend(info.actuator_names.iter().cloned());
            self.optimal_force.clone_from(&info.actuator_optimal_force);
        }
        match self.open(info.records) {
            Ok(t) => self.tables = Some(t),
            Err(e) => self.error = Some(e),
        }
    }

    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let Some(tables) = self.tables.as_mut() else { return Ok(()) };
        tables.push_row(0, rec.t, rec.q.iter().zip(&self.scale).map(|(q, s)| q * s))?;
        let controls = rec.actuator_force.iter().zip(&self.optimal_force).map(|(f, o)| f / o);
        tables.push_row(1, rec.t, rec.activation.iter().copied().chain(controls))?;
        tables.push_row(2, rec.t, rec.phi.iter().chain(rec.actuator_force.iter()).copied())?;
        tables.push_row(3, rec.t, rec.q_ref.iter().zip(rec.q.iter()).map(|(d, q)| d - q))?;
        tables.record_done();
        self.rows += 1;
        Ok(())
    }

    /// The run's last record came: the tables' thread gets the last rows and ends.
    fn finish(&mut self) {
        if let Some(t) = self.tables.as_mut() {
            t.close();
        }
    }
}

/// Activations written by `sinew static-opt`.
pub const ACTIVATION_STO: &str = "static_optimization_activation.sto";
/// Forces written by `sinew static-opt`.
pub const FORCE_STO: &str = "static_optimization_force.sto";
/// The activation figure of `sinew static-opt`.
pub const ACTIVATION_PNG: &str = "static_optimization_activation.png";
/// Metabolic rates written by `sinew static-opt` (one column per muscle and `total`, W).
pub const METABOLICS_STO: &str = "metabolics.sto";

/// Write [`METABOLICS_STO`] of `table` into `dir` (OpenSim's Storage format: time, then each
/// muscle's metabolic rate and the whole-body total with basal, W); returns the file written.
pub fn write_metabolics_sto(
    table: &crate::report::metabolics::MetabolicsTable,
    dir: &Path,
    name: &str,
) -> Result<PathBuf> {
    let p = dir.join(METABOLICS_STO);
    let title = format!("{name}_metabolics_{}", table.model);
    write_table(&p, &title, TableKind::Storage, &table.labels(), &table.time, &table.rows())?;
    Ok(p)
}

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
        (ACTIVATION_STO, widen(&so.activation, &so.actuator_control), format!("{name}_StaticOptimization_activation")),
        (FORCE_STO, widen(&so.force, &so.actuator_force), format!("{name}_StaticOptimization_force")),
    ] {
        let p = dir.join(file);
        write_table(&p, &title, TableKind::Storage, &labels, &so.time, &rows)?;
        out.push(p);
    }
    Ok(out)
}

/// Streams the metabolic rates of a closed-loop run into [`METABOLICS_STO`] (one column per
/// muscle and `total`, W; [`crate::report::metabolics::RunMetabolics`]) as the run goes; put
/// in place by [`MetabolicsStream::commit`], which returns the run's metabolic summary.
pub struct MetabolicsStream<'a> {
    metabolics: crate::report::metabolics::RunMetabolics<'a>,
    path: PathBuf,
    title: String,
    /// The table once the run started, written on a thread of its own.
    table: Option<TablesBeside>,
    error: Option<crate::SinewError>,
}

impl<'a> MetabolicsStream<'a> {
    /// A stream of `metabolics` into `dir`, the table named after `name`.
    pub fn new(metabolics: crate::report::metabolics::RunMetabolics<'a>, dir: &Path, name: &str) -> Self {
        let title = format!("{name}_metabolics_{}", metabolics.model_name());
        MetabolicsStream { metabolics, path: dir.join(METABOLICS_STO), title, table: None, error: None }
    }

    /// Put the file in place; returns the summary.
    pub fn commit(mut self) -> Result<crate::report::metabolics::MetabolicsSummary> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        if let Some(t) = self.table.take() {
            for table in t.finish()? {
                table.commit()?;
            }
        }
        Ok(self.metabolics.summary())
    }

    fn write(&mut self, t: Option<f64>) -> Result<()> {
        if let (Some(t), Some(table)) = (t, self.table.as_mut()) {
            table.push_row(0, t, self.metabolics.row())?;
            table.record_done();
        }
        Ok(())
    }
}

impl Observer for MetabolicsStream<'_> {
    fn start(&mut self, info: &RunInfo) {
        let mut labels = self.metabolics.muscle_names();
        labels.push(crate::report::metabolics::TOTAL_COLUMN.to_string());
        let table = TableStream::create(&self.path, &self.title, TableKind::Storage, &labels, info.records);
        match table.and_then(|t| TablesBeside::new(vec![t], &self.path)) {
            Ok(t) => self.table = Some(t),
            Err(e) => self.error = Some(e),
        }
    }

    fn record(&mut self, rec: &StepRecord) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let t = self.metabolics.push(
            rec.t,
            rec.q.as_slice(),
            rec.s.as_slice(),
            rec.u.as_slice(),
            rec.activation.as_slice(),
        );
        self.write(t)
    }

    fn finish(&mut self) {
        let t = self.metabolics.finish();
        if let Err(e) = self.write(t) {
            self.error.get_or_insert(e);
        }
        if let Some(t) = self.table.as_mut() {
            t.close();
        }
    }
}

/// Records per batch handed to the thread of a [`TablesBeside`].
const BATCH_RECORDS: usize = 256;
/// Batches on their way to that thread at most (the caller waits when it falls behind).
const BATCHES_IN_FLIGHT: usize = 4;

/// Rows of a batch: which table, and where its time and values start in the numbers.
type BatchRows = Vec<(usize, usize, usize)>;

/// Tables formatted and written on a thread of their own, in the order their rows were
/// pushed (the same bytes as [`TableStream::push_row`] on the caller's thread): the rows
/// are collected as numbers in batches, and the thread turns them into text. The thread's
/// first error comes back at the next [`TablesBeside::push_row`] or at the commit.
struct TablesBeside {
    numbers: Vec<f64>,
    rows: BatchRows,
    records: usize,
    to_writer: Option<std::sync::mpsc::SyncSender<(Vec<f64>, BatchRows)>>,
    spare: std::sync::mpsc::Receiver<(Vec<f64>, BatchRows)>,
    writer: Option<std::thread::JoinHandle<Vec<TableStream>>>,
    error: std::sync::Arc<std::sync::Mutex<Option<crate::SinewError>>>,
}

impl TablesBeside {
    /// Hand `tables` (the first one named in errors) to a thread of their own.
    fn new(tables: Vec<TableStream>, first: &Path) -> Result<Self> {
        let (to_writer, batches) = std::sync::mpsc::sync_channel::<(Vec<f64>, BatchRows)>(BATCHES_IN_FLIGHT);
        let (give_back, spare) = std::sync::mpsc::channel();
        let error = std::sync::Arc::new(std::sync::Mutex::new(None));
        let seen = error.clone();
        let writer = std::thread::Builder::new()
            .name("sinew-tables".into())
            .spawn(move || {
                let mut tables = tables;
                let mut failed = false;
                for (numbers, rows) in batches {
                    if !failed {
                        if let Err(e) = write_rows(&mut tables, &numbers, &rows) {
                            failed = true;
                            *seen.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                        }
                    }
                    let _ = give_back.send((numbers, rows));
                }
                tables
            })
            .map_err(|source| crate::SinewError::Io { path: first.to_path_buf(), action: "write", source })?;
        Ok(TablesBeside {
            numbers: Vec::new(),
            rows: Vec::new(),
            records: 0,
            to_writer: Some(to_writer),
            spare,
            writer: Some(writer),
            error,
        })
    }

    /// Append a row of table `k`; every [`BATCH_RECORDS`] calls of [`TablesBeside::record_done`]
    /// the batch goes to the thread.
    fn push_row(&mut self, k: usize, t: f64, values: impl Iterator<Item = f64>) -> Result<()> {
        if let Some(e) = self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(e);
        }
        let start = self.numbers.len();
        self.numbers.push(t);
        self.numbers.extend(values);
        self.rows.push((k, start, self.numbers.len()));
        Ok(())
    }

    /// One record's rows are pushed.
    fn record_done(&mut self) {
        self.records += 1;
        if self.records == 1 {
            // A batch's room, from its first record: no allocation per record.
            self.numbers.reserve(BATCH_RECORDS * self.numbers.len());
            self.rows.reserve(BATCH_RECORDS * self.rows.len());
        }
        if self.records == BATCH_RECORDS {
            self.send();
        }
    }

    fn send(&mut self) {
        self.records = 0;
        if self.rows.is_empty() {
            return;
        }
        let (mut numbers, mut rows) = self
            .spare
            .try_recv()
            .unwrap_or_else(|_| (Vec::with_capacity(self.numbers.len()), Vec::with_capacity(self.rows.len())));
        numbers.clear();
        rows.clear();
        let batch = (std::mem::replace(&mut self.numbers, numbers), std::mem::replace(&mut self.rows, rows));
        if let Some(tx) = &self.to_writer {
            let _ = tx.send(batch);
        }
    }

    /// No more rows: the thread gets the last ones and ends.
    fn close(&mut self) {
        self.send();
        drop(self.to_writer.take());
    }

    /// Wait for the thread to write every row; the tables, or the first error.
    fn finish(mut self) -> Result<Vec<TableStream>> {
        self.close();
        let Some(writer) = self.writer.take() else { return Ok(Vec::new()) };
        let tables = writer.join().map_err(|_| crate::SinewError::Infeasible {
            context: "writing tables".into(),
            reason: "the table writer thread panicked".into(),
        })?;
        match self.error.lock().unwrap_or_else(|p| p.into_inner()).take() {
            Some(e) => Err(e),
            None => Ok(tables),
        }
    }
}

impl Drop for TablesBeside {
    fn drop(&mut self) {
        // Not finished: the thread ends, and the tables' temporaries are removed before this
        // returns.
        drop(self.to_writer.take());
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}

/// Write the rows of a batch into their tables.
fn write_rows(tables: &mut [TableStream], numbers: &[f64], rows: &[(usize, usize, usize)]) -> Result<()> {
    for &(k, a, b) in rows {
        tables[k].push_row(numbers[a], numbers[a + 1..b].iter().copied())?;
    }
    Ok(())
}
