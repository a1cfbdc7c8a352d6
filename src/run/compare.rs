//! The comparison harness (method.md §6): the same problem and seed run once per resolver,
//! reported side by side. The CLI's `compare`, the `compare_solvers` example and the tests
//! all use this one implementation.

use crate::error::Result;
use crate::problem::Problem;
use crate::report::{summarise, summarise_with_paths, RunSummary};
use crate::resolver::ResolverKind;
use crate::run::simulate::simulate;
use crate::sim::{SimOptions, Simulation};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `compare.json`: the problem and one summary per resolver.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Comparison {
    /// Problem name.
    pub problem: String,
    /// One summary per resolver, in the order requested.
    pub runs: Vec<RunSummary>,
    /// Activation tables beside the runs on a motion: `static_opt` (static optimisation
    /// along the same motion) and external references (`--reference-sto`), each with its
    /// RMS difference per muscle from every run and from the rows before it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub activation_rows: Vec<ActivationRow>,
}

/// Activations over time from outside the closed loop (static optimisation along the motion,
/// or a file such as OpenSim's `_StaticOptimization_activation.sto`), one column per muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct ActivationTable {
    /// Row label (`static_opt`, or the file's stem).
    pub label: String,
    /// Where it came from (a file, or `sinew static-opt`).
    pub source: String,
    /// Times since the motion's first frame (s), increasing.
    pub time: Vec<f64>,
    /// Per muscle (model order), one value per time.
    pub activation: Vec<Vec<f64>>,
    /// Mean time per frame (µs), for static optimisation.
    pub mean_us_per_frame: Option<f64>,
    /// Failed frames, for static optimisation.
    pub failed_frames: Option<usize>,
}

impl ActivationTable {
    /// Static optimisation along a motion as a row.
    pub(crate) fn from_static_opt(so: &crate::static_opt::along::MotionStaticOpt) -> Self {
        let t0 = so.time[0];
        ActivationTable {
            label: "static_opt".into(),
            source: "sinew static-opt".into(),
            time: so.time.iter().map(|t| t - t0).collect(),
            activation: (0..so.muscle_names.len()).map(|i| so.activation_of(i)).collect(),
            mean_us_per_frame: Some(so.mean_us_per_frame()),
            failed_frames: Some(so.failures.len()),
        }
    }

    /// An activation table read from `path` (`.sto`, columns by muscle name; other columns
    /// such as reserve actuators are ignored), on the time base of a motion that starts at
    /// `t0` (s). Every muscle of `muscles` must have a column.
    pub fn from_file(path: &Path, muscles: &[String], t0: f64) -> Result<Self> {
        let (time, activation) = crate::io::table::read_named_columns_of(path, muscles, "activation")?;
        let label = path.file_stem().map_or("reference".into(), |s| s.to_string_lossy().into_owned());
        Ok(ActivationTable {
            label,
            source: path.display().to_string(),
            time: time.iter().map(|x| x - t0).collect(),
            activation,
            mean_us_per_frame: None,
            failed_frames: None,
        })
    }

    /// Muscle `i`'s activation at time `t` (linear between samples, held at the ends).
    pub fn at(&self, i: usize, t: f64) -> f64 {
        interpolate(&self.time, &self.activation[i], t)
    }

    /// The table as a trace (times and activations; everything else zero), so that the
    /// comparison figures draw it beside the runs.
    pub fn to_trace(&self, joint_names: &[String], muscle_names: &[String]) -> crate::sim::Trace {
        let (n, m) = (joint_names.len(), muscle_names.len());
        let steps = self
            .time
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let mut r = crate::sim::StepRecord::zeros(n, m);
                r.t = *t;
                for i in 0..m {
                    r.activation[i] = self.activation[i][k];
                }
                r
            })
            .collect();
        crate::sim::Trace {
            joint_names: joint_names.to_vec(),
            muscle_names: muscle_names.to_vec(),
            steps,
            ..Default::default()
        }
    }
}

/// Linear interpolation of `(x, y)` at `t` (held at the ends).
fn interpolate(x: &[f64], y: &[f64], t: f64) -> f64 {
    let k = x.partition_point(|v| *v <= t);
    if k == 0 {
        return y[0];
    }
    if k >= x.len() {
        return y[x.len() - 1];
    }
    let w = (t - x[k - 1]) / (x[k] - x[k - 1]);
    y[k - 1] + w * (y[k] - y[k - 1])
}

/// One activation row of `compare.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ActivationRow {
    /// `static_opt` or the reference file's stem.
    pub label: String,
    /// Where it came from.
    pub source: String,
    /// Mean time per frame (µs), for static optimisation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_us_per_frame: Option<f64>,
    /// Failed frames, for static optimisation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed_frames: Option<usize>,
    /// RMS activation difference per muscle from each run and each earlier row, over this
    /// row's frames (the other series interpolated linearly in time).
    pub rms_difference: Vec<RmsDifference>,
}

/// RMS difference of activations per muscle between a row and one other series.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RmsDifference {
    /// The other series (a resolver, `static_opt` or a reference).
    pub against: String,
    /// Per muscle, in model order (dimensionless activation).
    pub per_muscle: Vec<f64>,
    /// The largest of them.
    pub max: f64,
}

