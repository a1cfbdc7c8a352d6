//! Muscle-path geometry: path length `L(q)` and moment arms `R(q)` (`−∂L/∂q`, or OpenSim's
//! force model over a wrap that is not a geodesic).
//!
//! A *path* muscle is a polyline through points fixed to ground or to a joint frame; its
//! length is the sum of its segment lengths. A point may be *conditional* (on the path only
//! while a coordinate lies in a range, OpenSim's `ConditionalPathPoint`) or *moving* (its
//! local coordinates are functions of coordinates, OpenSim's `MovingPathPoint`). Where the
//! straight path would cut through a wrapping obstacle ([`wrap`]), the obstacle
//! inserts two tangent points fixed (at this configuration) to its body and the arc between
//! them on its surface.
//!
//! For a point `p` carried by frame `f`, `∂p/∂q_c = Σ_j f′_j (s_v,j + s_ω,j × (p − o_j))`
//! (the joint's motion subspace, [`crate::model::rigid::JointKind::motion`], times `dθ_j/dq_c`) for
//! every joint `j` driven by `c` on the path from ground to `f`, plus `R_f ∂ℓ/∂q_c` for a
//! moving point with local coordinates `ℓ(q)`. With `ê_in`, `ê_out` the unit vectors of the
//! straight segments into and out of a point, its weight is `w = ê_in − ê_out` and
//! `∂L/∂q_c = Σ_points w · ∂p/∂q_c`. A wrap's tangent points enter with only their straight
//! neighbour, held fixed on the obstacle's body: OpenSim's force model (a unit tension along
//! the straight segments, its `computeMomentArm`). For a geodesic wrap (the exact cylinder
//! helix, the sphere's great circle) the envelope theorem makes that `−∂L/∂q`; over
//! OpenSim's cylinder heights and ellipsoid plane it is not, in OpenSim as here (see
//! [`wrap::Wrapping`]). Evaluated on dual numbers (the tangent points moving exactly)
//! this gives `dL/dt` and `dR/dt`.
//!
//! A *constant-moment-arm* muscle has `L(q) = L₀ − Σ_j r_j q_j`, so `R = r`.

use crate::model::function::CoordinateFunction;
use crate::model::rigid::{Frames, Tree};
pub mod wrap;
mod wrapping;

use crate::math::{Scalar, Vec3};
use nalgebra::Vector3;
use wrap::{PathWrap, Wrapping};
use wrapping::WrapScratch;

/// How a path point is placed in its frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum PointKind {
    /// Fixed at `local`.
    #[default]
    Fixed,
    /// Fixed at `local`, on the path only while `lo ≤ function(q[coordinate]) ≤ hi`
    /// (`coordinate = None`: the function is a constant).
    Conditional {
        /// Index in `q` of the coordinate the condition reads.
        coordinate: Option<usize>,
        /// The value tested as a function of that coordinate (a coupled coordinate's function).
        function: CoordinateFunction,
        /// Lower bound (inclusive).
        lo: f64,
        /// Upper bound (inclusive).
        hi: f64,
    },
    /// Local coordinates `ℓ_k = f_k(q[c_k])` for k = x, y, z (in the body frame, mapped to
    /// the joint frame by `origin + rotation ·`).
    Moving {
        /// Per axis: coordinate index (`None` = constant) and function.
        axes: Box<[(Option<usize>, CoordinateFunction); 3]>,
        /// Body-frame origin in the joint frame (m).
        origin: Vector3<f64>,
        /// Body-frame orientation in the joint frame.
        rotation: nalgebra::Matrix3<f64>,
    },
}

/// A path point: fixed to ground (`frame = None`, world coordinates) or to joint frame `f`
/// (coordinates in that joint frame, m; a body's offset and orientation are folded in).
#[derive(Clone, Debug, PartialEq)]
pub struct PathPoint {
    /// Carrying joint frame; `None` for ground.
    pub frame: Option<usize>,
    /// Coordinates in the carrying frame (m) (for a moving point: at q = 0).
    pub local: Vector3<f64>,
    /// Fixed, conditional or moving.
    pub kind: PointKind,
}

impl PathPoint {
    /// A point fixed in its frame.
    pub fn fixed(frame: Option<usize>, local: Vector3<f64>) -> Self {
        PathPoint { frame, local, kind: PointKind::Fixed }
    }

    /// Whether the point is on the path at `q`.
    pub(crate) fn is_active<T: Scalar>(&self, q: &[T]) -> bool {
        match &self.kind {
            PointKind::Conditional { coordinate, function, lo, hi } => {
                let x = function.value(coordinate.map_or(0.0, |c| q[c].re()));
                *lo <= x && x <= *hi
            }
            _ => true,
        }
    }

    /// Local coordinates in the carrying frame at `q` (on dual numbers, with their rate).
    pub(crate) fn local_at<T: Scalar>(&self, q: &[T]) -> Vec3<T> {
        match &self.kind {
            PointKind::Moving { axes, origin, rotation } => {
                let l = local_moving(axes, q);
                lift(origin) + lift_m(rotation) * l
            }
            _ => lift(&self.local),
        }
    }
}

