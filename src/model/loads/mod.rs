//! External loads: a machine acting on the body (spec loads.md).
//!
//! A machine (a robot handle, an exercise-machine spring, a joint drive) adds a generalized
//! force `τ_ext(t, q, q̇)` to the plant:
//!
//! `M(q) q̈ + c(q, q̇) + g(q) = τ + τ_ext`,   `τ = R(q)ᵀ Φ(S)`,   `τ_ext = Σ_loads τ_ℓ`.
//!
//! | kind | force | `τ_ℓ` |
//! |---|---|---|
//! | `joint_torque` | a drive, constant or a table by coordinate | given (N·m, or N on a prismatic coordinate) |
//! | `gravity_assist` | a robot carrying a fraction `f` of the weight | `f g(q)` |
//! | `body_force` | world force `F(t)` at a body point, constant or a table | `J_pᵀ F` |
//! | `spring_damper` | anchor `x₀` → point: `F = −K (d − L₀ d/‖d‖) − D ẋ_p`, `d = x_p − x₀` | `J_pᵀ F` |
//! | `velocity_field` | a viscous handle field `F = B ẋ_p` | `J_pᵀ B J_p q̇` |
//! | `coordinate_limit` | OpenSim's `CoordinateLimitForce`: a spring and damper beyond a coordinate's limits | on that coordinate ([`CoordinateLimit`]) |
//! | `external_force` | OpenSim's `ExternalForce`: a tabulated force at a tabulated point and a free torque on a body ([`ExternalForce`]) | `J_xᵀ F + J_ωᵀ T` |
//!
//! `x_p`, `ẋ_p = J_p q̇` and `J_p` are the point's world position, velocity and translational
//! Jacobian (`model::rigid::Tree::point_jacobian_into`). With `L₀ = 0` the spring is
//! `F = −K (x_p − x₀) − D ẋ_p`; with `L₀ > 0` and the point on its anchor (`d = 0`, no
//! direction) the spring's part is zero. A 2 × 2 `B` acts in the world x–y plane (the plane of a planar
//! model), e.g. the curl field of Shadmehr & Mussa-Ivaldi (1994),
//! `B = [[0, 13], [−13, 0]] N·s/m` ([`CURL_FIELD_B_N_S_M`]).
//!
//! **Known** loads enter the controller's model: `Ψ = M a + c + g − τ_ext` and
//! `Ψ̇ = d/dt(M a + c + g) − τ̇_ext` with the exact
//! `τ̇_ext = ∂τ_ext/∂t + ∂τ_ext/∂q q̇ + ∂τ_ext/∂q̇ q̈` (actual `q̈`), obtained by evaluating
//! the same code on dual numbers (`t + ε`, `q + ε q̇`, `q̇ + ε q̈`), so the error dynamics and
//! `q(t)` are those of the unloaded model. **Unknown** loads act on the plant only.
//!
//! Every load is evaluated by one generic function ([`Load::generalized_force_into`]) over
//! `Scalar`: on `f64` for the plant, on [`Dual`] for `τ̇_ext`.

mod series;

pub use series::TimeSeries;

use super::rigid::{lift, lift_m, BodyPoint, Frames, RneaScratch, Tree};
use crate::math::{DVec, Dual, Mat3, Scalar, Vec3};
use nalgebra::{Matrix3, Vector3};

/// Viscosity of the curl field of Shadmehr & Mussa-Ivaldi, *Adaptive representation of
/// dynamics during learning of a motor task*, J. Neurosci. 14(5):3208–3224 (1994):
/// `B = [[0, 13], [−13, 0]] N·s/m` on the hand velocity in the horizontal plane.
pub const CURL_FIELD_B_N_S_M: f64 = 13.0;

/// A joint drive's torque per coordinate.
#[derive(Clone, Debug, PartialEq)]
pub enum TorqueSource {
    /// Constant (N·m per coordinate, in the order of `q`).
    Constant(Vec<f64>),
    /// Tabulated per coordinate (`None`: zero on that coordinate).
    Table(Vec<Option<TimeSeries>>),
}