/// The activation tables a comparison on a motion adds beside the closed-loop runs: static
/// optimisation along the problem's motion reference (`ActivationTable::from_static_opt`,
/// labelled `static_opt`), then the external table `reference_sto` if given (e.g. OpenSim's
/// `_StaticOptimization_activation.sto`, columns by muscle name, its time measured from the
/// motion's first frame). Without a motion reference there is no common time base: no
/// tables, and a `reference_sto` is an error naming the problem's `reference` and the table.
pub fn motion_activation_tables(p: &Problem, reference_sto: Option<&Path>) -> Result<Vec<ActivationTable>> {
    Ok(motion_activation_tables_until(p, reference_sto, &|| false)?.expect("a run nobody stops finishes"))
}

/// [`motion_activation_tables`], stopped (`Ok(None)`) when `stop` says so (asked before every
/// frame of the static optimisation).
pub fn motion_activation_tables_until(
    p: &Problem,
    reference_sto: Option<&Path>,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<ActivationTable>>> {
    use crate::static_opt::along::{static_opt_along_until, MotionStaticOptSettings};
    let Some(m) = p.reference.motion() else {
        return match reference_sto {
            Some(r) => Err(crate::SinewError::Invalid {
                path: p.path.clone(),
                field: "reference".into(),
                reason: format!(
                    "is not a motion: the external activation table {} needs a motion reference for the common time base (a motion given to the run, or a problem whose reference is a motion)",
                    r.display()
                ),
            }),
            None => Ok(Some(Vec::new())),
        };
    };
    let Some(so) =
        static_opt_along_until(&p.model, &p.actuators, &p.loads, m, &MotionStaticOptSettings::default(), stop)
    else {
        return Ok(None);
    };
    let mut out = vec![ActivationTable::from_static_opt(&so)];
    if let Some(r) = reference_sto {
        let names: Vec<String> = p.model.muscles.iter().map(|mu| mu.name.clone()).collect();
        out.push(ActivationTable::from_file(r, &names, m.span().0)?);
    }
    Ok(Some(out))
}

/// Add `tables` to a comparison as activation rows: for each, the RMS difference per muscle
/// from every run (its trace interpolated at the table's times) and from every earlier table.
pub fn add_activation_rows(runs: &mut ComparisonRuns, tables: &[ActivationTable]) {
    for (k, tab) in tables.iter().enumerate() {
        let m = tab.activation.len();
        let mut diffs = Vec::new();
        let rms = |other: &dyn Fn(usize, f64) -> f64| -> Vec<f64> {
            (0..m)
                .map(|i| {
                    let s: f64 =
                        tab.time.iter().enumerate().map(|(f, t)| (tab.activation[i][f] - other(i, *t)).powi(2)).sum();
                    (s / tab.time.len().max(1) as f64).sqrt()
                })
                .collect()
        };
        for (summary, sim) in runs.comparison.runs.iter().zip(&runs.sims) {
            let ts: Vec<f64> = sim.trace.steps.iter().map(|r| r.t).collect();
            let cols: Vec<Vec<f64>> =
                (0..m).map(|i| sim.trace.steps.iter().map(|r| r.activation[i]).collect()).collect();
            let per_muscle = rms(&|i, t| interpolate(&ts, &cols[i], t));
            diffs.push(RmsDifference { against: summary.resolver.clone(), max: max_of(&per_muscle), per_muscle });
        }
        for other in &tables[..k] {
            let per_muscle = rms(&|i, t| other.at(i, t));
            diffs.push(RmsDifference { against: other.label.clone(), max: max_of(&per_muscle), per_muscle });
        }
        runs.comparison.activation_rows.push(ActivationRow {
            label: tab.label.clone(),
            source: tab.source.clone(),
            mean_us_per_frame: tab.mean_us_per_frame,
            failed_frames: tab.failed_frames,
            rms_difference: diffs,
        });
    }
    runs.tables.extend(tables.iter().cloned());
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a: f64, b| a.max(*b))
}

/// A comparison with the full traces (for plots).
pub struct ComparisonRuns {
    /// The summaries.
    pub comparison: Comparison,
    /// The runs, in the same order.
    pub sims: Vec<Simulation>,
    /// The activation tables behind `comparison.activation_rows`, in the same order.
    pub tables: Vec<ActivationTable>,
}

/// Run every resolver in `kinds` on `p` with the options `base` (its `resolver` is replaced).
pub fn compare(p: &Problem, kinds: &[ResolverKind], base: &SimOptions) -> Result<ComparisonRuns> {
    let mut runs = Vec::new();
    let mut sims = Vec::new();
    for &k in kinds {
        let mut o = base.clone();
        o.resolver = k;
        let sim = simulate(p, &o)?;
        // Unknown point loads: their deviation from the run without them (no extra run else).
        let paths = crate::run::simulate::nominal_point_paths(p, &o)?;
        runs.push(if paths.is_empty() { summarise(p, &sim) } else { summarise_with_paths(p, &sim, paths) });
        sims.push(sim);
    }
    Ok(ComparisonRuns {
        comparison: Comparison { problem: p.name.clone(), runs, activation_rows: Vec::new() },
        sims,
        tables: Vec::new(),
    })
}
