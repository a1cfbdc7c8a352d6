//! Serial chain of revolute joints and the rigid bodies fixed to their frames.
//!
//! Joint `i` rotates its frame about `axis_i` (a unit vector in the parent frame) by `q_i`;
//! its frame origin sits at `origin_i` in the parent frame (the parent of joint 0 is ground,
//! which is also the world frame). Several joints may share a point (`origin = 0`), which is
//! how a ball-and-socket joint is written as three revolutes in series.
//!
//! World pose of frame `i`: `R_i = R_{i−1} Rot(axis_i, q_i)`, `o_i = o_{i−1} + R_{i−1} origin_i`;
//! world joint axis `z_i = R_{i−1} axis_i`.
//!
//! Dynamics `M(q) q̈ + c(q, q̇) + g(q) = τ` are evaluated with the recursive Newton–Euler
//! algorithm in world coordinates. The kernel is generic over [`Scalar`], so evaluating it on
//! dual numbers gives exact time derivatives (used for `Ψ̇` and `Ṙ`).

use crate::math::{Dual, Mat3, Scalar, Vec3};
use nalgebra::{Matrix3, Vector3};

/// One revolute joint of the serial chain.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name (unique).
    pub name: String,
    /// Position of this joint's frame origin in the parent frame at `q = 0` (m).
    pub origin: Vector3<f64>,
    /// Unit rotation axis in the parent frame.
    pub axis: Vector3<f64>,
}

/// A rigid body fixed to a joint frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Name (unique, not `ground`).
    pub name: String,
    /// Index of the joint whose frame carries the body.
    pub joint: usize,
    /// Body-frame origin in the joint frame (m); the body frame is parallel to the joint frame.
    pub origin: Vector3<f64>,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body frame (kg·m²).
    pub inertia: Matrix3<f64>,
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
    /// Rotation of frame `i` (world ← frame).
    pub rot: Vec<Mat3<T>>,
    /// Origin of frame `i` (m).
    pub origin: Vec<Vec3<T>>,
    /// World joint axis `z_i` (unit).
    pub axis: Vec<Vec3<T>>,
}

impl<T: Scalar> Default for Frames<T> {
    fn default() -> Self {
        Frames { rot: Vec::new(), origin: Vec::new(), axis: Vec::new() }
    }
}

impl Frames<Dual> {
    /// The real parts, into `out`.
    pub fn real_into(&self, out: &mut Frames<f64>) {
        out.rot.clear();
        out.origin.clear();
        out.axis.clear();
        out.rot.extend(self.rot.iter().map(|r| r.map(|x| x.re)));
        out.origin.extend(self.origin.iter().map(|r| r.map(|x| x.re)));
        out.axis.extend(self.axis.iter().map(|r| r.map(|x| x.re)));
    }
}

/// Reused buffers of [`Chain::inverse_dynamics_into`].
#[derive(Clone, Debug)]
pub struct RneaScratch<T: Scalar> {
    force: Vec<Vec3<T>>,
    moment: Vec<Vec3<T>>,
    com_arm: Vec<Vec3<T>>,
}

impl<T: Scalar> Default for RneaScratch<T> {
    fn default() -> Self {
        RneaScratch { force: Vec::new(), moment: Vec::new(), com_arm: Vec::new() }
    }
}

/// The chain: joints, bodies and gravity.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// Joints in chain order (joint `i`'s parent is joint `i − 1`; joint 0's is ground).
    pub joints: Vec<Joint>,
    /// Bodies as given.
    pub bodies: Vec<Body>,
    /// Gravitational acceleration in the world frame (m/s²).
    pub gravity: Vector3<f64>,
    links: Vec<Link>,
}

fn lift<T: Scalar>(v: &Vector3<f64>) -> Vec3<T> {
    Vec3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z))
}

