//! A kinematic tree of joints and the rigid bodies fixed to their frames.
//!
//! Every joint `j` has a parent frame `λ(j)` (another joint's frame, or ground = the world
//! frame) with `λ(j) < j`, a fixed placement in it (origin `o⁰_j` and orientation `R⁰_j`),
//! and a kind ([`JointKind`]): a revolute joint rotates its frame by `q` about the unit axis
//! `a_j` (in the placed frame), a prismatic joint slides it by `q` along `a_j`, and a fixed
//! joint only places it. World poses:
//!
//! * revolute: `R_j = R_λ R⁰_j Rot(a_j, q)`, `o_j = o_λ + R_λ o⁰_j`;
//! * prismatic: `R_j = R_λ R⁰_j`, `o_j = o_λ + R_λ o⁰_j + z_j q`;
//! * fixed: `R_j = R_λ R⁰_j`, `o_j = o_λ + R_λ o⁰_j`;
//!
//! with the world axis `z_j = R_λ R⁰_j a_j`. The **motion subspace** of a joint
//! ([`JointKind::motion`]) is the twist its coordinate gives its frame per unit `q̇`:
//! angular `s_ω` and linear `s_v` (velocity of the frame origin): `(z, 0)` revolute,
//! `(0, z)` prismatic, none for fixed. This one helper serves the muscle-path kinematics
//! (`∂p/∂q_j = s_v + s_ω × (p − o_j)` for every joint `j` on the path from ground to the
//! point's frame), recursive Newton–Euler (`c`, `g` and, on dual numbers, `Ψ̇`) and the
//! composite-rigid-body `M`, over the parent array as in Featherstone's tree algorithms
//! (*Rigid Body Dynamics Algorithms*, 2008, ch. 5–6), written in world coordinates.
//!
//! ## Joints driven by functions of a coordinate
//! A joint moves by its *joint value* `θ_j = f_j(q_c)`, a function ([`CoordinateFunction`],
//! the identity by default) of one coordinate `c`; several joints may share a coordinate
//! (the elementary axes of an OpenSim `CustomJoint`, a coupled coordinate). With
//! `θ̇ = f′ q̇_c` and `θ̈ = f′ q̈_c + f″ q̇_c²` the recursions above run in joint values, and
//! generalized forces project with `f′`: `τ_c = Σ_{j driven by c} f′_j (s_j · F_j)`; in the
//! mass matrix `M_ab = Σ_{i,j} f′_i f′_j s_jᵀ F_i` over joint pairs driven by `a` and `b`
//! (both orders when `i ≠ j`). [`Frames`] holds `f′` and `f″` of every joint at the
//! configuration, so every kernel reads them from one place.
//!
//! The kernels are generic over `Scalar`, so evaluating them on dual numbers gives exact
//! time derivatives.

use super::coordinate::MotionType;
use super::function::CoordinateFunction;
use crate::math::{Dual, Mat3, Scalar, Vec3};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// How a joint moves its frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation by `q` (rad) about the axis.
    #[default]
    Revolute,
    /// Translation by `q` (m) along the axis.
    Prismatic,
    /// No coordinate: the frame is only placed in its parent.
    Fixed,
}

/// The motion subspace of one joint in world coordinates (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct Motion<T: Scalar> {
    /// Angular velocity of the frame per unit `q̇`.
    pub ang: Vec3<T>,
    /// Velocity of the frame origin per unit `q̇`.
    pub lin: Vec3<T>,
}

impl JointKind {
    /// The motion subspace for world axis `z`: `(z, 0)` revolute, `(0, z)` prismatic,
    /// `(0, 0)` fixed. The only place that distinguishes the kinds in the dynamics.
    #[inline]
    pub fn motion<T: Scalar>(self, z: Vec3<T>) -> Motion<T> {
        match self {
            JointKind::Revolute => Motion { ang: z, lin: Vec3::zeros() },
            JointKind::Prismatic => Motion { ang: Vec3::zeros(), lin: z },
            JointKind::Fixed => Motion { ang: Vec3::zeros(), lin: Vec3::zeros() },
        }
    }

