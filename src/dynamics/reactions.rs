//! Joint reactions along a motion, as OpenSim's `JointReaction` analysis (gait.md §5;
//! opensim-core `Analyses/JointReaction.cpp`, Simbody's
//! `SimbodyMatterSubsystem::calcMobilizerReactionForces`).
//!
//! At each frame, given the actuation of every muscle (tendon force, N) and every other
//! actuator (N or N·m) — from a static optimisation, a closed-loop run or a file:
//!
//! 1. **Accelerations** of forward dynamics under those forces, as OpenSim's AnalyzeTool
//!    realizes its state:
//!    `q̈ = M(q)⁻¹ (Rᵀ F_m + D(q) f + τ_ext(t, q, q̇) − c(q, q̇) − g(q))`,
//!    which is the motion's own `q̈` wherever the forces meet it (a solved static-optimisation
//!    frame); [`JointReactions::acceleration_gap`] says how far they are from it otherwise.
//! 2. **Newton–Euler from the leaves to the root** (`Tree::inverse_dynamics_applied_into`)
//!    with every body force: gravity, each muscle's tension along its path (each path and
//!    tangent point pulled toward its neighbours, `model::Geometry::tension_forces_into`),
//!    point and torque actuators, external loads (`model::Load::body_wrench`). What a
//!    joint passes to the subtree it carries, `W = Σ_subtree (inertial − applied)`, is the
//!    reaction on its child body. Forces that act on coordinates rather than bodies
//!    (coordinate actuators — reserves —, coordinate limit forces, a moving path point's
//!    motion along its body, a constant-moment-arm muscle) are carried across the joint and
//!    so are part of `W`, as in Simbody ("generalized forces applied at the mobilities end up
//!    included in the reaction forces").
//! 3. **Reported** as OpenSim does: on the child, the force `F` and the moment about the
//!    origin of the joint's child frame M, `n_M = n_o + (o − p_M) × F`; on the parent, `−F`
//!    and `−n_M − (p_M − p_F) × F` about the origin of its parent frame F; each expressed in
//!    ground, the child or the parent body (or any body), with that origin's position in the
//!    same frame. Columns `<joint>_on_<body>_in_<frame>_{fx,fy,fz,mx,my,mz,px,py,pz}`.

use crate::control::{Motion, ReferenceSample};
use crate::math::{DMat, DVec, Vec3};
use crate::model::actuators::ActuatorMap;
use crate::model::loads::{LoadScratch, LoadWorkspace, Loads};
use crate::model::path::PathScratch;
use crate::model::rigid::{CrbaScratch, Frames, RneaScratch, Tree};
use crate::model::{Actuators, Model, Placement, Workspace, GROUND};
use nalgebra::Vector3;
use std::time::Instant;

/// Which body of a joint the reaction acts on (OpenSim's `apply_on_bodies`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReactionSide {
    /// The child body, at the joint's child frame M.
    Child,
    /// The parent body, at the joint's parent frame F.
    Parent,
}

/// The frame a reaction is expressed in (OpenSim's `express_in_frame`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReactionFrame {
    /// The world.
    Ground,
    /// The joint's child body.
    Child,
    /// The joint's parent body.
    Parent,
    /// Any body (index in the tree's bodies).
    Body(usize),
}

/// One reaction to report: a joint (index in [`Model::joints`]), the body it acts on and the
/// frame it is expressed in.
#[derive(Clone, Debug, PartialEq)]
pub struct ReactionRequest {
    /// The joint.
    pub joint: usize,
    /// On its child or its parent.
    pub on: ReactionSide,
    /// Expressed in.
    pub frame: ReactionFrame,
}

/// The nine columns of one reaction, in OpenSim's order: force (N), moment (N·m), point (m).
pub const REACTION_COMPONENTS: [&str; 9] = ["fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz"];