fn lift_m<T: Scalar>(m: &Matrix3<f64>) -> Mat3<T> {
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

impl Chain {
    /// Build a chain; merges the bodies of each joint frame. Inputs are assumed validated
    /// (unit axes, positive masses, joint indices in range).
    pub fn new(joints: Vec<Joint>, bodies: Vec<Body>, gravity: Vector3<f64>) -> Self {
        let n = joints.len();
        let mut links = Vec::with_capacity(n);
        for j in 0..n {
            let on: Vec<&Body> = bodies.iter().filter(|b| b.joint == j).collect();
            let mass: f64 = on.iter().map(|b| b.mass).sum();
            if mass <= 0.0 {
                links.push(Link { mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros() });
                continue;
            }
            let com = on.iter().map(|b| (b.origin + b.com) * b.mass).sum::<Vector3<f64>>() / mass;
            let mut inertia = Matrix3::zeros();
            for b in &on {
                let d = b.origin + b.com - com;
                // Parallel-axis theorem: I + m (|d|² I − d dᵀ).
                inertia += b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass;
            }
            links.push(Link { mass, com, inertia });
        }
        Chain { joints, bodies, gravity, links }
    }

    /// Number of joints (degrees of freedom) `n`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Total mass of all bodies (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// World poses of all joint frames at configuration `q` (rad).
    pub fn frames<T: Scalar>(&self, q: &[T]) -> Frames<T> {
        let mut f = Frames::default();
        self.frames_into(q, &mut f);
        f
    }

    /// [`Chain::frames`] into reused buffers (no allocation once they have grown to size).
    pub fn frames_into<T: Scalar>(&self, q: &[T], f: &mut Frames<T>) {
        f.rot.clear();
        f.origin.clear();
        f.axis.clear();
        let mut r_prev: Mat3<T> = Mat3::identity();
        let mut o_prev: Vec3<T> = Vec3::zeros();
        for (i, j) in self.joints.iter().enumerate() {
            let o = o_prev + r_prev * lift::<T>(&j.origin);
            let z = r_prev * lift::<T>(&j.axis);
            let r = r_prev * axis_angle(&j.axis, q[i]);
            f.rot.push(r);
            f.origin.push(o);
            f.axis.push(z);
            r_prev = r;
            o_prev = o;
        }
    }

    /// Inverse dynamics by recursive Newton–Euler: the joint torques (N·m)
    /// `τ = M(q) q̈ + c(q, q̇) + [g(q) if with_gravity]`.
    pub fn inverse_dynamics<T: Scalar>(&self, q: &[T], qd: &[T], qdd: &[T], with_gravity: bool) -> Vec<T> {
        let f = self.frames(q);
        self.inverse_dynamics_in(&f, qd, qdd, with_gravity)
    }

    /// [`Chain::inverse_dynamics`] with precomputed frames.
    pub fn inverse_dynamics_in<T: Scalar>(&self, f: &Frames<T>, qd: &[T], qdd: &[T], with_gravity: bool) -> Vec<T> {
        let mut scratch = RneaScratch::default();
        let mut tau = vec![T::zero(); self.dof()];
        self.inverse_dynamics_into(f, qd, qdd, with_gravity, &mut scratch, &mut tau);
        tau
    }

    /// Newton–Euler into reused buffers: writes `τ` into `tau` (length n).
    pub fn inverse_dynamics_into<T: Scalar>(
        &self,
        f: &Frames<T>,
        qd: &[T],
        qdd: &[T],
        with_gravity: bool,
        scratch: &mut RneaScratch<T>,
        tau: &mut [T],
    ) {
        let n = self.dof();
        // Forward pass: velocities and accelerations. The base accelerates at −gravity, which
        // adds gravity loads to every body.
        let mut w = Vec3::<T>::zeros();
        let mut al = Vec3::<T>::zeros();
        let mut acc: Vec3<T> = if with_gravity { -lift::<T>(&self.gravity) } else { Vec3::zeros() };
        let mut o_prev = if n > 0 { f.origin[0] } else { Vec3::zeros() };
        scratch.force.clear();
        scratch.moment.clear();
        scratch.com_arm.clear();
        for i in 0..n {
            let d = f.origin[i] - o_prev;
            acc += al.cross(&d) + w.cross(&w.cross(&d));
            let zq = f.axis[i] * qd[i];
            al += f.axis[i] * qdd[i] + w.cross(&zq);
            w += zq;
            o_prev = f.origin[i];
            let link = &self.links[i];
            if link.mass == 0.0 {
                scratch.force.push(Vec3::zeros());
                scratch.moment.push(Vec3::zeros());
                scratch.com_arm.push(Vec3::zeros());
                continue;
            }
            let r = f.rot[i] * lift::<T>(&link.com);
            let a_c = acc + al.cross(&r) + w.cross(&w.cross(&r));
            // I_world v = R (I (Rᵀ v)): three matrix–vector products instead of R I Rᵀ.
            let inertia = lift_m::<T>(&link.inertia);
            let rt = f.rot[i].transpose();
            let iw_al = f.rot[i] * (inertia * (rt * al));
            let iw_w = f.rot[i] * (inertia * (rt * w));
            scratch.force.push(a_c * T::cst(link.mass));
            scratch.moment.push(iw_al + w.cross(&iw_w));
            scratch.com_arm.push(r);
        }
        // Backward pass: forces and moments about each joint origin.
        let mut f_next = Vec3::<T>::zeros();
        let mut n_next = Vec3::<T>::zeros();
        for i in (0..n).rev() {
            let lever = if i + 1 < n { f.origin[i + 1] - f.origin[i] } else { Vec3::zeros() };
            let n_i = scratch.moment[i] + scratch.com_arm[i].cross(&scratch.force[i]) + n_next + lever.cross(&f_next);
            let f_i = scratch.force[i] + f_next;
            tau[i] = f.axis[i].dot(&n_i);
            n_next = n_i;
            f_next = f_i;
        }
    }

    /// Joint-space inertia by the composite-rigid-body algorithm, written into `m` (n × n).
    /// Column `i`: the composite of links `i..n` accelerated by a unit `q̈_i` from rest needs
    /// the force `F = m_C z_i × (c_C − o_i)` and the moment `I_C z_i` about its COM `c_C`, so
    /// `M_ji = z_jᵀ (I_C z_i + (c_C − o_j) × F)` for `j ≤ i`.
    pub fn mass_matrix_into(&self, f: &Frames<f64>, m: &mut crate::math::DMat) {
        let n = self.dof();
        let mut mass = 0.0;
        let mut first = Vector3::zeros(); // Σ m_k c_k
        let mut second = Matrix3::zeros(); // Σ (R I Rᵀ + m_k (|c_k|² I − c_k c_kᵀ)) about the origin
        for i in (0..n).rev() {
            let link = &self.links[i];
            if link.mass > 0.0 {
                let c = f.origin[i] + f.rot[i] * link.com;
                mass += link.mass;
                first += c * link.mass;
                second += f.rot[i] * link.inertia * f.rot[i].transpose()
                    + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * link.mass;
            }
            if mass == 0.0 {
                for j in 0..=i {
                    m[(i, j)] = 0.0;
                    m[(j, i)] = 0.0;
                }
                continue;
            }
            let cc = first / mass;
            let i_c = second - (Matrix3::identity() * cc.norm_squared() - cc * cc.transpose()) * mass;
            let z = f.axis[i];
            let force = z.cross(&(cc - f.origin[i])) * mass;
            let moment_c = i_c * z;
            for j in 0..=i {
                let v = f.axis[j].dot(&(moment_c + (cc - f.origin[j]).cross(&force)));
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
        }
    }

    /// Kinetic energy `T = ½ Σ (m |v_c|² + ωᵀ I ω)` (J), computed from body velocities
    /// (independently of `M(q)`).
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let f = self.frames(q);
        let mut w = Vector3::zeros();
        let mut v = Vector3::zeros();
        let mut o_prev = if self.dof() > 0 { f.origin[0] } else { Vector3::zeros() };
        let mut e = 0.0;
        for i in 0..self.dof() {
            v += w.cross(&(f.origin[i] - o_prev));
            o_prev = f.origin[i];
            w += f.axis[i] * qd[i];
            let link = &self.links[i];
            let r = f.rot[i] * link.com;
            let vc = v + w.cross(&r);
            let iw = f.rot[i] * link.inertia * f.rot[i].transpose();
            e += 0.5 * (link.mass * vc.norm_squared() + w.dot(&(iw * w)));
        }
        e
    }

    /// Potential energy `U = −Σ m gᵀ p_c` (J), zero at the world origin.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let f = self.frames(q);
        (0..self.dof())
            .map(|i| {
                let p = f.origin[i] + f.rot[i] * self.links[i].com;
                -self.links[i].mass * self.gravity.dot(&p)
            })
            .sum()
    }
}
