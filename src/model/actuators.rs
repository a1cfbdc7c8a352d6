//! Actuators other than muscles, as OpenSim models them (Actuators/CoordinateActuator.cpp,
//! PointActuator.cpp, TorqueActuator.cpp): each applies its *actuation*
//! `a = control · optimal_force` (N·m or N) through a fixed law, which makes it a column of
//! the actuation map next to the muscles' moment arms.
//!
//! | kind | applies | generalized force per unit actuation `d(q)` |
//! |---|---|---|
//! | `coordinate_actuator` | `a` on one coordinate | `e_c` |
//! | `point_actuator` | the force `a d̂` at a point of a body (`d̂` in the body, or in ground if `force_is_global`; the point in the body, or fixed in ground if `point_is_global`) | `J_pᵀ d̂_world` |
//! | `torque_actuator` | the torque `a â` on body A and `−a â` on body B (`â` in ground if `torque_is_global`, else in A) | `(J_ω,A − J_ω,B)ᵀ â_world` |
//!
//! `J_p` is the translational Jacobian of the point and `J_ω,X` the angular Jacobian of
//! body `X` (zero for ground), so `τ = a d(q)`. Controls lie in `[min_control, max_control]`
//! (OpenSim's defaults −∞ and +∞). How the tools use actuators is theirs to decide; here they
//! are data with their generalized-force directions ([`Actuator::direction_into`], all of them at
//! once with their rate in [`ActuatorMap`]).

use super::loads::Wrench;
use super::rigid::{lift, lift_m, Frames, JointKind, Tree};
use crate::math::{DMat, Dual, Mat3, Scalar, Vec3};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// What an actuator applies and where (validated: indices in range, unit vectors).
#[derive(Clone, Debug, PartialEq)]
pub enum ActuatorKind {
    /// A generalized force on one coordinate.
    Coordinate {
        /// Index in `q`.
        coordinate: usize,
    },
    /// A force at a point of a body.
    Point {
        /// The body (index in [`Tree::bodies`]).
        body: usize,
        /// The point: in the body frame, or in ground when `point_is_global` (m).
        point: Vector3<f64>,
        /// The point is fixed in ground (converted to the body at every state).
        point_is_global: bool,
        /// Unit direction of the force: in the body frame, or in ground when
        /// `force_is_global`.
        direction: Vector3<f64>,
        /// The direction is in ground.
        force_is_global: bool,
    },
    /// Equal and opposite torques on two bodies.
    Torque {
        /// Body A (`None`: ground), which receives `+a â`.
        body_a: Option<usize>,
        /// Body B (`None`: ground), which receives `−a â`.
        body_b: Option<usize>,
        /// Unit axis: in ground when `torque_is_global`, else in body A's frame.
        axis: Vector3<f64>,
        /// The axis is in ground.
        torque_is_global: bool,
    },
}

impl ActuatorKind {
    /// Name as written in problem files.
    pub fn name(&self) -> &'static str {
        match self {
            ActuatorKind::Coordinate { .. } => "coordinate_actuator",
            ActuatorKind::Point { .. } => "point_actuator",
            ActuatorKind::Torque { .. } => "torque_actuator",
        }
    }
}

/// One actuator.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    /// Unique name (among muscles and actuators).
    pub name: String,
    /// Kind and geometry.
    pub kind: ActuatorKind,
    /// Actuation per unit control (N·m or N, > 0).
    pub optimal_force: f64,
    /// Smallest control (may be −∞).
    pub min_control: f64,
    /// Largest control (may be +∞).
    pub max_control: f64,
}

/// The actuators of a problem (empty: muscles only).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Actuators {
    /// In file order.
    pub items: Vec<Actuator>,
}

impl Actuators {
    /// No actuators.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    /// Number of actuators.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// The names, in order.
    pub fn names(&self) -> Vec<String> {
        self.items.iter().map(|a| a.name.clone()).collect()
    }