    /// Whether the joint has a coordinate.
    pub(crate) fn has_coordinate(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }

    /// Name as written in problem files.
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }
}

/// One joint of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name (unique); for joints with a coordinate, also the coordinate's name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent joint frame (`None` = ground); always a smaller index.
    pub parent: Option<usize>,
    /// Origin of the frame in the parent frame (m).
    pub origin: Vector3<f64>,
    /// Fixed orientation `R⁰` of the frame in the parent frame (`None` = identity).
    pub rotation: Option<Matrix3<f64>>,
    /// Unit axis, in the placed frame (for revolute and prismatic joints).
    pub axis: Vector3<f64>,
    /// Index of the joint's coordinate in `q` (`None` for fixed joints).
    pub coordinate: Option<usize>,
    /// Joint value as a function of the coordinate, `θ = f(q_c)` (identity by default).
    pub function: CoordinateFunction,
}

/// A rigid body fixed to a joint frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Name (unique, not `ground`).
    pub name: String,
    /// Index of the joint whose frame carries the body.
    pub joint: usize,
    /// Body-frame origin in the joint frame (m).
    pub origin: Vector3<f64>,
    /// Orientation of the body frame in the joint frame (`None` = parallel).
    pub rotation: Option<Matrix3<f64>>,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body frame (kg·m²).
    pub inertia: Matrix3<f64>,
}

impl Body {
    /// A point given in the body frame, in its joint's frame (m).
    pub(crate) fn to_joint_frame(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match &self.rotation {
            None => self.origin + p,
            Some(r) => self.origin + r * p,
        }
    }
}

/// The bodies on one joint frame merged into one (parallel-axis theorem).
#[derive(Clone, Debug, PartialEq)]
struct Link {
    mass: f64,
    /// COM in the joint frame (m).
    com: Vector3<f64>,
    /// Inertia about the COM, joint frame (kg·m²).
    inertia: Matrix3<f64>,
}

/// World-frame poses of every joint frame for one configuration.
#[derive(Clone, Debug)]
pub struct Frames<T: Scalar> {
    /// Rotation of frame `j` (world ← frame).
    pub rot: Vec<Mat3<T>>,
    /// Origin of frame `j` (m).
    pub origin: Vec<Vec3<T>>,
    /// World joint axis `z_j` (unit; zero for fixed joints).
    pub axis: Vec<Vec3<T>>,
    /// `f′_j = dθ_j/dq_c` of every joint (zero for fixed joints).
    pub rate: Vec<T>,
    /// `f″_j = d²θ_j/dq_c²` of every joint.
    pub curv: Vec<T>,
    /// The configuration `q` the frames were computed at (rad or m per coordinate), for
    /// forces that act on a coordinate itself (e.g. a coordinate limit).
    pub q: Vec<T>,
}

impl<T: Scalar> Default for Frames<T> {
    fn default() -> Self {
        Frames {
            rot: Vec::new(),
            origin: Vec::new(),
            axis: Vec::new(),
            rate: Vec::new(),
            curv: Vec::new(),
            q: Vec::new(),
        }
    }
}

impl Frames<Dual> {
    /// The real parts, into `out`.
    pub(crate) fn real_into(&self, out: &mut Frames<f64>) {
        out.rot.clear();
        out.origin.clear();
        out.axis.clear();
        out.rate.clear();
        out.curv.clear();
        out.q.clear();
        out.q.extend(self.q.iter().map(|x| x.re));
        out.rate.extend(self.rate.iter().map(|x| x.re));
        out.curv.extend(self.curv.iter().map(|x| x.re));
        out.rot.extend(self.rot.iter().map(|r| r.map(|x| x.re)));
        out.origin.extend(self.origin.iter().map(|r| r.map(|x| x.re)));
        out.axis.extend(self.axis.iter().map(|r| r.map(|x| x.re)));
    }
}