fn local_moving<T: Scalar>(axes: &[(Option<usize>, CoordinateFunction); 3], q: &[T]) -> Vec3<T> {
    let v = |k: usize| match axes[k].0 {
        Some(c) => axes[k].1.eval(q[c]).0,
        None => T::cst(axes[k].1.value(0.0)),
    };
    Vec3::new(v(0), v(1), v(2))
}

fn lift<T: Scalar>(v: &Vector3<f64>) -> Vec3<T> {
    Vec3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z))
}

fn lift_m<T: Scalar>(m: &nalgebra::Matrix3<f64>) -> crate::math::Mat3<T> {
    m.map(T::cst)
}

/// How a muscle's length depends on the joint angles.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Polyline of two or more points.
    Path(Vec<PathPoint>),
    /// Polyline with wrapping obstacles, applied in order.
    Wrapped {
        /// The path points.
        points: Vec<PathPoint>,
        /// The obstacles the path may wrap over, in OpenSim's `PathWrapSet` order.
        wraps: Vec<PathWrap>,
        /// OpenSim 4.6's wrapping or the exact one.
        wrapping: Wrapping,
    },
    /// `L = length_at_zero − Σ_j moment_arms[j] q_j`.
    ConstantArms {
        /// `L₀` (m).
        length_at_zero: f64,
        /// `r_j` (m).
        moment_arms: Vec<f64>,
    },
}

/// One point of the evaluated path (world position and what carries it).
#[derive(Clone, Copy, Debug)]
pub struct PathNode<T: Scalar> {
    /// World position (m).
    pub pos: Vec3<T>,
    /// Carrying joint frame (`None` = ground).
    pub frame: Option<usize>,
    /// Index of the path point (for moving points' own Jacobian), `None` for tangent points.
    pub point: Option<usize>,
    /// `Some(arc length)` when the segment to the next node runs on a wrap surface.
    pub arc: Option<T>,
    /// For a tangent point: the index of its obstacle in the path's wraps.
    pub wrap: Option<usize>,
    /// For a tangent point under [`Wrapping::Opensim`]: the world position OpenSim
    /// measures its straight segments from (m), its cached one.
    pub seen: Option<Vec3<T>>,
}

impl<T: Scalar> PathNode<T> {
    /// The position the straight segments are measured from (m): [`PathNode::seen`] if set.
    pub fn measured(&self) -> Vec3<T> {
        self.seen.unwrap_or(self.pos)
    }
}

/// Reused buffers of `Geometry::length_and_arms`.
#[derive(Clone, Debug)]
pub struct PathScratch<T: Scalar> {
    /// The evaluated path of the last call.
    pub nodes: Vec<PathNode<T>>,
    /// Buffers of the wrapping iteration.
    pub wrap: WrapScratch<T>,
}

impl<T: Scalar> Default for PathScratch<T> {
    fn default() -> Self {
        PathScratch { nodes: Vec::new(), wrap: WrapScratch::default() }
    }
}

impl Geometry {
    /// The path points, if the muscle has a path.
    pub fn points(&self) -> Option<&[PathPoint]> {
        match self {
            Geometry::Path(p) | Geometry::Wrapped { points: p, .. } => Some(p),
            Geometry::ConstantArms { .. } => None,
        }
    }

    /// Length `L(q)` (m) and moment arms `R_j` (m; see the module docs) at the configuration whose
    /// frames are `f`. Generic so that dual numbers yield `dL/dt` and `dR/dt`. Allocates
    /// only while `scratch` grows.
    pub(crate) fn length_and_arms<T: Scalar>(
        &self,
        tree: &Tree,
        q: &[T],
        f: &Frames<T>,
        arms: &mut [T],
        scratch: &mut PathScratch<T>,
    ) -> T {
        let points = match self {
            Geometry::ConstantArms { length_at_zero, moment_arms } => {
                let mut l = T::cst(*length_at_zero);
                for (j, r) in moment_arms.iter().enumerate() {
                    l -= T::cst(*r) * q[j];
                    arms[j] = T::cst(*r);
                }
                return l;
            }
            Geometry::Path(p) | Geometry::Wrapped { points: p, .. } => p,
        };
        for a in arms.iter_mut() {
            *a = T::zero();
        }
        self.nodes_into(q, f, scratch);
        walk(&scratch.nodes, |node, w| accumulate_point(tree, q, f, points, node, w, arms))
    }

    /// Length `L(q)` (m) alone at the configuration whose frames are `f`: the number
    /// `Geometry::length_and_arms` returns, bit for bit, without the moment arms.
    pub fn length(&self, q: &[f64], f: &Frames<f64>, scratch: &mut PathScratch<f64>) -> f64 {
        match self {
            Geometry::ConstantArms { length_at_zero, moment_arms } => {
                let mut l = *length_at_zero;
                for (j, r) in moment_arms.iter().enumerate() {
                    l -= *r * q[j];
                }
                l
            }
            Geometry::Path(_) | Geometry::Wrapped { .. } => {
                self.nodes_into(q, f, scratch);
                walk(&scratch.nodes, |_, _| {})
            }
        }
    }