/// A body force in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub enum ForceSource {
    /// Constant (N).
    Constant(Vector3<f64>),
    /// Tabulated components `F_x, F_y, F_z` (N).
    Table(Box<[TimeSeries; 3]>),
}

/// The frame a load's data are expressed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataFrame {
    /// The world (OpenSim's `ground`).
    Ground,
    /// A body's frame (index into [`Tree::bodies`]).
    Body(usize),
}

/// OpenSim's `ExternalForce` (gait.md §2, opensim-core `ExternalForce::computeForce`): at the
/// data time `t_d = t + t_offset` (the run's clock `t` is 0 at a motion's first frame, the
/// data's are the motion's own),
///
/// * the force `F = R_E f(t_d)` with `f` tabulated in frame `E` (`force_expressed_in_body`);
/// * the point `x = o_P + R_P p(t_d)` with `p` tabulated in frame `P`
///   (`point_expressed_in_body`), re-expressed in the applied body at the current posture (a
///   point given in ground stays put in ground while the body moves under it); without a
///   point, the body's origin;
/// * the free torque `T = R_E m(t_d)` (in the force's frame; a pure torque, not moved to the
///   point),
///
/// act on the applied body `B` as a body force: `τ_c = J_x,cᵀ F + J_ω,cᵀ T` with the
/// translational Jacobian of `B` at `x` and its angular Jacobian. Each tabulated component is
/// an interpolating natural cubic spline of the data (OpenSim's `GCVSpline` of degree 3),
/// exact on dual numbers, so `τ̇_ext` along the motion includes `ḟ`, `ṗ`, `ṁ`.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalForce {
    /// The body the force acts on (`applied_to_body`).
    pub body: usize,
    /// The frame of the force and the torque.
    pub force_frame: DataFrame,
    /// The frame of the point.
    pub point_frame: DataFrame,
    /// `f(t)` (N), if the force is applied.
    pub force: Option<Box<[TimeSeries; 3]>>,
    /// `p(t)` (m), if a point is given.
    pub point: Option<Box<[TimeSeries; 3]>>,
    /// `m(t)` (N·m), if a torque is applied.
    pub torque: Option<Box<[TimeSeries; 3]>>,
    /// `t_offset` (s): the data's time at the run's `t = 0`.
    pub time_offset_s: f64,
}

impl ExternalForce {
    /// World rotation and origin of a data frame at the frames `f`.
    fn frame<T: Scalar>(tree: &Tree, f: &Frames<T>, which: DataFrame) -> (Mat3<T>, Vec3<T>) {
        match which {
            DataFrame::Ground => (Mat3::identity(), Vec3::zeros()),
            DataFrame::Body(b) => {
                let body = &tree.bodies[b];
                let (rj, oj) = (f.rot[body.joint], f.origin[body.joint]);
                let r = match &body.rotation {
                    None => rj,
                    Some(r0) => rj * lift_m::<T>(r0),
                };
                (r, oj + rj * lift::<T>(&body.origin))
            }
        }
    }

    /// The world force, torque and point at `(t, q)` (frames `f`).
    fn world<T: Scalar>(&self, tree: &Tree, f: &Frames<T>, t: T) -> (Vec3<T>, Vec3<T>, Vec3<T>) {
        let td = t + T::cst(self.time_offset_s);
        let sample = |c: &[TimeSeries; 3]| {
            let [a, b, d] = TimeSeries::eval3(c, td);
            Vec3::new(a, b, d)
        };
        let (re, _) = Self::frame(tree, f, self.force_frame);
        let force = self.force.as_deref().map_or(Vec3::zeros(), |c| re * sample(c));
        let torque = self.torque.as_deref().map_or(Vec3::zeros(), |c| re * sample(c));
        let x = match self.point.as_deref() {
            Some(c) => {
                let (rp, op) = Self::frame(tree, f, self.point_frame);
                op + rp * sample(c)
            }
            None => Self::frame(tree, f, DataFrame::Body(self.body)).1,
        };
        (force, torque, x)
    }
}