/// Reused buffers of `Tree::inverse_dynamics_into`.
#[derive(Clone, Debug)]
pub struct RneaScratch<T: Scalar> {
    w: Vec<Vec3<T>>,
    al: Vec<Vec3<T>>,
    acc: Vec<Vec3<T>>,
    force: Vec<Vec3<T>>,
    moment: Vec<Vec3<T>>,
}

impl<T: Scalar> Default for RneaScratch<T> {
    fn default() -> Self {
        RneaScratch { w: Vec::new(), al: Vec::new(), acc: Vec::new(), force: Vec::new(), moment: Vec::new() }
    }
}

impl<T: Scalar> RneaScratch<T> {
    /// After [`Tree::inverse_dynamics_applied_into`]: the force (N) and the moment about its
    /// origin (N·m) that joint `j` passes to frame `j` and everything it carries (world
    /// coordinates).
    pub(crate) fn transmitted(&self, j: usize) -> (Vec3<T>, Vec3<T>) {
        (self.force[j], self.moment[j])
    }
}

/// Reused buffers of `Tree::mass_matrix_into`.
#[derive(Clone, Debug, Default)]
pub struct CrbaScratch {
    mass: Vec<f64>,
    first: Vec<Vector3<f64>>,
    second: Vec<Matrix3<f64>>,
}

/// The tree: joints (parents before children), bodies and gravity.
#[derive(Clone, Debug, PartialEq)]
pub struct Tree {
    /// Joints, each after its parent.
    pub joints: Vec<Joint>,
    /// Bodies as given.
    pub bodies: Vec<Body>,
    /// Gravitational acceleration in the world frame (m/s²).
    pub gravity: Vector3<f64>,
    links: Vec<Link>,
    /// `moved_by[f][j]`: joint `j` lies on the path from ground to frame `f` (inclusive).
    moved_by: Vec<Vec<bool>>,
    /// Coordinate names, in the order of `q`.
    coordinates: Vec<String>,
    /// What each coordinate measures, in the order of `q`.
    motion_types: Vec<MotionType>,
}

/// A constant vector as a [`Scalar`] vector.
pub(crate) fn lift<T: Scalar>(v: &Vector3<f64>) -> Vec3<T> {
    Vec3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z))
}

/// A constant matrix as a [`Scalar`] matrix.
pub(crate) fn lift_m<T: Scalar>(m: &Matrix3<f64>) -> Mat3<T> {
    m.map(T::cst)
}

/// Rodrigues' formula `R = I + sin θ K + (1 − cos θ) K²` for unit axis `k`.
/// `K` and `K²` are constant per joint, so only the two scalars `sin θ`, `1 − cos θ` carry
/// the (dual) dependence on `θ`.
fn axis_angle<T: Scalar>(k: &Vector3<f64>, theta: T) -> Mat3<T> {
    let kx = k.cross_matrix();
    let kk = kx * kx;
    let (s, omc) = (theta.sin(), T::one() - theta.cos());
    Mat3::from_fn(|i, j| {
        let id = if i == j { T::one() } else { T::zero() };
        id + T::cst(kx[(i, j)]) * s + T::cst(kk[(i, j)]) * omc
    })
}

impl Tree {
    /// Build a tree; assigns coordinates to the joints that have one (in joint order), each
    /// classified by its joint ([`MotionType::classify`]), and merges the bodies of each joint
    /// frame. Inputs are assumed validated (unit axes, parents before children, positive
    /// masses, joint indices in range).
    pub fn new(mut joints: Vec<Joint>, bodies: Vec<Body>, gravity: Vector3<f64>) -> Self {
        let mut names = Vec::new();
        let mut types = Vec::new();
        for j in joints.iter_mut() {
            j.coordinate = if j.kind.has_coordinate() {
                names.push(j.name.clone());
                types.push(MotionType::classify([(j.kind, &j.function)]));
                Some(names.len() - 1)
            } else {
                None
            };
        }
        Self::with_coordinates(joints, bodies, gravity, names, types)
    }