    /// The `trajectory.csv` columns of the actuators of a model with tree `tree` (none without
    /// actuators): the actuation of each, `actuator_<name>_n` (a force) or `…_nm` (a moment),
    /// then the rate of each, `actuator_rate_<name>_n_s` or `…_nm_s`.
    pub(crate) fn column_names(&self, tree: &Tree) -> Vec<String> {
        let unit = |a: &Actuator| if a.unit(tree) == "N" { "n" } else { "nm" };
        let force = self.items.iter().map(|a| format!("actuator_{}_{}", a.name, unit(a)));
        let rate = self.items.iter().map(|a| format!("actuator_rate_{}_{}_s", a.name, unit(a)));
        force.chain(rate).collect()
    }
}

/// World rotation of body `b`'s frame.
fn body_rotation<T: Scalar>(tree: &Tree, f: &Frames<T>, b: usize) -> Mat3<T> {
    let body = &tree.bodies[b];
    match &body.rotation {
        None => f.rot[body.joint],
        Some(r) => f.rot[body.joint] * lift_m::<T>(r),
    }
}

impl Actuator {
    /// The generalized force per unit actuation `d(q)` (table in the module docs) into `out`
    /// (length n, overwritten), at the frames `f` of `q`. One generic function: on `f64` for
    /// `D(q)`, on dual frames (tangent `q̇`) for `d` and its rate `ḋ = (∂d/∂q) q̇` at once
    /// (the tangent part). No allocation.
    pub fn direction_into<T: Scalar>(&self, tree: &Tree, f: &Frames<T>, out: &mut [T]) {
        out.iter_mut().for_each(|x| *x = T::zero());
        match &self.kind {
            ActuatorKind::Coordinate { coordinate } => out[*coordinate] = T::one(),
            ActuatorKind::Point { body, .. } => {
                let frame = tree.bodies[*body].joint;
                let (x, d) = self.point_and_direction(tree, f).expect("a point actuator");
                // d_c = J_p,cᵀ d̂ = Σ_j f′_j (s_v,j + s_ω,j × (x − o_j)) · d̂ over the joints of c
                // moving the body ([`Tree::point_jacobian_into`], dotted at once).
                for (j, joint) in tree.joints.iter().enumerate() {
                    let Some(c) = joint.coordinate else { continue };
                    if tree.moves(j, frame) {
                        let mo = joint.kind.motion(f.axis[j]);
                        out[c] += (mo.lin + mo.ang.cross(&(x - f.origin[j]))).dot(&d) * f.rate[j];
                    }
                }
            }
            ActuatorKind::Torque { body_a, body_b, .. } => {
                let axis_world: Vec3<T> = self.torque_axis(tree, f).expect("a torque actuator");
                for (body, sign) in [(body_a, 1.0), (body_b, -1.0)] {
                    let Some(b) = body else { continue };
                    let frame = tree.bodies[*b].joint;
                    // Angular Jacobian: Σ f′_j z_j over the revolute joints moving the frame.
                    for (j, joint) in tree.joints.iter().enumerate() {
                        let Some(c) = joint.coordinate else { continue };
                        if tree.moves(j, frame) {
                            let w = joint.kind.motion(f.axis[j]).ang * f.rate[j];
                            out[c] += T::cst(sign) * w.dot(&axis_world);
                        }
                    }
                }
            }
        }
    }

    /// A point actuator's world point of application (m; a ground-fixed point acts at the
    /// body point that is there now) and unit direction; `None` for the other kinds.
    fn point_and_direction<T: Scalar>(&self, tree: &Tree, f: &Frames<T>) -> Option<(Vec3<T>, Vec3<T>)> {
        let ActuatorKind::Point { body, point, point_is_global, direction, force_is_global } = &self.kind else {
            return None;
        };
        let x: Vec3<T> =
            if *point_is_global { lift::<T>(point) } else { tree.point_position(f, &tree.body_point(*body, point)) };
        let d: Vec3<T> =
            if *force_is_global { lift::<T>(direction) } else { body_rotation(tree, f, *body) * lift::<T>(direction) };
        Some((x, d))
    }