/// SimTK's `Function::Step` from 0 to 1 over `[x0, x1]`: `10t³ − 15t⁴ + 6t⁵` with
/// `t = (x − x0)/(x1 − x0)` in `[0, 1]`, 0 below and 1 above (the quintic with zero first
/// and second derivatives at both ends).
fn smooth_step<T: Scalar>(x: T, x0: f64, x1: f64) -> T {
    let t = (x - T::cst(x0)) * T::cst(1.0 / (x1 - x0));
    if t.re() <= 0.0 {
        T::zero()
    } else if t.re() >= 1.0 {
        T::one()
    } else {
        t * t * t * (T::cst(10.0) + t * (T::cst(-15.0) + t * T::cst(6.0)))
    }
}

/// OpenSim's `CoordinateLimitForce` (Simulation/Model/CoordinateLimitForce.cpp) on one
/// coordinate `q`, in SI units (rad for a rotational coordinate; OpenSim's file gives the
/// limits and transition in degrees and the stiffness and damping per degree, which the
/// importer converts). With the smooth step `S(x; x₀, x₁)` rising from 0 to 1 over
/// `[x₀, x₁]` (SimTK's `Function::Step`: `10t³ − 15t⁴ + 6t⁵`) and `Δ` the transition:
///
/// * `k_up = K_up S(q; q_up, q_up + Δ)`, `k_lo = K_lo (1 − S(q; q_lo − Δ, q_lo))`;
/// * `τ = −k_up (q − q_up) + k_lo (q_lo − q) − c (k_up/K_up + k_lo/K_lo) q̇`.
///
/// The damping ramps with the stiffness' normalised step; sinew takes that step itself,
/// so a zero stiffness gives no damping on its side (OpenSim's `k/K` is then 0/0).
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateLimit {
    /// The coordinate (index in `q`).
    pub coordinate: usize,
    /// `q_up` (rad or m).
    pub upper_limit: f64,
    /// `K_up` (N·m/rad or N/m).
    pub upper_stiffness: f64,
    /// `q_lo` (rad or m).
    pub lower_limit: f64,
    /// `K_lo` (N·m/rad or N/m).
    pub lower_stiffness: f64,
    /// `c` (N·m·s/rad or N·s/m).
    pub damping: f64,
    /// `Δ` (rad or m, > 0).
    pub transition: f64,
}

impl CoordinateLimit {
    /// The generalized force on the coordinate at `(q, q̇)` (N·m or N).
    pub fn force<T: Scalar>(&self, q: T, qd: T) -> T {
        let up = smooth_step(q, self.upper_limit, self.upper_limit + self.transition);
        let lo = T::one() - smooth_step(q, self.lower_limit - self.transition, self.lower_limit);
        let spring = -(up * T::cst(self.upper_stiffness)) * (q - T::cst(self.upper_limit))
            + lo * T::cst(self.lower_stiffness) * (T::cst(self.lower_limit) - q);
        spring - T::cst(self.damping) * (up + lo) * qd
    }
}

