//! Static optimisation along a motion, as OpenSim's `StaticOptimization` (opensim.md §2):
//! at every frame `k` of the (filtered) motion,
//!
//! 1. inverse dynamics of the motion, `τ_k = M(q_k) q̈_k + c(q_k, q̇_k) + g(q_k) − τ_ext,k` (the
//!    model's Newton–Euler pass; `q̇`, `q̈` from the motion's quintic spline; `τ_ext` every
//!    external load at the frame's state and time, ground reactions included: the muscles
//!    produce what the loads do not);
//! 2. `minimise Σ aᵢ²  subject to  Σᵢ rᵢⱼ(q_k) Sᵢ aᵢ = τ_k,j,  a_min,i ≤ aᵢ ≤ 1`, `Fᵢ = aᵢ Sᵢ`,
//!    with the muscle's strength per unit activation `Sᵢ` evaluated with an **inextensible
//!    tendon** (tendon at slack length, fibre velocity from `L̇(q_k, q̇_k)`), solved by
//!    [`super::StaticOpt::solve_frame`] (warm-started active set).
//!
//! The frame loop ([`FrameSolver`]) reuses every buffer: it does not allocate (unless a
//! frame fails and its reason is recorded). Each frame's outcome is data
//! ([`FrameFailure`]), never an error.

use super::{FrameProblem, FrameSolution, Reserves, StaticOpt, StaticOptStatus};
use crate::control::{Motion, ReferenceSample};
use crate::error::FieldError;
use crate::math::DVec;
use crate::model::loads::{LoadWorkspace, Loads};
use crate::model::{Model, MuscleLimits, Workspace};
use crate::qp::QpBackend;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Settings of static optimisation along a motion (the cost is OpenSim's, Σ a²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MotionStaticOptSettings {
    /// The QP back end (default the warm-started active set, with clarabel as fallback).
    pub backend: QpBackend,
    /// Reserve actuators on the coordinates (default none); see [`Reserves`].
    pub reserves: Option<Reserves>,
}

impl MotionStaticOptSettings {
    /// The default settings with, when `optimal_force` is given, the same reserve of that
    /// optimal force (N·m, or N for a translation) on each of `n` coordinates, its control
    /// squared weighted by `weight` (default 1); checked, the error naming the field of
    /// [`Reserves`] (`optimal_force`, `weight`) with the reason.
    pub fn with_uniform_reserves(
        n: usize,
        optimal_force: Option<f64>,
        weight: Option<f64>,
    ) -> std::result::Result<Self, FieldError> {
        let settings = MotionStaticOptSettings {
            reserves: optimal_force.map(|f| Reserves { weight: weight.unwrap_or(1.0), ..Reserves::uniform(n, f) }),
            ..MotionStaticOptSettings::default()
        };
        if let Some(r) = &settings.reserves {
            r.validate(n)?;
        }
        Ok(settings)
    }

    /// Check the settings for a model with `n` coordinates.
    pub fn validate(&self, n: usize) -> crate::Result<()> {
        match &self.reserves {
            Some(r) => r.validate(n).map_err(|e| e.in_file(std::path::Path::new("static-opt settings"))),
            None => Ok(()),
        }
    }
}

/// A frame whose torque the muscles could not produce within their bounds (or whose solve
/// failed): the forces written for it are the best the solver found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameFailure {
    /// Frame index (0-based).
    pub frame: usize,
    /// Time (s).
    pub time: f64,
    /// What went wrong, with the numbers.
    pub reason: String,
}

/// Static optimisation along a motion: per frame, the inverse-dynamics torque, the forces
/// and the activations.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionStaticOpt {
    /// Muscle names (the columns of the outputs).
    pub muscle_names: Vec<String>,
    /// Coordinate names.
    pub coordinate_names: Vec<String>,
    /// Frame times (s, the motion's own times).
    pub time: Vec<f64>,
    /// The torque the muscles (and reserves) produce per frame, inverse dynamics less the
    /// external loads (N·m or N per coordinate).
    pub torque: Vec<Vec<f64>>,
    /// Muscle forces per frame (N).
    pub force: Vec<Vec<f64>>,
    /// Activations per frame (dimensionless).
    pub activation: Vec<Vec<f64>>,
    /// `max_j |Σᵢ rᵢⱼ Fᵢ + τ_r,j − τⱼ|` per frame (N·m).
    pub torque_residual: Vec<f64>,
    /// Reserve torque per frame and coordinate (N·m or N); empty without reserves.
    pub reserve_torque: Vec<Vec<f64>>,
    /// The reserves' `F_opt` per coordinate (0: none); empty without reserves.
    pub reserve_optimal_force: Vec<f64>,
    /// The frames that failed.
    pub failures: Vec<FrameFailure>,
    /// Wall time of the frame loop (s).
    pub wall_time_s: f64,
}

