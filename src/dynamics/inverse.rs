//! Inverse dynamics along a motion, as OpenSim's `InverseDynamicsTool` (gait.md §3,
//! opensim-core `InverseDynamicsSolver::solve`): at every frame `k` of the (filtered) motion,
//!
//! `τ_k = M(q_k) q̈_k + c(q_k, q̇_k) + g(q_k) − τ_ext(t_k, q_k, q̇_k)`
//!
//! for every coordinate, with `q`, `q̇`, `q̈` the motion's quintic spline at the frame (the
//! same the static optimisation uses) and `τ_ext` every external load — ground reactions
//! included — at the frame's time on the run's clock (0 at the motion's first frame). The
//! muscles exert nothing (OpenSim's `forces_to_exclude = Muscles`, the setting of every
//! tutorial), so `τ` is what the joints' actuators — muscles, and on a floating base the
//! residuals — must supply. On the floating base of a walking model (the pelvis), `τ` is the
//! residual force and moment that RRA exists to reduce: zero for dynamics consistent with the
//! measured ground reactions.
//!
//! The frame loop reuses every buffer (`InverseDynamicsSolver`): one Newton–Euler pass and
//! one evaluation of the loads per frame, no allocation.

use crate::control::{Motion, ReferenceSample};
use crate::math::DVec;
use crate::model::loads::{LoadWorkspace, Loads};
use crate::model::rigid::{Frames, RneaScratch};
use crate::model::Model;
use std::time::Instant;

/// Inverse dynamics at every frame of a motion.
#[derive(Clone, Debug, PartialEq)]
pub struct InverseDynamics {
    /// Coordinate names, in the order of `q`.
    pub coordinates: Vec<String>,
    /// Frame times (s, the motion's own).
    pub time: Vec<f64>,
    /// `τ` per frame, in the order of `q` (N·m for a rotation, N for a translation).
    pub generalized_force: Vec<Vec<f64>>,
    /// Wall time of the frame loop (s).
    pub wall_time_s: f64,
}

impl InverseDynamics {
    /// Mean wall time per frame (µs).
    pub fn mean_us_per_frame(&self) -> f64 {
        1e6 * self.wall_time_s / self.time.len().max(1) as f64
    }

    /// Coordinate `c`'s generalized force over the frames.
    pub fn of(&self, c: usize) -> Vec<f64> {
        self.generalized_force.iter().map(|row| row[c]).collect()
    }
}

/// The per-frame work of inverse dynamics, with every buffer it needs: after construction
/// [`InverseDynamicsSolver::solve`] does not allocate.
pub(crate) struct InverseDynamicsSolver<'a> {
    model: &'a Model,
    loads: &'a Loads,
    frames: Frames<f64>,
    rnea: RneaScratch<f64>,
    load_ws: LoadWorkspace,
    sample: ReferenceSample,
    /// `τ` of the last frame (N·m or N per coordinate).
    pub tau: DVec,
}

impl<'a> InverseDynamicsSolver<'a> {
    /// Buffers for `model` under `loads`.
    pub fn new(model: &'a Model, loads: &'a Loads) -> Self {
        let n = model.dof();
        InverseDynamicsSolver {
            model,
            loads,
            frames: Frames::default(),
            rnea: RneaScratch::default(),
            load_ws: LoadWorkspace::new(loads, n),
            sample: ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] },
            tau: DVec::zeros(n),
        }
    }

    /// Frame `k` of `motion` into [`InverseDynamicsSolver::tau`].
    pub fn solve(&mut self, motion: &Motion, k: usize) {
        let tree = &self.model.tree;
        motion.sample_at(motion.time[k], &mut self.sample);
        let s = &self.sample;
        tree.frames_into(&s.q, &mut self.frames);
        tree.inverse_dynamics_into(&self.frames, &s.qd, &s.qdd, true, &mut self.rnea, self.tau.as_mut_slice());
        if !self.loads.is_empty() {
            let t = motion.time[k] - motion.time[0];
            self.loads.evaluate_into(tree, &self.frames, t, &s.qd, &mut self.load_ws);
            self.tau -= &self.load_ws.known;
            self.tau -= &self.load_ws.unknown;
        }
    }
}

/// Inverse dynamics at every frame of `motion` for `model` under `loads`.
pub(crate) fn inverse_dynamics_along(model: &Model, loads: &Loads, motion: &Motion) -> InverseDynamics {
    let frames = motion.time.len();
    let mut out = InverseDynamics {
        coordinates: motion.coordinates.clone(),
        time: motion.time.clone(),
        generalized_force: vec![vec![0.0; model.dof()]; frames],
        wall_time_s: 0.0,
    };
    let mut solver = InverseDynamicsSolver::new(model, loads);
    let clock = Instant::now();
    for (k, row) in out.generalized_force.iter_mut().enumerate() {
        solver.solve(motion, k);
        row.copy_from_slice(solver.tau.as_slice());
    }
    out.wall_time_s = clock.elapsed().as_secs_f64();
    out
}