/// What a load is and its parameters (validated, SI units).
#[derive(Clone, Debug, PartialEq)]
pub enum LoadKind {
    /// A drive on the joints.
    JointTorque(TorqueSource),
    /// A fraction of gravity carried by a robot: `τ = f g(q)`.
    GravityAssist {
        /// `f` (dimensionless; 1 carries the whole weight).
        fraction: f64,
    },
    /// A world force at a body point.
    BodyForce {
        /// The point.
        point: BodyPoint,
        /// The force.
        force: ForceSource,
    },
    /// A spring and damper from a world anchor to a body point.
    SpringDamper {
        /// The point.
        point: BodyPoint,
        /// Anchor `x₀` (m, world frame).
        anchor: Vector3<f64>,
        /// `K` (N/m).
        stiffness: Matrix3<f64>,
        /// `D` (N·s/m).
        damping: Matrix3<f64>,
        /// Rest length `L₀` (m).
        rest_length_m: f64,
    },
    /// A viscous field `F = B ẋ_p` on a body point.
    VelocityField {
        /// The point.
        point: BodyPoint,
        /// `B` (N·s/m; a 2 × 2 field in the upper-left block).
        b: Matrix3<f64>,
    },
    /// OpenSim's `ExternalForce`: tabulated force, point and free torque on a body.
    ExternalForce(Box<ExternalForce>),
    /// A passive spring and damper beyond a coordinate's limits.
    CoordinateLimit(CoordinateLimit),
}

impl LoadKind {
    /// Name as written in problem files.
    pub fn name(&self) -> &'static str {
        match self {
            LoadKind::JointTorque(_) => "joint_torque",
            LoadKind::GravityAssist { .. } => "gravity_assist",
            LoadKind::BodyForce { .. } => "body_force",
            LoadKind::SpringDamper { .. } => "spring_damper",
            LoadKind::VelocityField { .. } => "velocity_field",
            LoadKind::CoordinateLimit(_) => "coordinate_limit",
            LoadKind::ExternalForce(_) => "external_force",
        }
    }
}

/// One validated load.
#[derive(Clone, Debug, PartialEq)]
pub struct Load {
    /// Unique name (the `load_<name>_…` columns).
    pub name: String,
    /// Whether the controller's model includes it.
    pub known: bool,
    /// Kind and parameters.
    pub kind: LoadKind,
}

/// The world force, position and velocity of a point load at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointForce<T: Scalar> {
    /// `F` (N, world frame).
    pub force: Vec3<T>,
    /// `x_p` (m).
    pub position: Vec3<T>,
    /// `ẋ_p` (m/s).
    pub velocity: Vec3<T>,
}

/// Reused buffers of [`Load::generalized_force_into`].
#[derive(Clone, Debug)]
pub struct LoadScratch<T: Scalar> {
    jac: Vec<Vec3<T>>,
    ang: Vec<Vec3<T>>,
    zero: Vec<T>,
    rnea: RneaScratch<T>,
}

impl<T: Scalar> LoadScratch<T> {
    /// Buffers for `n` coordinates.
    pub fn new(n: usize) -> Self {
        LoadScratch {
            jac: vec![Vec3::zeros(); n],
            ang: vec![Vec3::zeros(); n],
            zero: vec![T::zero(); n],
            rnea: RneaScratch::default(),
        }
    }
}

impl Load {
    /// The body point of a point load.
    pub fn point(&self) -> Option<&BodyPoint> {
        match &self.kind {
            LoadKind::BodyForce { point, .. }
            | LoadKind::SpringDamper { point, .. }
            | LoadKind::VelocityField { point, .. } => Some(point),
            _ => None,
        }
    }

    /// Whether the load has a world force and a point to record (`…_fx_n`, `…_x_m` columns):
    /// the point loads and an `external_force`.
    pub(crate) fn has_point_columns(&self) -> bool {
        self.point().is_some() || matches!(self.kind, LoadKind::ExternalForce(_))
    }