    /// Build a tree whose joints already name their coordinate index (`Joint::coordinate`,
    /// into `coordinates`; several joints may share one) and their function, with each
    /// coordinate's motion type (`motion_types`, one per coordinate: classified from the axes
    /// of its own joint, which the joints alone no longer tell apart from a coupled
    /// coordinate's).
    pub(crate) fn with_coordinates(
        joints: Vec<Joint>,
        bodies: Vec<Body>,
        gravity: Vector3<f64>,
        coordinates: Vec<String>,
        motion_types: Vec<MotionType>,
    ) -> Self {
        assert_eq!(coordinates.len(), motion_types.len(), "one motion type per coordinate");
        let n = joints.len();
        let mut links = Vec::with_capacity(n);
        for j in 0..n {
            let on: Vec<&Body> = bodies.iter().filter(|b| b.joint == j).collect();
            let mass: f64 = on.iter().map(|b| b.mass).sum();
            if mass <= 0.0 {
                links.push(Link { mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros() });
                continue;
            }
            let com = on.iter().map(|b| b.to_joint_frame(&b.com) * b.mass).sum::<Vector3<f64>>() / mass;
            let mut inertia = Matrix3::zeros();
            for b in &on {
                let d = b.to_joint_frame(&b.com) - com;
                let ib = match &b.rotation {
                    None => b.inertia,
                    Some(r) => r * b.inertia * r.transpose(),
                };
                // Parallel-axis theorem: I + m (|d|² I − d dᵀ).
                inertia += ib + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass;
            }
            links.push(Link { mass, com, inertia });
        }
        let mut moved_by = vec![vec![false; n]; n];
        for f in 0..n {
            let mut k = Some(f);
            while let Some(j) = k {
                moved_by[f][j] = true;
                k = joints[j].parent;
            }
        }
        Tree { joints, bodies, gravity, links, moved_by, coordinates, motion_types }
    }

    /// Number of coordinates (degrees of freedom) `n`.
    pub fn dof(&self) -> usize {
        self.coordinates.len()
    }

    /// Names of the coordinates, in the order of `q`.
    pub fn coordinate_names(&self) -> Vec<String> {
        self.coordinates.clone()
    }

    /// What each coordinate measures, in the order of `q` (rotational, translational or
    /// coupled, as OpenSim classifies it).
    pub fn motion_types(&self) -> &[MotionType] {
        &self.motion_types
    }

    /// Whether joint `j` moves frame `f` (lies on the path from ground to `f`).
    #[inline]
    pub fn moves(&self, j: usize, f: usize) -> bool {
        self.moved_by[f][j]
    }

    /// Total mass of all bodies (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// World poses of all joint frames at configuration `q` (rad or m per coordinate).
    pub fn frames<T: Scalar>(&self, q: &[T]) -> Frames<T> {
        let mut f = Frames::default();
        self.frames_into(q, &mut f);
        f
    }

    /// [`Tree::frames`] into reused buffers (no allocation once they have grown to size).
    pub(crate) fn frames_into<T: Scalar>(&self, q: &[T], f: &mut Frames<T>) {
        f.rot.clear();
        f.origin.clear();
        f.axis.clear();
        f.rate.clear();
        f.curv.clear();
        f.q.clear();
        f.q.extend_from_slice(q);
        for j in &self.joints {
            let (r_prev, o_prev) = match j.parent {
                None => (Mat3::<T>::identity(), Vec3::<T>::zeros()),
                Some(p) => (f.rot[p], f.origin[p]),
            };
            let placed = match &j.rotation {
                None => r_prev,
                Some(r0) => r_prev * lift_m::<T>(r0),
            };
            let o = o_prev + r_prev * lift::<T>(&j.origin);
            let (theta, rate, curv) = match j.coordinate {
                Some(c) if j.kind.has_coordinate() => j.function.eval(q[c]),
                _ => (T::zero(), T::zero(), T::zero()),
            };
            let (r, o, z) = match (j.kind, j.coordinate) {
                (JointKind::Revolute, Some(_)) => (placed * axis_angle(&j.axis, theta), o, placed * lift::<T>(&j.axis)),
                (JointKind::Prismatic, Some(_)) => {
                    let z = placed * lift::<T>(&j.axis);
                    (placed, o + z * theta, z)
                }
                _ => (placed, o, Vec3::zeros()),
            };
            f.rot.push(r);
            f.origin.push(o);
            f.axis.push(z);
            f.rate.push(rate);
            f.curv.push(curv);
        }
    }