impl MotionStaticOpt {
    /// Mean wall time per frame (µs).
    pub fn mean_us_per_frame(&self) -> f64 {
        1e6 * self.wall_time_s / self.time.len().max(1) as f64
    }

    /// The largest torque residual over all frames (N·m).
    pub fn max_torque_residual(&self) -> f64 {
        self.torque_residual.iter().fold(0.0, |a: f64, b| a.max(*b))
    }

    /// Activations as a time series of one muscle.
    pub fn activation_of(&self, muscle: usize) -> Vec<f64> {
        self.activation.iter().map(|row| row[muscle]).collect()
    }
}

/// The limits OpenSim's static optimisation uses: `a ∈ [minimum activation, 1]` (the
/// family's floor is applied by the solver), no force limits beyond those.
pub fn opensim_limits(m: usize) -> Vec<MuscleLimits> {
    vec![
        MuscleLimits {
            a_min: 0.0,
            a_max: 1.0,
            force_min_frac: 0.0,
            force_max_frac: f64::INFINITY,
            ..MuscleLimits::default()
        };
        m
    ]
}

/// The per-frame work of static optimisation along a motion, with every buffer it needs:
/// after construction [`FrameSolver::solve`] does not allocate (a frame's outcome is in
/// [`FrameSolver::solution`]).
pub struct FrameSolver<'a> {
    model: &'a Model,
    limits: Vec<MuscleLimits>,
    ws: Workspace,
    sample: ReferenceSample,
    /// The torque the muscles must produce at the last frame, `τ_ID − τ_ext` (N·m or N per
    /// coordinate).
    pub torque: DVec,
    /// The external loads and their buffers (none: a motion without loads).
    loads: Option<(&'a Loads, LoadWorkspace)>,
    solver: StaticOpt,
    reserves: Option<Reserves>,
    /// The last frame's activations, forces and outcome.
    pub solution: FrameSolution,
    /// `max_j |Σᵢ rᵢⱼ Fᵢ − τⱼ|` of the last frame (N·m), from the moment arms directly.
    pub torque_residual: f64,
}

impl<'a> FrameSolver<'a> {
    /// Buffers for `model` without external loads.
    pub fn new(model: &'a Model, settings: &MotionStaticOptSettings) -> Self {
        Self::with_loads(model, &EMPTY_LOADS, settings)
    }

    /// Buffers for `model` under `loads` (every load acts: the muscles balance
    /// `τ_ID − τ_ext`; a load's clock is 0 at the motion's first frame).
    pub fn with_loads(model: &'a Model, loads: &'a Loads, settings: &MotionStaticOptSettings) -> Self {
        let (n, m) = (model.dof(), model.n_muscles());
        FrameSolver {
            loads: (!loads.is_empty()).then(|| (loads, LoadWorkspace::new(loads, n))),
            model,
            limits: opensim_limits(m),
            ws: Workspace::new(model),
            sample: ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] },
            torque: DVec::zeros(n),
            solver: StaticOpt::new(settings.backend),
            reserves: settings.reserves.clone(),
            solution: FrameSolution::new(m),
            torque_residual: 0.0,
        }
    }

    /// Frame `k` of `motion`: inverse dynamics, then static optimisation (warm-started from
    /// the previous frame).
    pub fn solve(&mut self, motion: &Motion, k: usize) {
        let model = self.model;
        let (n, m) = (model.dof(), model.n_muscles());
        motion.sample_at(motion.time[k], &mut self.sample);
        let s = &self.sample;
        // L, R, dL/dt and τ = M q̈ + c + g (Newton–Euler with the motion's acceleration).
        model.static_into(&s.q, &s.qd, &s.qdd, &mut self.ws, &mut self.torque);
        if let Some((loads, lw)) = &mut self.loads {
            loads.evaluate_into(&model.tree, self.ws.frames(), motion.time[k] - motion.time[0], &s.qd, lw);
            self.torque -= &lw.known;
            self.torque -= &lw.unknown;
        }
        let p = FrameProblem {
            model,
            lengths: &self.ws.kin.length,
            length_rates: &self.ws.kin.length_rate,
            moment_arms: &self.ws.kin.moment_arms,
            torque: self.torque.as_slice(),
            limits: &self.limits,
            weights: None,
            reserves: self.reserves.as_ref(),
        };
        self.solver.solve_frame(&p, &mut self.solution);
        let mut worst: f64 = 0.0;
        for j in 0..n {
            let mut t = self.solution.reserve_torque.get(j).copied().unwrap_or(0.0);
            for i in 0..m {
                t += self.ws.kin.moment_arms[(i, j)] * self.solution.force[i];
            }
            worst = worst.max((t - self.torque[j]).abs());
        }
        self.torque_residual = worst;
    }

    /// Why the last frame failed, if it did.
    pub fn failure(&self) -> Option<String> {
        match &self.solution.status {
            StaticOptStatus::Solved => None,
            StaticOptStatus::Infeasible { residual } => Some(format!(
                "the muscles cannot produce the inverse-dynamics torque at full activation: torque error {residual:.4} N·m"
            )),
            StaticOptStatus::Unbounded { muscle, force_min_n, cap_n } => Some(format!(
                "muscle {} cannot reach its minimum force {force_min_n:.2} N (strength {cap_n:.2} N)",
                self.model.muscles[*muscle].name
            )),
            StaticOptStatus::Failed(why) => Some(format!("the QP solver failed: {why}")),
        }
    }
}

