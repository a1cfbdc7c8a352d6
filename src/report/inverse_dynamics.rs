//! `summary.json` of `sinew inverse-dynamics`: frames, time per frame, per column (OpenSim's
//! `<coordinate>_moment` / `_force`, in OpenSim's order) the peak and RMS, and the residuals
//! of the floating base (the pelvis rows: what RRA reduces, zero for dynamics consistent with
//! the measured ground reactions).

use crate::control::Motion;
use crate::dynamics::InverseDynamics;
use crate::io::motion::coordinate_columns;
use crate::model::{Model, MotionType};
use crate::problem::Problem;
use serde::{Deserialize, Serialize};

/// Peak and RMS of one column over the frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColumnStats {
    /// OpenSim's column name (`pelvis_tx_force`).
    pub column: String,
    /// The coordinate.
    pub coordinate: String,
    /// `max |τ|` (N·m or N).
    pub peak_abs: f64,
    /// `√(Σ τ² / frames)` (N·m or N).
    pub rms: f64,
}

/// The floating base's residuals: the coordinates of a root joint that can translate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FloatingBase {
    /// The body the root joint moves (`pelvis`).
    pub body: String,
    /// Its coordinates' residual force or moment, in column order.
    pub residuals: Vec<ColumnStats>,
}

/// `summary.json` of `sinew inverse-dynamics`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InverseDynamicsSummary {
    /// Problem name.
    pub problem: String,
    /// The motion file.
    pub motion: String,
    /// Low-pass cut-off applied to the motion (Hz), if any.
    pub lowpass_hz: Option<f64>,
    /// Number of frames.
    pub frames: usize,
    /// First and last frame time (s).
    pub time_range_s: [f64; 2],
    /// External loads applied (names), in order.
    pub loads: Vec<String>,
    /// Wall time of the frame loop (s).
    pub wall_time_s: f64,
    /// Mean time per frame: splines, Newton–Euler, loads (µs).
    pub mean_us_per_frame: f64,
    /// Every column, in the file's order.
    pub columns: Vec<ColumnStats>,
    /// The floating base's residuals; `None` when the root joint cannot translate.
    pub floating_base: Option<FloatingBase>,
}

/// The output columns of inverse dynamics: `(coordinate index, OpenSim's column name)` in
/// OpenSim's multibody-tree order, `<coordinate>_moment` for a rotational coordinate and
/// `<coordinate>_force` otherwise (translational and coupled ones, as OpenSim names them).
pub fn columns(model: &Model) -> Vec<(usize, String)> {
    let cols = coordinate_columns(model);
    model
        .tree
        .multibody_order()
        .into_iter()
        .map(|c| {
            (
                c,
                format!(
                    "{}_{}",
                    cols[c].name,
                    if cols[c].motion == MotionType::Rotational { "moment" } else { "force" }
                ),
            )
        })
        .collect()
}

impl InverseDynamicsSummary {
    /// The summary of a run.
    pub fn of(problem: &Problem, motion: &Motion, id: &InverseDynamics) -> Self {
        let model = &problem.model;
        let stats = |(c, column): &(usize, String)| {
            let v = id.of(*c);
            let peak_abs = v.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
            let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
            ColumnStats { column: column.clone(), coordinate: id.coordinates[*c].clone(), peak_abs, rms }
        };
        let cols = columns(model);
        InverseDynamicsSummary {
            problem: problem.name.clone(),
            motion: motion.path.display().to_string(),
            lowpass_hz: motion.lowpass.map(|f| f.cutoff_hz),
            frames: id.time.len(),
            time_range_s: [id.time[0], *id.time.last().unwrap_or(&id.time[0])],
            loads: problem.loads.items.iter().map(|l| l.name.clone()).collect(),
            wall_time_s: id.wall_time_s,
            mean_us_per_frame: id.mean_us_per_frame(),
            columns: cols.iter().map(stats).collect(),
            floating_base: floating_base(model).map(|(body, base)| FloatingBase {
                body,
                residuals: cols.iter().filter(|(c, _)| base.contains(c)).map(stats).collect(),
            }),
        }
    }
}

/// The floating base: the coordinates of the joint that hangs from ground, when one of them
/// translates (a pinned root is no floating base), and the first body they carry.
pub fn floating_base(model: &Model) -> Option<(String, Vec<usize>)> {
    let tree = &model.tree;
    let depth = tree.coordinate_depths();
    let cols = coordinate_columns(model);
    let base: Vec<usize> = (0..tree.dof()).filter(|c| depth[*c] == 0).collect();
    if !base.iter().any(|c| cols[*c].motion == MotionType::Translational) {
        return None;
    }
    // The first body moved by a root coordinate with no body between it and ground.
    let body = tree.bodies.iter().find(|b| {
        let mut k = Some(b.joint);
        let mut moved = false;
        while let Some(j) = k {
            moved |= tree.joints[j].coordinate.is_some_and(|c| base.contains(&c));
            k = tree.joints[j].parent;
            if k.is_some_and(|p| tree.bodies.iter().any(|o| o.joint == p)) {
                return false;
            }
        }
        moved
    })?;
    Some((body.name.clone(), base))
}