impl ReactionRequest {
    /// Parse `SPEC`: `all`, or a comma list of `JOINT[:child|parent[:ground|child|parent|BODY]]`
    /// (default `child` and `ground`, as OpenSim's); `all:ON:FRAME` applies one choice to
    /// every joint. Names are the model's joints ([`Model::joints`]) and bodies.
    pub fn parse_list(spec: &str, model: &Model) -> std::result::Result<Vec<ReactionRequest>, String> {
        let joints = || model.joints.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ");
        let mut out = Vec::new();
        for item in spec.split(',').map(str::trim) {
            if item.is_empty() {
                return Err(format!("an empty entry in `{spec}` (expected JOINT[:child|parent[:FRAME]], or all)"));
            }
            let parts: Vec<&str> = item.split(':').map(str::trim).collect();
            if parts.len() > 3 {
                return Err(format!("`{item}` has {} parts; expected JOINT[:child|parent[:FRAME]]", parts.len()));
            }
            let on = match parts.get(1).map(|s| s.to_ascii_lowercase()) {
                None => ReactionSide::Child,
                Some(s) if s == "child" => ReactionSide::Child,
                Some(s) if s == "parent" => ReactionSide::Parent,
                Some(s) => return Err(format!("`{item}`: `{s}` is not a side (child or parent)")),
            };
            let frame = match parts.get(2).copied() {
                None => ReactionFrame::Ground,
                Some(s) if s.eq_ignore_ascii_case(GROUND) => ReactionFrame::Ground,
                Some(s) if s.eq_ignore_ascii_case("child") => ReactionFrame::Child,
                Some(s) if s.eq_ignore_ascii_case("parent") => ReactionFrame::Parent,
                Some(s) => {
                    let body = s.trim_start_matches("/bodyset/");
                    match model.tree.bodies.iter().position(|b| b.name == body) {
                        Some(b) => ReactionFrame::Body(b),
                        None => {
                            let bodies: Vec<&str> = model.tree.bodies.iter().map(|b| b.name.as_str()).collect();
                            return Err(format!(
                                "`{item}`: `{s}` is not a frame (ground, child, parent or a body: {})",
                                bodies.join(", ")
                            ));
                        }
                    }
                }
            };
            if parts[0].eq_ignore_ascii_case("all") {
                out.extend((0..model.joints.len()).map(|joint| ReactionRequest { joint, on, frame }));
                continue;
            }
            let joint = model
                .joints
                .iter()
                .position(|j| j.name == parts[0])
                .ok_or_else(|| format!("`{}` is not a joint of the model (its joints: {})", parts[0], joints()))?;
            out.push(ReactionRequest { joint, on, frame });
        }
        Ok(out)
    }

    /// OpenSim's label root `<joint>_on_<body>_in_<frame>`.
    pub fn label(&self, model: &Model) -> String {
        let j = &model.joints[self.joint];
        let on = match self.on {
            ReactionSide::Child => &j.child_name,
            ReactionSide::Parent => &j.parent_name,
        };
        let frame = match self.frame {
            ReactionFrame::Ground => GROUND,
            ReactionFrame::Child => &j.child_name,
            ReactionFrame::Parent => &j.parent_name,
            ReactionFrame::Body(b) => &model.tree.bodies[b].name,
        };
        format!("{}_on_{on}_in_{frame}", j.name)
    }

    /// The placement of the frame the reaction is expressed in.
    fn placement<'m>(&self, model: &'m Model, bodies: &'m [Placement]) -> std::borrow::Cow<'m, Placement> {
        let j = &model.joints[self.joint];
        match self.frame {
            ReactionFrame::Ground => std::borrow::Cow::Owned(Placement::ground()),
            ReactionFrame::Child => std::borrow::Cow::Borrowed(&j.child_body),
            ReactionFrame::Parent => std::borrow::Cow::Borrowed(&j.parent_body),
            ReactionFrame::Body(b) => std::borrow::Cow::Borrowed(&bodies[b]),
        }
    }
}

/// Every column label of `requests` (nine each, [`REACTION_COMPONENTS`]).
pub(crate) fn reaction_labels(requests: &[ReactionRequest], model: &Model) -> Vec<String> {
    requests
        .iter()
        .flat_map(|r| {
            let root = r.label(model);
            REACTION_COMPONENTS.iter().map(move |c| format!("{root}_{c}"))
        })
        .collect()
}

/// The actuation of every muscle and actuator at some times (from a static optimisation, a
/// closed-loop run or a table).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ActuationRows {
    /// Times (s, the motion's own).
    pub time: Vec<f64>,
    /// Muscle tendon forces per row (N), in the model's muscle order.
    pub muscle: Vec<Vec<f64>>,
    /// Actuations per row (N or N·m), in the actuators' order (empty rows without actuators).
    pub actuator: Vec<Vec<f64>>,
}

/// Joint reactions at the rows of an `ActuationRows`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointReactions {
    /// Column labels, nine per request (`reaction_labels`).
    pub labels: Vec<String>,
    /// Times (s).
    pub time: Vec<f64>,
    /// Per row, nine values per request: N, N·m, m.
    pub values: Vec<Vec<f64>>,
    /// Per row, `max_j |q̈_j − q̈_motion,j|` (rad/s² or m/s²): how far the forces are from
    /// reproducing the motion (zero to round-off for a solved static-optimisation frame).
    pub acceleration_gap: Vec<f64>,
    /// Wall time of the frame loop (s).
    pub wall_time_s: f64,
}

impl JointReactions {
    /// Mean wall time per frame (µs).
    pub fn mean_us_per_frame(&self) -> f64 {
        1e6 * self.wall_time_s / self.time.len().max(1) as f64
    }