    /// The forces a unit tension applies along the path at the frames `f` of `q`: at every
    /// node `k` (a path or tangent point at `x_k` on its frame) the force `−w_k = ê_out − ê_in`
    /// (N per N of tension; each straight segment pulls its two ends toward each other, a
    /// wrap's arc holds its tangent points on its obstacle), as `(frame, x_k, −w_k)` into `out`.
    /// These are the body forces OpenSim's `GeometryPath` applies; a moving point's motion
    /// relative to its body acts on its coordinates instead (the rest of `R`, outside
    /// these forces). Returns `false` (and `out` empty) for a constant-moment-arm muscle, which
    /// has no path.
    pub(crate) fn tension_forces_into(
        &self,
        q: &[f64],
        f: &Frames<f64>,
        scratch: &mut PathScratch<f64>,
        out: &mut Vec<(Option<usize>, Vector3<f64>, Vector3<f64>)>,
    ) -> bool {
        out.clear();
        if matches!(self, Geometry::ConstantArms { .. }) {
            return false;
        }
        self.nodes_into(q, f, scratch);
        walk(&scratch.nodes, |node, w| out.push((node.frame, node.pos, -w)));
        true
    }

    /// The active points in world coordinates, then the wraps' tangent points, into
    /// `scratch.nodes` (a path geometry only).
    fn nodes_into<T: Scalar>(&self, q: &[T], f: &Frames<T>, scratch: &mut PathScratch<T>) {
        let (points, wraps, wrapping): (&[PathPoint], &[PathWrap], Wrapping) = match self {
            Geometry::ConstantArms { .. } => return,
            Geometry::Path(p) => (p, &[], Wrapping::default()),
            Geometry::Wrapped { points, wraps, wrapping } => (points, wraps, *wrapping),
        };
        let nodes = &mut scratch.nodes;
        nodes.clear();
        for (k, p) in points.iter().enumerate() {
            if !p.is_active(q) {
                continue;
            }
            let loc = p.local_at(q);
            let pos = match p.frame {
                None => loc,
                Some(fr) => f.origin[fr] + f.rot[fr] * loc,
            };
            nodes.push(PathNode { pos, frame: p.frame, point: Some(k), arc: None, wrap: None, seen: None });
        }
        if !wraps.is_empty() {
            wrapping::apply_wraps(wraps, points, wrapping, q, f, nodes, &mut scratch.wrap);
        }
    }
}

/// The length of an evaluated path, calling `each(node, w)` with the weight of every node,
/// `w = ê_in − ê_out` over its straight segments (a segment on a wrap surface adds its arc to
/// the length and no direction).
fn walk<T: Scalar>(nodes: &[PathNode<T>], mut each: impl FnMut(&PathNode<T>, &Vec3<T>)) -> T {
    let mut l = T::zero();
    let nn = nodes.len();
    let mut e_in: Option<Vec3<T>> = None;
    for i in 0..nn {
        let node = &nodes[i];
        let e_out = if i + 1 < nn {
            if let Some(arc) = node.arc {
                l += arc;
                None
            } else {
                let next = &nodes[i + 1];
                let d = next.measured() - node.measured();
                let len = d.dot(&d).sqrt();
                l += len;
                // OpenSim applies no force along a segment whose ends share a body: a
                // no-op for a direction along the segment, not for a cached one.
                let cached = node.seen.is_some() || next.seen.is_some();
                if cached && node.frame == next.frame {
                    None
                } else {
                    Some(d / len)
                }
            }
        } else {
            None
        };
        let mut w = Vec3::<T>::zeros();
        if let Some(e) = e_in {
            w += e;
        }
        if let Some(e) = e_out {
            w -= e;
        }
        e_in = e_out;
        each(node, &w);
    }
    l
}

/// `arms[c] −= w · ∂p/∂q_c` for one node of weight `w`.
fn accumulate_point<T: Scalar>(
    tree: &Tree,
    q: &[T],
    f: &Frames<T>,
    points: &[PathPoint],
    node: &PathNode<T>,
    w: &Vec3<T>,
    arms: &mut [T],
) {
    let Some(fr) = node.frame else { return };
    for (j, joint) in tree.joints.iter().enumerate() {
        let Some(c) = joint.coordinate else { continue };
        if !tree.moves(j, fr) {
            continue;
        }
        let mo = joint.kind.motion(f.axis[j]);
        // w · (s_v + s_ω × (p − o)) = w · s_v + s_ω · ((p − o) × w).
        let d = w.dot(&mo.lin) + mo.ang.dot(&(node.pos - f.origin[j]).cross(w));
        arms[c] -= f.rate[j] * d;
    }
    if let Some(k) = node.point {
        if let PointKind::Moving { axes, rotation, .. } = &points[k].kind {
            // ∂p/∂q_c = R_f R_b e_k f_k′(q_c) for each axis k driven by c.
            let wl = (f.rot[fr] * lift_m::<T>(rotation)).transpose() * w;
            for (k, (c, func)) in axes.iter().enumerate() {
                if let Some(c) = c {
                    let (_, d1, _) = func.eval(q[*c]);
                    arms[*c] -= wl[k] * d1;
                }
            }
        }
    }
}
