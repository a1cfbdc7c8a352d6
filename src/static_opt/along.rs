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
//!    [`super::StaticOpt::solve_frame`] (warm-started active set). With actuators other than
//!    muscles (residuals, reserves: [`crate::model::actuators`]) their controls `x_j` are
//!    unknowns too, the cost is `Σ aᵢ² + Σ x_j²` and the constraint
//!    `Σᵢ rᵢⱼ Sᵢ aᵢ + Σ_j d_j(q_k) F_opt,j x_j = τ_k` (OpenSim's cost over all actuators).
//!
//! The frame loop ([`FrameSolver`]) reuses every buffer: it does not allocate (unless a
//! frame fails and its reason is recorded). Each frame's outcome is data
//! ([`FrameFailure`]), never an error.

use super::{ActuatorColumns, FrameOptions, FrameProblem, FrameSolution, StaticOpt, StaticOptStatus};
use crate::control::{Motion, ReferenceSample};
use crate::math::DVec;
use crate::model::actuators::ActuatorMap;
use crate::model::loads::{LoadWorkspace, Loads};
use crate::model::{Actuators, Model, MuscleLimits, Workspace};
use crate::qp::QpBackend;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Settings of static optimisation along a motion (the cost is OpenSim's, Σ a² + Σ x²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionStaticOptSettings {
    /// The QP back end (default the warm-started active set, with clarabel as fallback).
    pub backend: QpBackend,
    /// Solve every `step_interval`-th frame of the motion from its first, and its last
    /// (OpenSim's StaticOptimization `step_interval`, whose tool ends on its final time;
    /// default 1, every frame; ≥ 1).
    pub step_interval: usize,
    /// OpenSim's `activation_exponent` and `use_muscle_physiology`.
    pub options: FrameOptions,
}

impl Default for MotionStaticOptSettings {
    fn default() -> Self {
        MotionStaticOptSettings { backend: QpBackend::default(), step_interval: 1, options: FrameOptions::default() }
    }
}

impl MotionStaticOptSettings {
    /// `step_interval` must be at least 1, the exponent above 1 ([`FrameOptions::validate`]).
    pub fn validate(&self) -> Result<(), crate::error::FieldError> {
        if self.step_interval == 0 {
            return Err(crate::error::FieldError::new("step_interval", "must be at least 1 (1 solves every frame)"));
        }
        self.options.validate()
    }
}

/// A frame whose torque the muscles could not produce within their bounds (or whose solve
/// failed): the forces written for it are the best the solver found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameFailure {
    /// The motion's frame index (0-based; with a `step_interval` every n-th frame is solved).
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
    /// `max_j |Σᵢ rᵢⱼ Fᵢ + (D f)_j − τⱼ|` per frame (N·m).
    pub torque_residual: Vec<f64>,
    /// The actuators' names (the columns after the muscles'; empty without actuators).
    pub actuator_names: Vec<String>,
    /// Their controls `x` per frame (dimensionless; empty rows without actuators).
    pub actuator_control: Vec<Vec<f64>>,
    /// Their actuations `x F_opt` per frame (N·m or N).
    pub actuator_force: Vec<Vec<f64>>,
    /// Their generalized force `D(q) f` per frame and coordinate (N·m or N); empty without
    /// actuators.
    pub actuator_torque: Vec<Vec<f64>>,
    /// Each muscle's path length `L` per frame (m), from the frame's geometry pass.
    pub muscle_length_m: Vec<Vec<f64>>,
    /// Each muscle's path lengthening rate `L̇` per frame (m/s), from the same pass.
    pub muscle_length_rate_m_s: Vec<Vec<f64>>,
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
    pub(crate) fn activation_of(&self, muscle: usize) -> Vec<f64> {
        self.activation.iter().map(|row| row[muscle]).collect()
    }
}