    /// Per reaction (in request order): its label root and its force magnitude `|F|` per row
    /// (N).
    pub(crate) fn force_magnitudes(&self) -> Vec<(String, Vec<f64>)> {
        let w = REACTION_COMPONENTS.len();
        (0..self.labels.len() / w)
            .map(|k| {
                let root = self.labels[w * k].trim_end_matches("_fx").to_string();
                let mag = self.values.iter().map(|row| Vector3::new(row[w * k], row[w * k + 1], row[w * k + 2]).norm());
                (root, mag.collect())
            })
            .collect()
    }
}

/// The per-frame work of joint reactions, with its buffers.
pub struct ReactionSolver<'a> {
    model: &'a Model,
    actuators: &'a Actuators,
    loads: &'a Loads,
    requests: &'a [ReactionRequest],
    ws: Workspace,
    load_ws: LoadWorkspace,
    load_scratch: LoadScratch<f64>,
    map: ActuatorMap,
    path: PathScratch<f64>,
    nodes: Vec<(Option<usize>, Vector3<f64>, Vector3<f64>)>,
    applied: Vec<(Vec3<f64>, Vec3<f64>)>,
    rnea: RneaScratch<f64>,
    crba: CrbaScratch,
    frames: Frames<f64>,
    mass: DMat,
    chol: DMat,
    bias: DVec,
    zero: Vec<f64>,
    tau: Vec<f64>,
    /// Every body's own frame (for reactions expressed in a named body).
    bodies: Vec<Placement>,
    /// `q̈` of the last frame (forward dynamics under the given forces).
    pub acceleration: DVec,
}

impl<'a> ReactionSolver<'a> {
    /// Buffers for the reactions `requests` of `model` with `actuators` under `loads`.
    pub fn new(model: &'a Model, actuators: &'a Actuators, loads: &'a Loads, requests: &'a [ReactionRequest]) -> Self {
        let n = model.dof();
        let bodies = model
            .tree
            .bodies
            .iter()
            .map(|b| Placement {
                frame: Some(b.joint),
                origin: b.origin,
                rotation: b.rotation.unwrap_or_else(nalgebra::Matrix3::identity),
            })
            .collect();
        ReactionSolver {
            model,
            actuators,
            loads,
            requests,
            ws: Workspace::new(model),
            load_ws: LoadWorkspace::new(loads, n),
            load_scratch: LoadScratch::new(n),
            map: ActuatorMap::new(n, actuators.len()),
            path: PathScratch::default(),
            nodes: Vec::new(),
            applied: vec![(Vec3::zeros(), Vec3::zeros()); model.tree.joints.len()],
            rnea: RneaScratch::default(),
            crba: CrbaScratch::default(),
            frames: Frames::default(),
            mass: DMat::zeros(n, n),
            chol: DMat::zeros(n, n),
            bias: DVec::zeros(n),
            zero: vec![0.0; n],
            tau: vec![0.0; n],
            bodies,
            acceleration: DVec::zeros(n),
        }
    }