    /// Inverse dynamics by recursive Newton–Euler: the generalized forces
    /// `τ = M(q) q̈ + c(q, q̇) + [g(q) if with_gravity]` (N·m or N per coordinate).
    pub fn inverse_dynamics<T: Scalar>(&self, q: &[T], qd: &[T], qdd: &[T], with_gravity: bool) -> Vec<T> {
        let f = self.frames(q);
        self.inverse_dynamics_in(&f, qd, qdd, with_gravity)
    }

    /// [`Tree::inverse_dynamics`] with precomputed frames.
    pub fn inverse_dynamics_in<T: Scalar>(&self, f: &Frames<T>, qd: &[T], qdd: &[T], with_gravity: bool) -> Vec<T> {
        let mut scratch = RneaScratch::default();
        let mut tau = vec![T::zero(); self.dof()];
        self.inverse_dynamics_into(f, qd, qdd, with_gravity, &mut scratch, &mut tau);
        tau
    }

    /// Newton–Euler into reused buffers: writes `τ` into `tau` (length n). Moments are taken
    /// about each frame's origin, all vectors in world coordinates.
    pub(crate) fn inverse_dynamics_into<T: Scalar>(
        &self,
        f: &Frames<T>,
        qd: &[T],
        qdd: &[T],
        with_gravity: bool,
        s: &mut RneaScratch<T>,
        tau: &mut [T],
    ) {
        self.inverse_dynamics_applied_into(f, qd, qdd, with_gravity, None, s, tau);
    }