/// The limits OpenSim's static optimisation uses: `a ∈ [minimum activation, 1]` (the
/// family's floor is applied by the solver), no force limits beyond those.
pub(crate) fn opensim_limits(m: usize) -> Vec<MuscleLimits> {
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
    options: FrameOptions,
    ws: Workspace,
    sample: ReferenceSample,
    /// The torque the muscles must produce at the last frame, `τ_ID − τ_ext` (N·m or N per
    /// coordinate).
    pub torque: DVec,
    /// The external loads and their buffers (none: a motion without loads).
    loads: Option<(&'a Loads, LoadWorkspace)>,
    solver: StaticOpt,
    actuators: &'a Actuators,
    /// `D(q)` of the actuators at the last frame.
    map: ActuatorMap,
    /// The last frame's activations, forces and outcome.
    pub solution: FrameSolution,
    /// `max_j |Σᵢ rᵢⱼ Fᵢ + (D f)_j − τⱼ|` of the last frame (N·m), from the moment arms
    /// directly.
    pub torque_residual: f64,
    /// Per coordinate, what the last frame's muscles and actuators left of `τ`:
    /// `τⱼ − Σᵢ rᵢⱼ Fᵢ − (D f)_j` (N·m or N).
    pub unmet: DVec,
}

/// How many coordinates a failed frame's message names (the largest unmet torques).
pub const UNMET_LISTED: usize = 3;

/// No actuators.
static NO_ACTUATORS: Actuators = Actuators { items: Vec::new() };

impl<'a> FrameSolver<'a> {
    /// Buffers for `model` (muscles only, without external loads).
    pub fn new(model: &'a Model, settings: &MotionStaticOptSettings) -> Self {
        Self::with(model, &NO_ACTUATORS, &EMPTY_LOADS, settings)
    }

    /// Buffers for `model` with the actuators `actuators` (their controls are unknowns too)
    /// under `loads` (every load acts: the muscles and actuators balance `τ_ID − τ_ext`; a
    /// load's clock is 0 at the motion's first frame).
    pub fn with(
        model: &'a Model,
        actuators: &'a Actuators,
        loads: &'a Loads,
        settings: &MotionStaticOptSettings,
    ) -> Self {
        let (n, m) = (model.dof(), model.n_muscles());
        FrameSolver {
            loads: (!loads.is_empty()).then(|| (loads, LoadWorkspace::new(loads, n))),
            model,
            limits: opensim_limits(m),
            options: settings.options,
            ws: Workspace::new(model),
            sample: ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] },
            torque: DVec::zeros(n),
            solver: StaticOpt::new(settings.backend),
            actuators,
            map: ActuatorMap::new(n, actuators.len()),
            solution: FrameSolution::new(m),
            torque_residual: 0.0,
            unmet: DVec::zeros(n),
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
        let actuators = (!self.actuators.is_empty()).then(|| {
            self.map.update(self.actuators, &model.tree, self.ws.frames());
            ActuatorColumns { actuators: self.actuators, map: &self.map.d }
        });
        let p = FrameProblem {
            model,
            lengths: &self.ws.kin.length,
            length_rates: &self.ws.kin.length_rate,
            moment_arms: &self.ws.kin.moment_arms,
            torque: self.torque.as_slice(),
            limits: &self.limits,
            weights: None,
            actuators,
            options: self.options,
        };
        self.solver.solve_frame(&p, &mut self.solution);
        let mut worst: f64 = 0.0;
        for j in 0..n {
            let mut t = self.solution.actuator_torque.get(j).copied().unwrap_or(0.0);
            for i in 0..m {
                t += self.ws.kin.moment_arms[(i, j)] * self.solution.force[i];
            }
            self.unmet[j] = self.torque[j] - t;
            worst = worst.max((t - self.torque[j]).abs());
        }
        self.torque_residual = worst;
    }

    /// The muscles at full activation and the actuators at a control bound in the last frame
    /// (within 10⁻⁶), as OpenSim lists them for a model that "appears too weak".
    fn at_bounds(&self) -> String {
        let sol = &self.solution;
        let near = |x: f64, b: f64| b.is_finite() && (x - b).abs() <= 1e-6 * (1.0 + b.abs());
        let muscles = self.model.muscles.iter().zip(sol.activation.iter()).filter(|(_, a)| near(**a, 1.0));
        let actuators = self
            .actuators
            .items
            .iter()
            .zip(sol.actuator_control.iter())
            .filter(|(a, x)| near(**x, a.min_control) || near(**x, a.max_control));
        let names: Vec<&str> =
            muscles.map(|(mu, _)| mu.name.as_str()).chain(actuators.map(|(a, _)| a.name.as_str())).collect();
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        }
    }

    /// The coordinates whose torque the last frame left unmet (beyond 10⁻⁶ relative), the
    /// largest first (at most [`UNMET_LISTED`]), with what was left and what was asked.
    fn unmet_coordinates(&self) -> String {
        let names = self.model.tree.coordinate_names();
        let unit = |j: usize| if crate::model::actuators::translational(&self.model.tree, j) { "N" } else { "N·m" };
        let mut short: Vec<usize> =
            (0..self.unmet.len()).filter(|&j| self.unmet[j].abs() > 1e-6 * (1.0 + self.torque[j].abs())).collect();
        short.sort_by(|&a, &b| self.unmet[b].abs().total_cmp(&self.unmet[a].abs()));
        let listed: Vec<String> = short
            .iter()
            .take(UNMET_LISTED)
            .map(|&j| format!("{}: {:.2} of {:.2} {} unmet", names[j], self.unmet[j], self.torque[j], unit(j)))
            .collect();
        let more = short.len().saturating_sub(UNMET_LISTED);
        if more > 0 {
            format!("{} and {more} more", listed.join(", "))
        } else {
            listed.join(", ")
        }
    }

    /// The coordinate with the largest unmet torque.
    fn worst_coordinate(&self) -> String {
        let j = (0..self.unmet.len()).max_by(|&a, &b| self.unmet[a].abs().total_cmp(&self.unmet[b].abs())).unwrap_or(0);
        self.model.tree.coordinate_names().get(j).cloned().unwrap_or_default()
    }

    /// Why the last frame failed, if it did.
    pub fn failure(&self) -> Option<String> {
        match &self.solution.status {
            StaticOptStatus::Solved => None,
            StaticOptStatus::Infeasible { residual } if self.actuators.is_empty() => Some(format!(
                "the muscles cannot produce the inverse-dynamics torque at full activation: torque error {residual:.4} N·m \
                 ({}; at full activation: {}); add a residual or reserve actuator on {} (`--reserves`, or a CoordinateActuator in an \
                 `--actuators` file) or strengthen its muscles",
                self.unmet_coordinates(),
                self.at_bounds(),
                self.worst_coordinate()
            )),
            StaticOptStatus::Infeasible { residual } => Some(format!(
                "the muscles and actuators cannot produce the inverse-dynamics torque within their bounds: torque error \
                 {residual:.4} N·m ({}; at a bound: {}); widen those actuators' controls, raise their optimal force or \
                 add a reserve on {}",
                self.unmet_coordinates(),
                self.at_bounds(),
                self.worst_coordinate()
            )),
            StaticOptStatus::Unbounded { muscle, force_min_n, cap_n } => Some(format!(
                "muscle {} cannot reach its minimum force {force_min_n:.2} N (strength {cap_n:.2} N)",
                self.model.muscles[*muscle].name
            )),
            StaticOptStatus::Failed(why) => Some(format!("the QP solver failed: {why}")),
        }
    }
}

