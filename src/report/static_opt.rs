//! `summary.json` of `sinew static-opt`: frames, time per frame, failed frames with their
//! reason, the largest torque residual, peak activations and reserve torques.

use crate::control::Motion;
use crate::problem::Problem;
use crate::static_opt::along::{FrameFailure, MotionStaticOpt};
use serde::{Deserialize, Serialize};

/// `summary.json` of `sinew static-opt`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StaticOptSummary {
    /// Problem name.
    pub problem: String,
    /// The motion file.
    pub motion: String,
    /// Low-pass cut-off applied to the motion (Hz), if any.
    pub lowpass_hz: Option<f64>,
    /// Number of frames.
    pub frames: usize,
    /// Wall time of the frame loop (s).
    pub wall_time_s: f64,
    /// Mean time per frame: inverse dynamics and static optimisation (µs).
    pub mean_us_per_frame: f64,
    /// Frames that failed.
    pub failed_frames: usize,
    /// Each failed frame with its reason.
    pub failures: Vec<FrameFailure>,
    /// The largest `|Σ rᵢⱼ Fᵢ − τⱼ|` over all frames (N·m).
    pub max_torque_residual_nm: f64,
    /// Muscle names, in column order.
    pub muscles: Vec<String>,
    /// Peak activation per muscle.
    pub peak_activation: Vec<f64>,
    /// With reserves: the largest `|τ_r|` per coordinate (N·m or N), in the coordinates'
    /// order; `None` without reserves.
    pub peak_reserve_torque: Option<Vec<f64>>,
    /// The metabolic cost along the motion (`--metabolics`; `None` when not computed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metabolics: Option<crate::report::metabolics::MetabolicsSummary>,
    /// Where the command's wall time went (the command line fills it in; `None` elsewhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_split_s: Option<crate::report::WallSplit>,
}

impl StaticOptSummary {
    /// The summary of a run.
    pub fn of(problem: &Problem, motion: &Motion, so: &MotionStaticOpt) -> Self {
        StaticOptSummary {
            problem: problem.name.clone(),
            motion: motion.path.display().to_string(),
            lowpass_hz: motion.lowpass.map(|f| f.cutoff_hz),
            frames: so.time.len(),
            wall_time_s: so.wall_time_s,
            mean_us_per_frame: so.mean_us_per_frame(),
            failed_frames: so.failures.len(),
            failures: so.failures.clone(),
            max_torque_residual_nm: so.max_torque_residual(),
            muscles: so.muscle_names.clone(),
            peak_activation: (0..so.muscle_names.len())
                .map(|i| so.activation.iter().fold(0.0, |a: f64, r| a.max(r[i])))
                .collect(),
            peak_reserve_torque: (!so.reserve_torque.is_empty()).then(|| {
                (0..so.coordinate_names.len())
                    .map(|j| so.reserve_torque.iter().fold(0.0, |a: f64, r| a.max(r[j].abs())))
                    .collect()
            }),
            metabolics: None,
            wall_split_s: None,
        }
    }
}

/// The failed frames of `so` in one line (`None` when every frame was solved): how many of
/// how many, the first (frame, time, reason) and the worst (the largest torque residual),
/// e.g. `static optimisation failed at 12 of 151 frames: first frame 3 (t = 0.5500 s): …;
/// worst frame 40 (t = 1.1667 s), torque residual 882.9 N·m`.
pub fn failure_line(so: &MotionStaticOpt) -> Option<String> {
    let first = so.failures.first()?;
    let worst = so.failures.iter().max_by(|a, b| residual_of(so, a).total_cmp(&residual_of(so, b))).unwrap_or(first);
    Some(format!(
        "static optimisation failed at {} of {} frames: first frame {} (t = {:.4} s): {}; worst frame {} (t = {:.4} s), torque residual {:.4e} N·m",
        so.failures.len(),
        so.time.len(),
        first.frame,
        first.time,
        first.reason,
        worst.frame,
        worst.time,
        residual_of(so, worst)
    ))
}

/// The torque residual (N·m) of a failed frame (NaN when the frame has none recorded).
fn residual_of(so: &MotionStaticOpt, f: &FrameFailure) -> f64 {
    so.torque_residual.get(f.frame).copied().unwrap_or(f64::NAN)
}