    /// [`Tree::inverse_dynamics_into`] with body forces: `applied[j]` = (force, moment about
    /// `o_j`) acting on frame `j`'s bodies (world coordinates) is taken off what the joints
    /// must supply. Afterwards [`RneaScratch::transmitted`] holds, per frame `j`, the force and
    /// moment (about `o_j`) that joint `j` passes from its parent to everything it carries.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn inverse_dynamics_applied_into<T: Scalar>(
        &self,
        f: &Frames<T>,
        qd: &[T],
        qdd: &[T],
        with_gravity: bool,
        applied: Option<&[(Vec3<T>, Vec3<T>)]>,
        s: &mut RneaScratch<T>,
        tau: &mut [T],
    ) {
        let nj = self.joints.len();
        // The base accelerates at −gravity, which adds gravity loads to every body.
        let acc0: Vec3<T> = if with_gravity { -lift::<T>(&self.gravity) } else { Vec3::zeros() };
        s.w.clear();
        s.al.clear();
        s.acc.clear();
        s.force.clear();
        s.moment.clear();
        // Forward pass: velocities and accelerations of every frame.
        for (j, joint) in self.joints.iter().enumerate() {
            let (w_p, al_p, acc_p, o_p) = match joint.parent {
                None => (Vec3::<T>::zeros(), Vec3::<T>::zeros(), acc0, Vec3::<T>::zeros()),
                Some(p) => (s.w[p], s.al[p], s.acc[p], f.origin[p]),
            };
            let d = f.origin[j] - o_p;
            let mut acc = acc_p + (al_p.cross(&d) + w_p.cross(&w_p.cross(&d)));
            let (mut al, mut w) = (al_p, w_p);
            if let Some(c) = joint.coordinate {
                let mo = joint.kind.motion(f.axis[j]);
                // Joint-value rates: θ̇ = f′ q̇, θ̈ = f′ q̈ + f″ q̇².
                let td = f.rate[j] * qd[c];
                let tdd = f.rate[j] * qdd[c] + f.curv[j] * qd[c] * qd[c];
                let zq = mo.ang * td;
                al = al_p + (mo.ang * tdd + w_p.cross(&zq));
                w = w_p + zq;
                acc += mo.lin * tdd + w_p.cross(&(mo.lin * td)) * T::cst(2.0);
            }
            s.w.push(w);
            s.al.push(al);
            s.acc.push(acc);
            let link = &self.links[j];
            if link.mass == 0.0 {
                s.force.push(Vec3::zeros());
                s.moment.push(Vec3::zeros());
                continue;
            }
            let r = f.rot[j] * lift::<T>(&link.com);
            let a_c = acc + al.cross(&r) + w.cross(&w.cross(&r));
            // I_world v = R (I (Rᵀ v)): three matrix–vector products instead of R I Rᵀ.
            let inertia = lift_m::<T>(&link.inertia);
            let rt = f.rot[j].transpose();
            let iw_al = f.rot[j] * (inertia * (rt * al));
            let iw_w = f.rot[j] * (inertia * (rt * w));
            let force = a_c * T::cst(link.mass);
            s.force.push(force);
            s.moment.push(iw_al + w.cross(&iw_w) + r.cross(&force));
        }
        if let Some(applied) = applied {
            for (j, (fa, na)) in applied.iter().enumerate() {
                s.force[j] -= *fa;
                s.moment[j] -= *na;
            }
        }
        // Backward pass: each frame's force and moment (about its origin) pass to its parent.
        for t in tau.iter_mut() {
            *t = T::zero();
        }
        for j in (0..nj).rev() {
            let joint = &self.joints[j];
            let (fj, nj_) = (s.force[j], s.moment[j]);
            if let Some(c) = joint.coordinate {
                let mo = joint.kind.motion(f.axis[j]);
                tau[c] += f.rate[j] * (mo.ang.dot(&nj_) + mo.lin.dot(&fj));
            }
            if let Some(p) = joint.parent {
                let lever = f.origin[j] - f.origin[p];
                s.moment[p] += nj_;
                s.moment[p] += lever.cross(&fj);
                s.force[p] += fj;
            }
        }
    }

    /// Joint-space inertia by the composite-rigid-body algorithm, written into `m` (n × n).
    /// Column `i`: the composite `C` of the subtree of joint `i` accelerated from rest by a
    /// unit `q̈_i` needs the force `F = m_C (s_v,i + s_ω,i × (c_C − o_i))` and the moment
    /// `I_C s_ω,i` about its COM `c_C`, so `M_ji = s_ω,jᵀ (I_C s_ω,i + (c_C − o_j) × F) + s_v,jᵀ F`
    /// for every joint `j` on the path from `i` to ground (zero elsewhere).
    pub(crate) fn mass_matrix_into(&self, f: &Frames<f64>, s: &mut CrbaScratch, m: &mut crate::math::DMat) {
        let nj = self.joints.len();
        s.mass.clear();
        s.first.clear();
        s.second.clear();
        for j in 0..nj {
            let link = &self.links[j];
            if link.mass > 0.0 {
                let c = f.origin[j] + f.rot[j] * link.com;
                s.mass.push(link.mass);
                s.first.push(c * link.mass);
                s.second.push(
                    f.rot[j] * link.inertia * f.rot[j].transpose()
                        + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * link.mass,
                );
            } else {
                s.mass.push(0.0);
                s.first.push(Vector3::zeros());
                s.second.push(Matrix3::zeros());
            }
        }
        m.fill(0.0);
        for i in (0..nj).rev() {
            let joint = &self.joints[i];
            let mass = s.mass[i];
            if let (Some(ci), true) = (joint.coordinate, mass != 0.0) {
                let cc = s.first[i] / mass;
                let i_c = s.second[i] - (Matrix3::identity() * cc.norm_squared() - cc * cc.transpose()) * mass;
                let mi = joint.kind.motion(f.axis[i]);
                let force = (mi.lin + mi.ang.cross(&(cc - f.origin[i]))) * mass;
                let moment_c = i_c * mi.ang;
                let mut k = Some(i);
                while let Some(j) = k {
                    let jj = &self.joints[j];
                    if let Some(cj) = jj.coordinate {
                        let mj = jj.kind.motion(f.axis[j]);
                        let v = f.rate[i]
                            * f.rate[j]
                            * (mj.ang.dot(&(moment_c + (cc - f.origin[j]).cross(&force))) + mj.lin.dot(&force));
                        // Both orders of the pair (i, j) contribute (once for i = j).
                        m[(ci, cj)] += v;
                        if j != i {
                            m[(cj, ci)] += v;
                        }
                    }
                    k = jj.parent;
                }
            }
            // Fold the composite of `i` into its parent's.
            if let Some(p) = joint.parent {
                let (mi, fi, si) = (s.mass[i], s.first[i], s.second[i]);
                s.mass[p] += mi;
                s.first[p] += fi;
                s.second[p] += si;
            }
        }
    }

    /// World velocity (angular, and of each frame origin) of every frame at `(q, q̇)`.
    fn frame_velocities(&self, f: &Frames<f64>, qd: &[f64]) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let nj = self.joints.len();
        let (mut w, mut v) = (Vec::with_capacity(nj), Vec::with_capacity(nj));
        for (j, joint) in self.joints.iter().enumerate() {
            let (w_p, v_p, o_p) = match joint.parent {
                None => (Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
                Some(p) => (w[p], v[p], f.origin[p]),
            };
            let mut vj: Vector3<f64> = v_p + w_p.cross(&(f.origin[j] - o_p));
            let mut wj = w_p;
            if let Some(c) = joint.coordinate {
                let mo = joint.kind.motion(f.axis[j]);
                wj += mo.ang * (f.rate[j] * qd[c]);
                vj += mo.lin * (f.rate[j] * qd[c]);
            }
            w.push(wj);
            v.push(vj);
        }
        (w, v)
    }

    /// Kinetic energy `T = ½ Σ (m |v_c|² + ωᵀ I ω)` (J), computed from body velocities
    /// (independently of `M(q)`).
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let f = self.frames(q);
        let (w, v) = self.frame_velocities(&f, qd);
        let mut e = 0.0;
        for (j, link) in self.links.iter().enumerate() {
            let r = f.rot[j] * link.com;
            let vc = v[j] + w[j].cross(&r);
            let iw = f.rot[j] * link.inertia * f.rot[j].transpose();
            e += 0.5 * (link.mass * vc.norm_squared() + w[j].dot(&(iw * w[j])));
        }
        e
    }

    /// Potential energy `U = −Σ m gᵀ p_c` (J), zero at the world origin.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let f = self.frames(q);
        (0..self.joints.len())
            .map(|j| {
                let p = f.origin[j] + f.rot[j] * self.links[j].com;
                -self.links[j].mass * self.gravity.dot(&p)
            })
            .sum()
    }
}