    /// A torque actuator's world axis; `None` for the other kinds.
    fn torque_axis<T: Scalar>(&self, tree: &Tree, f: &Frames<T>) -> Option<Vec3<T>> {
        let ActuatorKind::Torque { body_a, axis, torque_is_global, .. } = &self.kind else { return None };
        Some(match (torque_is_global, body_a) {
            (false, Some(a)) => body_rotation(tree, f, *a) * lift::<T>(axis),
            _ => lift::<T>(axis),
        })
    }

    /// The body forces of an actuation `a` (N or N·m) at the frames `f`: a point actuator's
    /// force `a d̂` at its point, a torque actuator's `+a â` on body A and `−a â` on body B (a
    /// body that is ground receives nothing); none for a coordinate actuator, whose
    /// generalized force acts on its coordinate alone.
    pub(crate) fn body_wrenches(&self, tree: &Tree, f: &Frames<f64>, a: f64) -> [Option<Wrench<f64>>; 2] {
        let zero = Vector3::zeros();
        let on = |b: usize, force: Vector3<f64>, point: Vector3<f64>, torque: Vector3<f64>| {
            Some(Wrench { frame: tree.bodies[b].joint, force, point, torque, velocity: zero })
        };
        match &self.kind {
            ActuatorKind::Coordinate { .. } => [None, None],
            ActuatorKind::Point { body, .. } => {
                let (x, d) = self.point_and_direction(tree, f).expect("a point actuator");
                [on(*body, d * a, x, zero), None]
            }
            ActuatorKind::Torque { body_a, body_b, .. } => {
                let axis = self.torque_axis(tree, f).expect("a torque actuator");
                [body_a.and_then(|b| on(b, zero, zero, axis * a)), body_b.and_then(|b| on(b, zero, zero, -axis * a))]
            }
        }
    }

    /// The actuation at control `x`: `x · optimal_force` (N·m or N).
    pub(crate) fn force_at(&self, control: f64) -> f64 {
        control * self.optimal_force
    }

    /// The force window `[min_control, max_control] · optimal_force` (N·m or N; may be
    /// infinite).
    pub(crate) fn force_bounds(&self) -> (f64, f64) {
        (self.min_control * self.optimal_force, self.max_control * self.optimal_force)
    }
}

/// The actuators' generalized-force map at one state, `D(q) = [d_1 … d_k]` (n × k), and its
/// rate `Ḋ = dD/dt` along `q̇`, so that the actuators' generalized force is `τ_a = D f` and
/// its rate `τ̇_a = Ḋ f + D ḟ` (`f` the actuations, N·m or N). Reused buffers: the updates
/// allocate nothing.
#[derive(Clone, Debug)]
pub struct ActuatorMap {
    /// `D(q)` (n × k; per unit actuation: 1 or m).
    pub d: DMat,
    /// `Ḋ` along `q̇` (n × k, per second).
    pub d_rate: DMat,
    col: Vec<f64>,
    col_dual: Vec<Dual>,
}

impl ActuatorMap {
    /// Buffers for `k` actuators on `n` coordinates.
    pub fn new(n: usize, k: usize) -> Self {
        ActuatorMap {
            d: DMat::zeros(n, k),
            d_rate: DMat::zeros(n, k),
            col: vec![0.0; n],
            col_dual: vec![Dual::default(); n],
        }
    }

    /// `D(q)` at the frames `f` of `q` (`d_rate` left as it was).
    pub(crate) fn update(&mut self, actuators: &Actuators, tree: &Tree, f: &Frames<f64>) {
        for (j, a) in actuators.items.iter().enumerate() {
            a.direction_into(tree, f, &mut self.col);
            self.d.column_mut(j).copy_from_slice(&self.col);
        }
    }

    /// `D(q)` and `Ḋ` at the dual frames `f` of `q` (tangent `q̇`): the real and tangent
    /// parts of one evaluation (the real part equals [`ActuatorMap::update`]'s bit for bit).
    pub(crate) fn update_with_rate(&mut self, actuators: &Actuators, tree: &Tree, f: &Frames<Dual>) {
        for (j, a) in actuators.items.iter().enumerate() {
            a.direction_into(tree, f, &mut self.col_dual);
            for (i, x) in self.col_dual.iter().enumerate() {
                self.d[(i, j)] = x.re;
                self.d_rate[(i, j)] = x.du;
            }
        }
    }
}

