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
//! are data with their generalized-force directions ([`Actuator::direction_into`]).

use super::rigid::{BodyPoint, Frames, Tree};
use crate::math::Vec3;
use nalgebra::Vector3;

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
}

/// World rotation of body `b`'s frame.
fn body_rotation(tree: &Tree, f: &Frames<f64>, b: usize) -> nalgebra::Matrix3<f64> {
    let body = &tree.bodies[b];
    match &body.rotation {
        None => f.rot[body.joint],
        Some(r) => f.rot[body.joint] * r,
    }
}

impl Actuator {
    /// The generalized force per unit actuation `d(q)` (table in the module docs) into `out`
    /// (length n, overwritten), at the frames `f` of `q`.
    pub fn direction_into(&self, tree: &Tree, f: &Frames<f64>, out: &mut [f64]) {
        out.iter_mut().for_each(|x| *x = 0.0);
        match &self.kind {
            ActuatorKind::Coordinate { coordinate } => out[*coordinate] = 1.0,
            ActuatorKind::Point { body, point, point_is_global, direction, force_is_global } => {
                let b = &tree.bodies[*body];
                // A ground-fixed point acts at the body point that is there now.
                let (x, p) = if *point_is_global {
                    (*point, BodyPoint { body: *body, frame: b.joint, local: Vector3::zeros() })
                } else {
                    let p = tree.body_point(*body, point);
                    (tree.point_position(f, &p), p)
                };
                let d = if *force_is_global { *direction } else { body_rotation(tree, f, *body) * direction };
                let mut jac: Vec<Vec3<f64>> = vec![Vector3::zeros(); out.len()];
                tree.point_jacobian_into(f, &p, &x, &mut jac);
                for (o, col) in out.iter_mut().zip(&jac) {
                    *o = col.dot(&d);
                }
            }
            ActuatorKind::Torque { body_a, body_b, axis, torque_is_global } => {
                let axis_world = match (torque_is_global, body_a) {
                    (false, Some(a)) => body_rotation(tree, f, *a) * axis,
                    _ => *axis,
                };
                for (body, sign) in [(body_a, 1.0), (body_b, -1.0)] {
                    let Some(b) = body else { continue };
                    let frame = tree.bodies[*b].joint;
                    // Angular Jacobian: Σ f′_j z_j over the revolute joints moving the frame.
                    for (j, joint) in tree.joints.iter().enumerate() {
                        let Some(c) = joint.coordinate else { continue };
                        if tree.moves(j, frame) {
                            let w = joint.kind.motion(f.axis[j]).ang * f.rate[j];
                            out[c] += sign * w.dot(&axis_world);
                        }
                    }
                }
            }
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
pub fn undriven_coordinates(model: &super::Model, actuators: &Actuators, q: &[f64]) -> Vec<usize> {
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