/// A point fixed to a body, located in its joint's frame: `x_p = o_f + R_f ℓ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPoint {
    /// Index of the body (in [`Tree::bodies`]).
    pub body: usize,
    /// Index of the joint frame that carries the body.
    pub frame: usize,
    /// The point in that joint frame (m).
    pub local: Vector3<f64>,
}

/// World position, velocity and translational Jacobian of a body point at `(q, q̇)`.
#[derive(Clone, Debug, PartialEq)]
pub struct PointKinematics {
    /// `x_p` (m, world frame).
    pub position: Vector3<f64>,
    /// `ẋ_p = J_p q̇` (m/s).
    pub velocity: Vector3<f64>,
    /// `J_p = ∂x_p/∂q` (3 × n; m per rad or m per m).
    pub jacobian: crate::math::DMat,
}

impl Tree {
    /// The point `p_body` (m, in the frame of body `body`) as a [`BodyPoint`].
    pub fn body_point(&self, body: usize, p_body: &Vector3<f64>) -> BodyPoint {
        let b = &self.bodies[body];
        BodyPoint { body, frame: b.joint, local: b.to_joint_frame(p_body) }
    }

    /// World position `x_p = o_f + R_f ℓ` (m) of a body point.
    pub fn point_position<T: Scalar>(&self, f: &Frames<T>, p: &BodyPoint) -> Vec3<T> {
        f.origin[p.frame] + f.rot[p.frame] * lift::<T>(&p.local)
    }