/// What an actuator is for in OpenSim's workflow, as its reports judge it (spec gait.md §1,
/// §7): a residual acts on the floating base (a force along a translation of it or on its
/// body, a moment about a rotation of it or on its body against ground), a reserve on a
/// joint's coordinate; anything else is a plain actuator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorRole {
    /// A residual force on the floating base (N).
    ResidualForce,
    /// A residual moment on the floating base (N·m).
    ResidualMoment,
    /// A reserve on a joint coordinate (N·m, or N on a translation).
    Reserve,
    /// Another actuator (no best-practice limit).
    Other,
}

/// The floating base of a tree: the coordinates of the joint chain from ground to the first
/// body when that chain can translate (a free or planar joint: the pelvis of a walking
/// model), and the bodies at its end. `None` when no chain from ground to a body has a
/// translation (an arm fixed to ground).
#[derive(Clone, Debug, PartialEq)]
pub struct FloatingBase {
    /// The base's coordinates (indices in `q`).
    pub coordinates: Vec<usize>,
    /// The bodies it carries (indices in [`Tree::bodies`]).
    pub bodies: Vec<usize>,
}

/// The floating base of `tree` ([`FloatingBase`]): the first body (in body order) whose
/// frame's chain from ground carries no other body and contains a prismatic joint.
pub fn floating_base(tree: &Tree) -> Option<FloatingBase> {
    let carries_body = |j: usize| tree.bodies.iter().any(|b| b.joint == j);
    tree.bodies.iter().find_map(|b| {
        let chain: Vec<usize> = (0..tree.joints.len()).filter(|&j| tree.moves(j, b.joint)).collect();
        let root = chain.iter().all(|&j| j == b.joint || !carries_body(j));
        let translates = chain.iter().any(|&j| tree.joints[j].kind == JointKind::Prismatic);
        (root && translates).then(|| FloatingBase {
            coordinates: chain.iter().filter_map(|&j| tree.joints[j].coordinate).collect(),
            bodies: tree.bodies.iter().enumerate().filter(|(_, o)| o.joint == b.joint).map(|(i, _)| i).collect(),
        })
    })
}

/// Whether coordinate `c` of `tree` translates (its OpenSim motion type, [`crate::model::MotionType`]): its
/// generalized force is in N, else in N·m.
pub fn translational(tree: &Tree, c: usize) -> bool {
    tree.motion_types().get(c) == Some(&crate::model::MotionType::Translational)
}

impl Actuator {
    /// Its role for the best-practice limits ([`ActuatorRole`]) in a tree with floating base
    /// `base`.
    pub fn role(&self, tree: &Tree, base: Option<&FloatingBase>) -> ActuatorRole {
        let on_base_body = |b: &Option<usize>| b.is_some_and(|b| base.is_some_and(|fb| fb.bodies.contains(&b)));
        match &self.kind {
            ActuatorKind::Coordinate { coordinate } => {
                match (base.is_some_and(|fb| fb.coordinates.contains(coordinate)), translational(tree, *coordinate)) {
                    (true, true) => ActuatorRole::ResidualForce,
                    (true, false) => ActuatorRole::ResidualMoment,
                    (false, _) => ActuatorRole::Reserve,
                }
            }
            ActuatorKind::Point { body, .. } if on_base_body(&Some(*body)) => ActuatorRole::ResidualForce,
            ActuatorKind::Torque { body_a, body_b, .. }
                if (on_base_body(body_a) && body_b.is_none()) || (on_base_body(body_b) && body_a.is_none()) =>
            {
                ActuatorRole::ResidualMoment
            }
            _ => ActuatorRole::Other,
        }
    }