/// The frames an analysis with OpenSim's `step_interval` visits among `frames`: every n-th
/// from the first, and the last (OpenSim's tools end on their final time).
pub(crate) fn picked_frames(frames: usize, step_interval: usize) -> Vec<usize> {
    let mut picked: Vec<usize> = (0..frames).step_by(step_interval.max(1)).collect();
    if frames > 0 && picked.last() != Some(&(frames - 1)) {
        picked.push(frames - 1);
    }
    picked
}

/// No external loads.
static EMPTY_LOADS: Loads = Loads { items: Vec::new() };

/// Run static optimisation at every frame of `motion` for `model` (muscles only, without
/// external loads).
pub fn static_opt_along(model: &Model, motion: &Motion, settings: &MotionStaticOptSettings) -> MotionStaticOpt {
    static_opt_along_until(model, &NO_ACTUATORS, &EMPTY_LOADS, motion, settings, &|| false)
        .expect("a run nobody stops finishes")
}

/// Static optimisation at every frame of `motion` for `model` with `actuators` under `loads`
/// ([`FrameSolver::with`]), stopped (`None`) when `stop` says so (asked before every frame;
/// e.g. Ctrl-C in Python).
pub fn static_opt_along_until(
    model: &Model,
    actuators: &Actuators,
    loads: &Loads,
    motion: &Motion,
    settings: &MotionStaticOptSettings,
    stop: &dyn Fn() -> bool,
) -> Option<MotionStaticOpt> {
    let (n, m, na) = (model.dof(), model.n_muscles(), actuators.len());
    let picked = picked_frames(motion.time.len(), settings.step_interval);
    let frames = picked.len();
    let per_actuator = |len: usize| if na > 0 { vec![vec![0.0; len]; frames] } else { Vec::new() };
    let mut out = MotionStaticOpt {
        muscle_names: model.muscles.iter().map(|mu| mu.name.clone()).collect(),
        coordinate_names: motion.coordinates.clone(),
        time: picked.iter().map(|&k| motion.time[k]).collect(),
        torque: vec![vec![0.0; n]; frames],
        force: vec![vec![0.0; m]; frames],
        activation: vec![vec![0.0; m]; frames],
        torque_residual: vec![0.0; frames],
        actuator_names: actuators.items.iter().map(|a| a.name.clone()).collect(),
        actuator_control: per_actuator(na),
        actuator_force: per_actuator(na),
        actuator_torque: per_actuator(n),
        muscle_length_m: vec![vec![0.0; m]; frames],
        muscle_length_rate_m_s: vec![vec![0.0; m]; frames],
        failures: Vec::new(),
        wall_time_s: 0.0,
    };
    let mut fs = FrameSolver::with(model, actuators, loads, settings);
    let clock = Instant::now();
    for (r, &k) in picked.iter().enumerate() {
        if stop() {
            return None;
        }
        fs.solve(motion, k);
        out.torque[r].copy_from_slice(fs.torque.as_slice());
        out.force[r].copy_from_slice(fs.solution.force.as_slice());
        out.activation[r].copy_from_slice(fs.solution.activation.as_slice());
        out.torque_residual[r] = fs.torque_residual;
        out.muscle_length_m[r].copy_from_slice(fs.ws.kin.length.as_slice());
        out.muscle_length_rate_m_s[r].copy_from_slice(fs.ws.kin.length_rate.as_slice());
        if let Some(row) = out.actuator_control.get_mut(r) {
            row.copy_from_slice(fs.solution.actuator_control.as_slice());
            out.actuator_force[r].copy_from_slice(fs.solution.actuator_force.as_slice());
            out.actuator_torque[r].copy_from_slice(fs.solution.actuator_torque.as_slice());
        }
        if let Some(reason) = fs.failure() {
            out.failures.push(FrameFailure { frame: k, time: motion.time[k], reason });
        }
    }
    out.wall_time_s = clock.elapsed().as_secs_f64();
    Some(out)
}
