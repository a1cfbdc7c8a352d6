//! Muscle-path geometry: path length `L(q)` and moment arms `R(q) = −∂L/∂q`.
//!
//! A *path* muscle is a polyline through points fixed to ground or to a joint frame; its
//! length is the sum of its segment lengths. For a point `p` carried by frame `f`,
//! `∂p/∂q_j = s_v,j + s_ω,j × (p − o_j)` (the joint's motion subspace,
//! [`super::rigid::JointKind::motion`]) for every joint `j` on the path from ground to `f`
//! (and 0 otherwise), so
//! `∂L/∂q_j = Σ_segments ê · (∂p_b/∂q_j − ∂p_a/∂q_j)` with `ê` the unit vector from `p_a`
//! to `p_b`. For one straight segment this equals, joint by joint, the axis component of
//! `d × F` (paper, Eqn. 2) with `F` the unit pull toward the ground end.
//!
//! A *constant-moment-arm* muscle has `L(q) = L₀ − Σ_j r_j q_j`, so `R = r`.

use super::rigid::{Frames, Tree};
use crate::math::{Scalar, Vec3};
use nalgebra::Vector3;

/// A path point: fixed to ground (`frame = None`, world coordinates) or to joint frame `f`
/// (coordinates in that joint frame, m; a body's offset and orientation are folded in).
#[derive(Clone, Debug, PartialEq)]
pub struct PathPoint {
    /// Carrying joint frame; `None` for ground.
    pub frame: Option<usize>,
    /// Coordinates in the carrying frame (m).
    pub local: Vector3<f64>,
}

/// How a muscle's length depends on the joint angles.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Polyline of two or more points.
    Path(Vec<PathPoint>),
    /// `L = length_at_zero − Σ_j moment_arms[j] q_j`.
    ConstantArms {
        /// `L₀` (m).
        length_at_zero: f64,
        /// `r_j` (m).
        moment_arms: Vec<f64>,
    },
}

impl Geometry {
    /// Length `L(q)` (m) and moment arms `R_j = −∂L/∂q_j` (m) at the configuration whose
    /// frames are `f`. Generic so that dual numbers yield `dL/dt` and `dR/dt`.
    pub fn length_and_arms<T: Scalar>(&self, tree: &Tree, q: &[T], f: &Frames<T>, arms: &mut [T]) -> T {
        match self {
            Geometry::ConstantArms { length_at_zero, moment_arms } => {
                let mut l = T::cst(*length_at_zero);
                for (j, r) in moment_arms.iter().enumerate() {
                    l -= T::cst(*r) * q[j];
                    arms[j] = T::cst(*r);
                }
                l
            }
            Geometry::Path(points) => {
                for a in arms.iter_mut() {
                    *a = T::zero();
                }
                let world = |p: &PathPoint| -> Vec3<T> {
                    let loc = Vec3::new(T::cst(p.local.x), T::cst(p.local.y), T::cst(p.local.z));
                    match p.frame {
                        None => loc,
                        Some(k) => f.origin[k] + f.rot[k] * loc,
                    }
                };
                let mut l = T::zero();
                let mut pa = world(&points[0]);
                for k in 1..points.len() {
                    let pb = world(&points[k]);
                    let d = pb - pa;
                    let len = d.dot(&d).sqrt();
                    let e = d / len;
                    l += len;
                    let fa = points[k - 1].frame;
                    let fb = points[k].frame;
                    for (j, joint) in tree.joints.iter().enumerate() {
                        let Some(c) = joint.coordinate else { continue };
                        let moves = |fr: Option<usize>| fr.is_some_and(|x| tree.moves(j, x));
                        let (mb, ma) = (moves(fb), moves(fa));
                        if !(mb || ma) {
                            continue;
                        }
                        let mo = joint.kind.motion(f.axis[j]);
                        let mut dl = T::zero();
                        if mb {
                            dl += e.dot(&(mo.lin + mo.ang.cross(&(pb - f.origin[j]))));
                        }
                        if ma {
                            dl -= e.dot(&(mo.lin + mo.ang.cross(&(pa - f.origin[j]))));
                        }
                        arms[c] -= dl;
                    }
                    pa = pb;
                }
                l
            }
        }
    }
}