    /// This load's generalized force `τ_ℓ(t, q, q̇)` into `tau` (length n, overwritten), at
    /// the frames `f` of `q`; a point load also returns its world force, position and
    /// velocity. On dual numbers (`f` with tangent `q̇`, `qd` with tangent `q̈`, `t` with
    /// tangent 1) the tangent of `tau` is `τ̇_ℓ` along the motion.
    pub fn generalized_force_into<T: Scalar>(
        &self,
        tree: &Tree,
        f: &Frames<T>,
        t: T,
        qd: &[T],
        s: &mut LoadScratch<T>,
        tau: &mut [T],
    ) -> Option<PointForce<T>> {
        let Some(w) = self.body_wrench(tree, f, t, qd, s) else {
            match &self.kind {
                LoadKind::JointTorque(TorqueSource::Constant(v)) => {
                    for (x, c) in tau.iter_mut().zip(v) {
                        *x = T::cst(*c);
                    }
                }
                LoadKind::JointTorque(TorqueSource::Table(series)) => {
                    for (x, c) in tau.iter_mut().zip(series) {
                        *x = c.as_ref().map_or(T::zero(), |sr| sr.eval(t));
                    }
                }
                LoadKind::CoordinateLimit(limit) => {
                    tau.iter_mut().for_each(|x| *x = T::zero());
                    let c = limit.coordinate;
                    tau[c] = limit.force(f.q[c], qd[c]);
                }
                LoadKind::GravityAssist { fraction } => {
                    // g(q): Newton–Euler at rest with gravity.
                    tree.inverse_dynamics_into(f, &s.zero, &s.zero, true, &mut s.rnea, tau);
                    for x in tau.iter_mut() {
                        *x *= T::cst(*fraction);
                    }
                }
                _ => tau.iter_mut().for_each(|x| *x = T::zero()),
            }
            return None;
        };
        // τ_c = J_x,cᵀ F + J_ω,cᵀ T (the Jacobians at the point, left in the scratch).
        for (g, (col, ang)) in tau.iter_mut().zip(s.jac.iter().zip(&s.ang)) {
            *g = col.dot(&w.force) + ang.dot(&w.torque);
        }
        Some(PointForce { force: w.force, position: w.point, velocity: w.velocity })
    }

    /// The body force this load applies at `(t, q, q̇)` (frames `f`): its force at its point
    /// and its free torque, on the joint frame carrying its body (world coordinates), with
    /// the point's velocity; `None` for a load that acts on coordinates (a joint drive, a
    /// coordinate limit, gravity assistance). Leaves the point's translational Jacobian in
    /// `s.jac` and the body's angular Jacobian in `s.ang` (zero for a point load).
    pub(crate) fn body_wrench<T: Scalar>(
        &self,
        tree: &Tree,
        f: &Frames<T>,
        t: T,
        qd: &[T],
        s: &mut LoadScratch<T>,
    ) -> Option<Wrench<T>> {
        let velocity = |jac: &[Vec3<T>]| jac.iter().zip(qd).fold(Vec3::zeros(), |v, (col, w)| v + col * *w);
        if let LoadKind::ExternalForce(e) = &self.kind {
            let (force, torque, x) = e.world(tree, f, t);
            let frame = tree.bodies[e.body].joint;
            let at = BodyPoint { body: e.body, frame, local: Vector3::zeros() };
            tree.point_jacobian_into(f, &at, &x, &mut s.jac);
            tree.angular_jacobian_into(f, frame, &mut s.ang);
            let v = velocity(&s.jac);
            return Some(Wrench { frame, force, point: x, torque, velocity: v });
        }
        let point = self.point()?;
        let x = tree.point_position(f, point);
        tree.point_jacobian_into(f, point, &x, &mut s.jac);
        s.ang.iter_mut().for_each(|a| *a = Vec3::zeros());
        let v = velocity(&s.jac);
        let force = match &self.kind {
            LoadKind::BodyForce { force: ForceSource::Constant(fc), .. } => lift(fc),
            LoadKind::BodyForce { force: ForceSource::Table(c), .. } => {
                Vec3::new(c[0].eval(t), c[1].eval(t), c[2].eval(t))
            }
            LoadKind::SpringDamper { anchor, stiffness, damping, rest_length_m, .. } => {
                let d = x - lift::<T>(anchor);
                // Stretch d − L₀ d/‖d‖ (just d without a rest length). At zero length
                // (point on its anchor) d/‖d‖ has no direction: the spring's force there is
                // defined as zero, the mean over all directions (and its derivative with it).
                let stretch = if *rest_length_m > 0.0 {
                    let len2 = d.dot(&d);
                    if len2.re() > 0.0 {
                        d * (T::one() - T::cst(*rest_length_m) / len2.sqrt())
                    } else {
                        Vec3::zeros()
                    }
                } else {
                    d
                };
                -(lift_m::<T>(stiffness) * stretch) - lift_m::<T>(damping) * v
            }
            LoadKind::VelocityField { b, .. } => lift_m::<T>(b) * v,
            _ => Vec3::zeros(),
        };
        Some(Wrench { frame: point.frame, force, point: x, torque: Vec3::zeros(), velocity: v })
    }
}