/// No external loads.
static EMPTY_LOADS: Loads = Loads { items: Vec::new() };

/// Run static optimisation at every frame of `motion` for `model`, without external loads.
pub fn static_opt_along(model: &Model, motion: &Motion, settings: &MotionStaticOptSettings) -> MotionStaticOpt {
    static_opt_along_loaded(model, &EMPTY_LOADS, motion, settings)
}

/// Run static optimisation at every frame of `motion` for `model` under `loads`
/// ([`FrameSolver::with_loads`]).
pub fn static_opt_along_loaded(
    model: &Model,
    loads: &Loads,
    motion: &Motion,
    settings: &MotionStaticOptSettings,
) -> MotionStaticOpt {
    static_opt_along_until(model, loads, motion, settings, &|| false).expect("a run nobody stops finishes")
}

/// [`static_opt_along_loaded`], stopped (`None`) when `stop` says so (asked before every
/// frame; e.g. Ctrl-C in Python).
pub fn static_opt_along_until(
    model: &Model,
    loads: &Loads,
    motion: &Motion,
    settings: &MotionStaticOptSettings,
    stop: &dyn Fn() -> bool,
) -> Option<MotionStaticOpt> {
    let (n, m) = (model.dof(), model.n_muscles());
    let frames = motion.time.len();
    let mut out = MotionStaticOpt {
        muscle_names: model.muscles.iter().map(|mu| mu.name.clone()).collect(),
        coordinate_names: motion.coordinates.clone(),
        time: motion.time.clone(),
        torque: vec![vec![0.0; n]; frames],
        force: vec![vec![0.0; m]; frames],
        activation: vec![vec![0.0; m]; frames],
        torque_residual: vec![0.0; frames],
        reserve_torque: if settings.reserves.is_some() { vec![vec![0.0; n]; frames] } else { Vec::new() },
        reserve_optimal_force: settings.reserves.as_ref().map_or(Vec::new(), |r| r.optimal_force.clone()),
        failures: Vec::new(),
        wall_time_s: 0.0,
    };
    let mut fs = FrameSolver::with_loads(model, loads, settings);
    let clock = Instant::now();
    for k in 0..frames {
        if stop() {
            return None;
        }
        fs.solve(motion, k);
        out.torque[k].copy_from_slice(fs.torque.as_slice());
        out.force[k].copy_from_slice(fs.solution.force.as_slice());
        out.activation[k].copy_from_slice(fs.solution.activation.as_slice());
        out.torque_residual[k] = fs.torque_residual;
        if let Some(row) = out.reserve_torque.get_mut(k) {
            row.copy_from_slice(fs.solution.reserve_torque.as_slice());
        }
        if let Some(reason) = fs.failure() {
            out.failures.push(FrameFailure { frame: k, time: motion.time[k], reason });
        }
    }
    out.wall_time_s = clock.elapsed().as_secs_f64();
    Some(out)
}