    /// Translational Jacobian of the point at world position `x` on frame `p.frame`, one
    /// column per coordinate into `jac` (length n):
    /// `∂x_p/∂q_c = Σ_j f′_j (s_v,j + s_ω,j × (x_p − o_j))` over the joints `j` driven by `c`
    /// on the path from ground to the point's frame (the motion subspaces of the module docs).
    /// On dual frames (tangent `q̇`) the tangent part is `dJ_p/dt`.
    pub(crate) fn point_jacobian_into<T: Scalar>(
        &self,
        f: &Frames<T>,
        p: &BodyPoint,
        x: &Vec3<T>,
        jac: &mut [Vec3<T>],
    ) {
        for col in jac.iter_mut() {
            *col = Vec3::zeros();
        }
        for (j, joint) in self.joints.iter().enumerate() {
            let Some(c) = joint.coordinate else { continue };
            if !self.moves(j, p.frame) {
                continue;
            }
            let mo = joint.kind.motion(f.axis[j]);
            jac[c] += (mo.lin + mo.ang.cross(&(x - f.origin[j]))) * f.rate[j];
        }
    }

    /// Angular Jacobian of joint frame `frame`, one column per coordinate into `jac` (length
    /// n): `∂ω/∂q̇_c = Σ_j f′_j s_ω,j` over the joints `j` driven by `c` on the path from ground
    /// to the frame. A pure torque `T` (world frame) on a body of that frame does the
    /// generalized work `τ_c = (∂ω/∂q̇_c) · T`.
    pub(crate) fn angular_jacobian_into<T: Scalar>(&self, f: &Frames<T>, frame: usize, jac: &mut [Vec3<T>]) {
        for col in jac.iter_mut() {
            *col = Vec3::zeros();
        }
        for (j, joint) in self.joints.iter().enumerate() {
            let Some(c) = joint.coordinate else { continue };
            if self.moves(j, frame) {
                jac[c] += joint.kind.motion(f.axis[j]).ang * f.rate[j];
            }
        }
    }

    /// The coordinates in OpenSim's multibody-tree order (the order of InverseDynamicsTool's
    /// columns, `getCoordinatesInMultibodyTreeOrder`): by the depth of the body they move —
    /// the number of bodies between it and ground — then in the order of `q`. Simbody numbers
    /// its mobilized bodies level by level from ground, so a walking model lists the pelvis,
    /// then both hips and the lumbar joint, then both knees, and so on.
    pub(crate) fn multibody_order(&self) -> Vec<usize> {
        let depth = self.coordinate_depths();
        let mut order: Vec<usize> = (0..self.dof()).collect();
        order.sort_by_key(|c| (depth[*c], *c));
        order
    }

    /// Per coordinate, the number of body-carrying frames above the first joint it drives
    /// (0: the joint hangs from ground).
    pub(crate) fn coordinate_depths(&self) -> Vec<usize> {
        let carries_body: Vec<bool> =
            (0..self.joints.len()).map(|f| self.bodies.iter().any(|b| b.joint == f)).collect();
        (0..self.dof())
            .map(|c| {
                let Some(j) = self.joints.iter().position(|jt| jt.coordinate == Some(c)) else { return 0 };
                let mut depth = 0;
                let mut k = self.joints[j].parent;
                while let Some(p) = k {
                    depth += usize::from(carries_body[p]);
                    k = self.joints[p].parent;
                }
                depth
            })
            .collect()
    }

    /// Position, velocity and Jacobian of a body point at `(q, q̇)` (allocating; for
    /// inspection and tests).
    pub fn point_kinematics(&self, q: &[f64], qd: &[f64], p: &BodyPoint) -> PointKinematics {
        let n = self.dof();
        let f = self.frames(q);
        let x = self.point_position(&f, p);
        let mut cols = vec![Vector3::zeros(); n];
        self.point_jacobian_into(&f, p, &x, &mut cols);
        let jacobian = crate::math::DMat::from_fn(3, n, |r, c| cols[c][r]);
        let velocity = cols.iter().zip(qd).map(|(col, v)| col * *v).sum();
        PointKinematics { position: x, velocity, jacobian }
    }
}