    /// The reactions at `(q, q̇)` and load time `t_load` (s, the loads' clock)
    /// under the muscle forces `muscle_force` (N) and the actuations `actuator_force`, nine
    /// values per request into `out`. An error when `M(q)` is singular (no forward dynamics).
    pub fn solve(
        &mut self,
        t_load: f64,
        q: &[f64],
        qd: &[f64],
        muscle_force: &[f64],
        actuator_force: &[f64],
        out: &mut [f64],
    ) -> std::result::Result<(), String> {
        let model = self.model;
        let tree: &Tree = &model.tree;
        // L, R and c + g (Newton–Euler at q̈ = 0) on real numbers, then M.
        model.static_into(q, qd, &self.zero, &mut self.ws, &mut self.bias);
        self.frames.clone_from(self.ws.frames());
        let f = &self.frames;
        tree.mass_matrix_into(f, &mut self.crba, &mut self.mass);
        // Forward dynamics: M q̈ = Rᵀ F + D f + τ_ext − (c + g), solved in place (no allocation).
        let rhs = &mut self.acceleration;
        rhs.copy_from(&self.bias);
        rhs.neg_mut();
        rhs.gemv_tr(
            1.0,
            &self.ws.kin.moment_arms,
            &nalgebra::DVectorView::from_slice(muscle_force, muscle_force.len()),
            1.0,
        );
        if !self.actuators.is_empty() {
            self.map.update(self.actuators, tree, f);
            rhs.gemv(1.0, &self.map.d, &nalgebra::DVectorView::from_slice(actuator_force, actuator_force.len()), 1.0);
        }
        if !self.loads.is_empty() {
            self.loads.evaluate_into(tree, f, t_load, qd, &mut self.load_ws);
            *rhs += &self.load_ws.known;
            *rhs += &self.load_ws.unknown;
        }
        if !crate::math::cholesky_into(&self.mass, &mut self.chol) {
            return Err(
                "the mass matrix is singular at this posture: forward dynamics, and so the reactions, are undefined"
                    .to_string(),
            );
        }
        crate::math::cholesky_solve_in_place(&self.chol, rhs);
        // Body forces on every frame, as (force, moment about the frame's origin).
        for a in self.applied.iter_mut() {
            *a = (Vec3::zeros(), Vec3::zeros());
        }
        let applied = &mut self.applied;
        let mut add = |frame: usize, force: Vec3<f64>, point: Vec3<f64>, torque: Vec3<f64>| {
            let (fa, na) = &mut applied[frame];
            *fa += force;
            *na += (point - f.origin[frame]).cross(&force) + torque;
        };
        for (mu, tension) in model.muscles.iter().zip(muscle_force) {
            if mu.geometry.tension_forces_into(q, f, &mut self.path, &mut self.nodes) {
                for (frame, x, dir) in &self.nodes {
                    if let Some(fr) = frame {
                        add(*fr, dir * *tension, *x, Vec3::zeros());
                    }
                }
            }
        }
        for (act, a) in self.actuators.items.iter().zip(actuator_force) {
            for w in act.body_wrenches(tree, f, *a).into_iter().flatten() {
                add(w.frame, w.force, w.point, w.torque);
            }
        }
        for load in &self.loads.items {
            if let Some(w) = load.body_wrench(tree, f, t_load, qd, &mut self.load_scratch) {
                add(w.frame, w.force, w.point, w.torque);
            }
        }
        tree.inverse_dynamics_applied_into(
            f,
            qd,
            self.acceleration.as_slice(),
            true,
            Some(&self.applied),
            &mut self.rnea,
            &mut self.tau,
        );
        for (r, chunk) in self.requests.iter().zip(out.chunks_mut(REACTION_COMPONENTS.len())) {
            let joint = &model.joints[r.joint];
            let (force, moment_o) = self.rnea.transmitted(joint.subtree);
            let (_, p_m) = joint.child_frame.world(f);
            let moment_m = moment_o + (f.origin[joint.subtree] - p_m).cross(&force);
            let (force, moment, point) = match r.on {
                ReactionSide::Child => (force, moment_m, p_m),
                ReactionSide::Parent => {
                    let (_, p_f) = joint.parent_frame.world(f);
                    (-force, -moment_m - (p_m - p_f).cross(&force), p_f)
                }
            };
            let (rot, origin) = r.placement(model, &self.bodies).world(f);
            let rt = rot.transpose();
            let (fx, mx, px) = (rt * force, rt * moment, rt * (point - origin));
            chunk.copy_from_slice(&[fx.x, fx.y, fx.z, mx.x, mx.y, mx.z, px.x, px.y, px.z]);
        }
        Ok(())
    }
}

/// The joint reactions of `requests` at every row of `forces` along `motion` (its `q`, `q̇`
/// at the rows' times; the loads' clock 0 at the motion's first frame), for `model` with
/// `actuators` under `loads`. An error names the first time at which forward dynamics is
/// undefined.
pub(crate) fn joint_reactions_along(
    model: &Model,
    actuators: &Actuators,
    loads: &Loads,
    motion: &Motion,
    requests: &[ReactionRequest],
    forces: &ActuationRows,
) -> std::result::Result<JointReactions, String> {
    let n = model.dof();
    let width = REACTION_COMPONENTS.len() * requests.len();
    let mut out = JointReactions {
        labels: reaction_labels(requests, model),
        time: forces.time.clone(),
        values: vec![vec![0.0; width]; forces.time.len()],
        acceleration_gap: vec![0.0; forces.time.len()],
        wall_time_s: 0.0,
    };
    let mut solver = ReactionSolver::new(model, actuators, loads, requests);
    let mut sample = ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
    let no_actuation: Vec<f64> = Vec::new();
    let t0 = motion.time.first().copied().unwrap_or(0.0);
    let clock = Instant::now();
    for (r, &t) in forces.time.iter().enumerate() {
        motion.sample_at(t, &mut sample);
        let act = forces.actuator.get(r).unwrap_or(&no_actuation);
        solver
            .solve(t - t0, &sample.q, &sample.qd, &forces.muscle[r], act, &mut out.values[r])
            .map_err(|e| format!("at t = {t} s: {e}"))?;
        out.acceleration_gap[r] =
            solver.acceleration.iter().zip(&sample.qdd).fold(0.0, |m: f64, (a, b)| m.max((a - b).abs()));
    }
    out.wall_time_s = clock.elapsed().as_secs_f64();
    Ok(out)
}