    /// The unit of its actuation: `N` for a force (a point actuator, a coordinate actuator on
    /// a translation), `N·m` for a moment.
    pub fn unit(&self, tree: &Tree) -> &'static str {
        match &self.kind {
            ActuatorKind::Coordinate { coordinate } if translational(tree, *coordinate) => "N",
            ActuatorKind::Point { .. } => "N",
            _ => "N·m",
        }
    }
}

/// Singular values of the column-normalised actuation map below this (relative to the
/// largest) count as zero (the central differences of the lengths are good to ~10⁻⁸).
pub const ACTUATION_RANK_TOL: f64 = 1e-6;

/// A coordinate counts as undriven when its unit vector lies farther than this from the
/// range of the actuation map (1 = orthogonal to it).
pub const UNDRIVEN_DISTANCE: f64 = 1e-6;

/// Step of the central differences of the muscle lengths (rad or m).
const LENGTH_STEP: f64 = 1e-6;

/// The coordinates nothing can drive at `q`: the rank test of the actuation map
/// `A = [−∂L/∂q | D]` (n × (m + k): how each muscle's path length changes with each
/// coordinate, and the actuators' generalized-force directions `d_i(q)`), each column scaled
/// to unit length. With `P` the orthogonal projector onto the range of `A` (its left
/// singular vectors of singular value above [`ACTUATION_RANK_TOL`] · σ_max), coordinate `i`
/// is undriven when `‖(I − P) e_i‖ > UNDRIVEN_DISTANCE`: no combination of muscle tensions
/// and actuations produces a generalized force on it alone. Empty when `A` has full row
/// rank `n`.
///
/// The muscle columns are the central differences of `L(q)` (step 10⁻⁶), not the moment
/// arms: over a non-geodesic wrap OpenSim's force model ([`super::path`]) leaves arms of
/// ~10⁻⁴ m on coordinates the length does not depend on (a floating base), which would make
/// them look driven. E.g. a floating base (pelvis translations and rotations) that only
/// muscles span between bodies: the path lengths do not change when the whole body moves, so
/// every pelvis coordinate is named.
pub(crate) fn undriven_coordinates(model: &super::Model, actuators: &Actuators, q: &[f64]) -> Vec<usize> {
    let n = model.dof();
    let mut cols: Vec<crate::math::DVec> = vec![crate::math::DVec::zeros(n); model.n_muscles()];
    let mut ws = super::Workspace::new(model);
    let zero = vec![0.0; n];
    let mut x = q.to_vec();
    for j in 0..n {
        x[j] = q[j] + LENGTH_STEP;
        model.muscle_geometry_into(&x, &zero, &mut ws);
        let plus = ws.kin.length.clone();
        x[j] = q[j] - LENGTH_STEP;
        model.muscle_geometry_into(&x, &zero, &mut ws);
        x[j] = q[j];
        for (i, c) in cols.iter_mut().enumerate() {
            c[j] = -(plus[i] - ws.kin.length[i]) / (2.0 * LENGTH_STEP);
        }
    }
    let f = model.tree.frames(q);
    let mut d = vec![0.0; n];
    for a in &actuators.items {
        a.direction_into(&model.tree, &f, &mut d);
        cols.push(crate::math::DVec::from_column_slice(&d));
    }
    let cols: Vec<_> = cols
        .into_iter()
        .filter_map(|c| {
            let norm = c.norm();
            (norm > 0.0 && norm.is_finite()).then(|| c / norm)
        })
        .collect();
    if cols.is_empty() {
        return (0..n).collect();
    }
    let a = crate::math::DMat::from_columns(&cols);
    let svd = a.svd(true, false);
    let u = svd.u.expect("left singular vectors were requested");
    let smax = svd.singular_values.max();
    let kept: Vec<usize> =
        (0..svd.singular_values.len()).filter(|&k| svd.singular_values[k] > ACTUATION_RANK_TOL * smax).collect();
    if kept.len() >= n {
        return Vec::new();
    }
    (0..n)
        .filter(|&i| {
            let in_range: f64 = kept.iter().map(|&k| u[(i, k)] * u[(i, k)]).sum();
            (1.0 - in_range).max(0.0).sqrt() > UNDRIVEN_DISTANCE
        })
        .collect()
}