/// A force at a point and a free torque on one joint frame (world coordinates): what a load,
/// an actuator or a muscle applies to a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wrench<T: Scalar> {
    /// The joint frame carrying the body.
    pub frame: usize,
    /// Force (N).
    pub force: Vec3<T>,
    /// Its point of application (m).
    pub point: Vec3<T>,
    /// Free torque (N·m).
    pub torque: Vec3<T>,
    /// The point's velocity (m/s).
    pub velocity: Vec3<T>,
}

/// One load's sample at one state (for records and reports).
#[derive(Clone, Debug, PartialEq)]
pub struct LoadSample {
    /// Generalized force `τ_ℓ` (N·m per coordinate).
    pub tau: DVec,
    /// Power delivered by the machine `q̇ᵀ τ_ℓ` (W); for a point load it equals `Fᵀ ẋ_p`.
    pub power_w: f64,
    /// World force, position and velocity of a point load.
    pub point: Option<PointForce<f64>>,
}

/// The validated loads of a problem (empty: no machine).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loads {
    /// In file order.
    pub items: Vec<Load>,
}

/// Reused buffers and results of [`Loads::evaluate_into`] and [`Loads::known_rate_into`].
#[derive(Clone, Debug)]
pub struct LoadWorkspace {
    /// `τ_ext` of the known loads (N·m).
    pub known: DVec,
    /// `τ̇_ext` of the known loads along the motion (N·m/s).
    pub known_rate: DVec,
    /// `τ_ext` of the unknown loads (N·m).
    pub unknown: DVec,
    /// Per load, in order.
    pub samples: Vec<LoadSample>,
    real: LoadScratch<f64>,
    dual: LoadScratch<Dual>,
    tau: Vec<f64>,
    tau_dual: Vec<Dual>,
    qd_dual: Vec<Dual>,
}

impl LoadWorkspace {
    /// Buffers for `loads` on `n` coordinates.
    pub fn new(loads: &Loads, n: usize) -> Self {
        LoadWorkspace {
            known: DVec::zeros(n),
            known_rate: DVec::zeros(n),
            unknown: DVec::zeros(n),
            samples: loads
                .items
                .iter()
                .map(|l| LoadSample {
                    tau: DVec::zeros(n),
                    power_w: 0.0,
                    point: l.has_point_columns().then(|| PointForce {
                        force: Vector3::zeros(),
                        position: Vector3::zeros(),
                        velocity: Vector3::zeros(),
                    }),
                })
                .collect(),
            real: LoadScratch::new(n),
            dual: LoadScratch::new(n),
            tau: vec![0.0; n],
            tau_dual: vec![Dual::default(); n],
            qd_dual: vec![Dual::default(); n],
        }
    }
}

impl Loads {
    /// No loads.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Whether some load is known to the controller.
    pub(crate) fn any_known(&self) -> bool {
        self.items.iter().any(|l| l.known)
    }

    /// Whether some load is unknown to the controller.
    pub(crate) fn any_unknown(&self) -> bool {
        self.items.iter().any(|l| !l.known)
    }

