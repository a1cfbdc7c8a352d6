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
            wall_split_s: None,
        }
    }
}