    /// The loads known to the controller (`known = true`) or the others.
    pub fn only(&self, known: bool) -> Loads {
        Loads { items: self.items.iter().filter(|l| l.known == known).cloned().collect() }
    }

    /// Every load at `(t, q, q̇)` (`f`: the frames of `q`): the sums for known and unknown
    /// loads and one sample per load, into `w`. No allocation.
    pub fn evaluate_into(&self, tree: &Tree, f: &Frames<f64>, t: f64, qd: &[f64], w: &mut LoadWorkspace) {
        w.known.fill(0.0);
        w.unknown.fill(0.0);
        for (load, sample) in self.items.iter().zip(w.samples.iter_mut()) {
            let point = load.generalized_force_into(tree, f, t, qd, &mut w.real, &mut w.tau);
            let sum = if load.known { &mut w.known } else { &mut w.unknown };
            let mut power = 0.0;
            for i in 0..w.tau.len() {
                sample.tau[i] = w.tau[i];
                sum[i] += w.tau[i];
                power += qd[i] * w.tau[i];
            }
            sample.power_w = power;
            sample.point = point;
        }
    }

    /// `τ̇_ext` of the known loads along the motion into `w.known_rate`: the loads on dual
    /// numbers, `f_dual` the dual frames of `q` (tangent `q̇`), `q̇ + ε q̈`, `t + ε`.
    pub fn known_rate_into(
        &self,
        tree: &Tree,
        f_dual: &Frames<Dual>,
        t: f64,
        qd: &[f64],
        qdd: &[f64],
        w: &mut LoadWorkspace,
    ) {
        w.known_rate.fill(0.0);
        for i in 0..qd.len() {
            w.qd_dual[i] = Dual::new(qd[i], qdd[i]);
        }
        for load in self.items.iter().filter(|l| l.known) {
            load.generalized_force_into(tree, f_dual, Dual::new(t, 1.0), &w.qd_dual, &mut w.dual, &mut w.tau_dual);
            for i in 0..qd.len() {
                w.known_rate[i] += w.tau_dual[i].du;
            }
        }
    }

    /// The `trajectory.csv` columns of the loads (see [`Loads::write_values`]): per load
    /// `load_<name>_<coordinate>_nm` for every coordinate, `load_<name>_power_w`, and for a
    /// point load `…_fx_n, _fy_n, _fz_n` (world force), `…_x_m, _y_m, _z_m` (point).
    pub(crate) fn column_names(&self, coordinates: &[String]) -> Vec<String> {
        let mut h = Vec::new();
        for l in &self.items {
            let name = &l.name;
            for c in coordinates {
                h.push(format!("load_{name}_{c}_nm"));
            }
            h.push(format!("load_{name}_power_w"));
            if l.has_point_columns() {
                for s in ["fx_n", "fy_n", "fz_n", "x_m", "y_m", "z_m"] {
                    h.push(format!("load_{name}_{s}"));
                }
            }
        }
        h
    }

    /// The values of [`Loads::column_names`] from the samples in `w`, into `out` (cleared).
    pub(crate) fn write_values(&self, w: &LoadWorkspace, out: &mut Vec<f64>) {
        out.clear();
        for s in &w.samples {
            out.extend(s.tau.iter());
            out.push(s.power_w);
            if let Some(p) = &s.point {
                out.extend(p.force.iter());
                out.extend(p.position.iter());
            }
        }
    }

    /// Where each load's values start in `Loads::write_values` and whether it has point
    /// columns: `(offset of the first generalized force, offset of power, offset of F_x if a
    /// point load)`.
    pub fn layout(&self, n: usize) -> Vec<(usize, usize, Option<usize>)> {
        let mut k = 0;
        self.items
            .iter()
            .map(|l| {
                let start = k;
                k += n + 1;
                let point = l.has_point_columns().then(|| {
                    let at = k;
                    k += 6;
                    at
                });
                (start, start + n, point)
            })
            .collect()
    }
}
