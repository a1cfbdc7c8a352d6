//! The musculoskeletal model: a kinematic tree of rigid bodies ([`rigid`]), muscle paths
//! ([`path`]) and Hill-type muscles behind one contract ([`muscle`]); their limits
//! ([`limits`]), the external loads a machine adds ([`loads`]), the actuators other than
//! muscles ([`actuators`]) and the muscles' metabolic energy rate ([`metabolics`]).
//!
//! Everything here is exact: dynamics by recursive Newton–Euler, moment arms from the
//! geometric Jacobian, and time derivatives (`dL/dt`, `dR/dt`, `Ψ̇`) by forward-mode dual
//! numbers through the same kernels.

pub mod actuators;
pub mod coordinate;
pub mod curves;
pub mod function;
pub mod joint_frames;
pub mod limits;
pub mod loads;
pub mod metabolics;
pub mod muscle;
pub mod path;
pub mod rigid;

use crate::math::{DMat, DVec, Dual};
pub use actuators::ActuatorKind;
pub use actuators::{Actuator, Actuators};
pub(crate) use coordinate::display_values;
pub use coordinate::MotionType;
pub use function::CoordinateFunction;
pub use function::FunctionSpec;
pub use joint_frames::JointFrames;
pub use joint_frames::Placement;
pub use limits::LimitsPatch;
pub use limits::MuscleLimits;
pub use loads::{Load, LoadKind, LoadWorkspace, Loads};
pub use loads::{TimeSeries, Wrench};
pub use muscle::AuthorsCurves;
pub use muscle::ParallelElement;
pub use muscle::{CurveFamily, Curves, HillMuscle, OpenSimCurves, OpenSimFamily};
pub use path::wrap::Quadrant;
pub use path::wrap::{PathWrap, WrapShape, Wrapping};
pub use path::PointKind;
pub use path::{Geometry, PathPoint};
pub use rigid::{Body, Joint, JointKind};
pub use rigid::{BodyPoint, PointKinematics, Tree};

/// Name reserved for the fixed world body in muscle paths and load points.
pub const GROUND: &str = "ground";

/// The key that stands for every muscle in per-muscle maps (weights, recruitment, limits,
/// study capacities); a named entry overrides it. No muscle may be called `*`.
pub const ALL_MUSCLES: &str = "*";

/// Reused buffers of the hot-path evaluation ([`Model::evaluate_into`]); its public fields
/// hold the results of the last evaluation.
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Muscle lengths, moment arms and rates.
    pub kin: MuscleKinematics,
    /// `M(q)`.
    pub mass_matrix: DMat,
    /// `c(q, q̇) + g(q)` (N·m).
    pub bias: DVec,
    frames_dual: rigid::Frames<Dual>,
    frames: rigid::Frames<f64>,
    rnea: rigid::RneaScratch<f64>,
    rnea_dual: rigid::RneaScratch<Dual>,
    crba: rigid::CrbaScratch,
    qq: Vec<Dual>,
    vv: Vec<Dual>,
    aa: Vec<Dual>,
    tau_dual: Vec<Dual>,
    arms: Vec<Dual>,
    path: path::PathScratch<Dual>,
    path_real: path::PathScratch<f64>,
    arms_real: Vec<f64>,
    zero: Vec<f64>,
}

impl Workspace {
    /// The joint frames of the last [`Model::evaluate_into`].
    pub fn frames(&self) -> &rigid::Frames<f64> {
        &self.frames
    }

    /// The dual joint frames of the last [`Model::evaluate_into`] (tangent `q̇`).
    pub(crate) fn frames_dual(&self) -> &rigid::Frames<Dual> {
        &self.frames_dual
    }

    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let (n, m) = (model.dof(), model.n_muscles());
        let mut ws = Workspace {
            kin: MuscleKinematics {
                length: DVec::zeros(m),
                length_rate: DVec::zeros(m),
                moment_arms: DMat::zeros(m, n),
                moment_arm_rate: DMat::zeros(m, n),
            },
            mass_matrix: DMat::zeros(n, n),
            bias: DVec::zeros(n),
            frames_dual: rigid::Frames::default(),
            frames: rigid::Frames::default(),
            rnea: rigid::RneaScratch::default(),
            rnea_dual: rigid::RneaScratch::default(),
            crba: rigid::CrbaScratch::default(),
            qq: vec![Dual::default(); n],
            vv: vec![Dual::default(); n],
            aa: vec![Dual::default(); n],
            tau_dual: vec![Dual::default(); n],
            arms: vec![Dual::default(); n],
            path: path::PathScratch::default(),
            path_real: path::PathScratch::default(),
            arms_real: vec![0.0; n],
            zero: vec![0.0; n],
        };
        // Grow every buffer once so that later evaluations never allocate.
        model.evaluate_into(&vec![0.0; n], &vec![0.0; n], &mut ws);
        let z = vec![0.0; n];
        let (mut a, mut b) = (DVec::zeros(n), DVec::zeros(n));
        model.psi_into(&mut ws, &z, &z, &z, &z, &mut a, &mut b);
        model.static_into(&z, &z, &z, &mut ws, &mut a);
        ws
    }
}

/// One muscle: its name, its path and its Hill parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Muscle {
    /// Name (unique), e.g. `DELT1`.
    pub name: String,
    /// Length as a function of the joint angles.
    pub geometry: Geometry,
    /// Contraction dynamics.
    pub hill: HillMuscle,
}

/// A validated model: the tree plus muscles.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Problem name.
    pub name: String,
    /// The kinematic tree of rigid bodies.
    pub tree: Tree,
    /// The muscles, in file order.
    pub muscles: Vec<Muscle>,
    /// The joints as the model names them (where joint reactions are reported).
    pub joints: Vec<JointFrames>,
}

/// `M(q)`, `c(q, q̇) = C(q, q̇) q̇` and `g(q)`, with `M q̈ + c + g = τ`.
#[derive(Clone, Debug)]
pub struct Dynamics {
    /// Joint-space inertia `M(q)` (n × n, kg·m²).
    pub mass_matrix: DMat,
    /// Coriolis and centrifugal torques `c` (N·m).
    pub coriolis: DVec,
    /// Gravity torques `g = ∂U/∂q` (N·m).
    pub gravity: DVec,
}

/// Muscle lengths, moment arms and their time derivatives at `(q, q̇)`.
#[derive(Clone, Debug)]
pub struct MuscleKinematics {
    /// `L(q)` (m), one per muscle.
    pub length: DVec,
    /// `dL/dt = −R q̇` (m/s).
    pub length_rate: DVec,
    /// `R(q)` (m × n, m): `−∂L/∂q`, or OpenSim's force model over a non-geodesic wrap
    /// ([`path`]).
    pub moment_arms: DMat,
    /// `dR/dt` along `q̇` (m × n, m/s).
    pub moment_arm_rate: DMat,
}

impl Model {
    /// Degrees of freedom `n`.
    pub fn dof(&self) -> usize {
        self.tree.dof()
    }

    /// Number of muscles `m`.
    pub fn n_muscles(&self) -> usize {
        self.muscles.len()
    }

    /// A posture `q` (model units) as text in display units, rounded to `decimals`:
    /// `[a, b] deg` for an all-rotational model, each value with its unit otherwise
    /// (`display_values`).
    pub fn posture_text(&self, q: &[f64], decimals: i32) -> String {
        let types = self.tree.motion_types();
        let shown: Vec<f64> = q.iter().zip(types).map(|(x, t)| t.to_display(*x)).collect();
        display_values(&shown, types, decimals)
    }

    /// Index of the muscle called `name`.
    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.muscles.iter().position(|m| m.name == name)
    }

    /// Joint-space inertia `M(q)` (kg·m²), by the composite-rigid-body algorithm.
    pub fn mass_matrix(&self, q: &[f64]) -> DMat {
        let n = self.dof();
        let mut m = DMat::zeros(n, n);
        self.tree.mass_matrix_into(&self.tree.frames(q), &mut rigid::CrbaScratch::default(), &mut m);
        m
    }

    /// `M`, `c` and `g` at `(q, q̇)`.
    pub fn dynamics(&self, q: &[f64], qd: &[f64]) -> Dynamics {
        let n = self.dof();
        let f = self.tree.frames(q);
        let zero = vec![0.0; n];
        let c = self.tree.inverse_dynamics_in(&f, qd, &zero, false);
        let g = self.tree.inverse_dynamics_in(&f, &zero, &zero, true);
        let mut mass_matrix = DMat::zeros(n, n);
        self.tree.mass_matrix_into(&f, &mut rigid::CrbaScratch::default(), &mut mass_matrix);
        Dynamics { mass_matrix, coriolis: DVec::from_vec(c), gravity: DVec::from_vec(g) }
    }

    /// Muscle lengths `L(q)` (m).
    pub fn muscle_lengths(&self, q: &[f64]) -> DVec {
        self.muscle_kinematics(q, &vec![0.0; self.dof()]).length
    }

    /// Moment arms `R(q)` (m × n, m; see [`MuscleKinematics::moment_arms`]).
    pub fn moment_arms(&self, q: &[f64]) -> DMat {
        self.muscle_kinematics(q, &vec![0.0; self.dof()]).moment_arms
    }

    /// Lengths, moment arms and their exact time derivatives along `q̇`.
    pub fn muscle_kinematics(&self, q: &[f64], qd: &[f64]) -> MuscleKinematics {
        let mut ws = Workspace::new(self);
        self.evaluate_into(q, qd, &mut ws);
        ws.kin
    }

    /// The hot-path evaluation at `(q, q̇)` into reused buffers: dual frames (value and time
    /// derivative), muscle kinematics, `M(q)` (composite rigid body) and `c + g` (one
    /// Newton–Euler pass). No heap allocation once `ws` is sized for this model.
    pub fn evaluate_into(&self, q: &[f64], qd: &[f64], ws: &mut Workspace) {
        self.muscle_geometry_dual_into(q, qd, ws);
        ws.zero.fill(0.0);
        self.tree.mass_matrix_into(&ws.frames, &mut ws.crba, &mut ws.mass_matrix);
        self.tree.inverse_dynamics_into(&ws.frames, qd, &ws.zero, true, &mut ws.rnea, ws.bias.as_mut_slice());
    }

    /// The muscle part of [`Model::evaluate_into`]: the dual joint frames (tangent `q̇`) and their
    /// real parts, `L`, `R`, `dL/dt` and `dR/dt` into `ws.kin` — the same numbers, bit for bit.
    pub(crate) fn muscle_geometry_dual_into(&self, q: &[f64], qd: &[f64], ws: &mut Workspace) {
        let n = self.dof();
        for i in 0..n {
            ws.qq[i] = Dual::new(q[i], qd[i]);
        }
        self.tree.frames_into(&ws.qq, &mut ws.frames_dual);
        ws.frames_dual.real_into(&mut ws.frames);
        for (i, mu) in self.muscles.iter().enumerate() {
            let l = mu.geometry.length_and_arms(&self.tree, &ws.qq, &ws.frames_dual, &mut ws.arms, &mut ws.path);
            ws.kin.length[i] = l.re;
            ws.kin.length_rate[i] = l.du;
            for j in 0..n {
                ws.kin.moment_arms[(i, j)] = ws.arms[j].re;
                ws.kin.moment_arm_rate[(i, j)] = ws.arms[j].du;
            }
        }
    }

    /// What static optimisation needs at one frame, on real numbers only: the muscle
    /// lengths `L(q)`, moment arms `R(q)`, lengthening speeds `dL/dt = −R q̇` (OpenSim's: the
    /// tangent points' velocities fixed on their obstacles, which is the exact `dL/dt`
    /// wherever `R = −∂L/∂q`) into `ws.kin` (its `moment_arm_rate` is left as it was), and
    /// `τ = M(q) q̈ + c(q, q̇) + g(q)` (one Newton–Euler pass) into `tau`. No heap allocation
    /// once `ws` is sized for this model.
    pub fn static_into(&self, q: &[f64], qd: &[f64], qdd: &[f64], ws: &mut Workspace, tau: &mut DVec) {
        self.muscle_geometry_into(q, qd, ws);
        self.tree.inverse_dynamics_into(&ws.frames, qd, qdd, true, &mut ws.rnea, tau.as_mut_slice());
    }

    /// The muscle part of [`Model::static_into`] alone, on real numbers: `L(q)`, `R(q)` and
    /// `dL/dt = −R q̇` into `ws.kin` (its `moment_arm_rate` is left as it was), the joint
    /// frames into `ws.frames`.
    pub fn muscle_geometry_into(&self, q: &[f64], qd: &[f64], ws: &mut Workspace) {
        let n = self.dof();
        self.tree.frames_into(q, &mut ws.frames);
        for (i, mu) in self.muscles.iter().enumerate() {
            let l = mu.geometry.length_and_arms(&self.tree, q, &ws.frames, &mut ws.arms_real, &mut ws.path_real);
            ws.kin.length[i] = l;
            let mut rate = 0.0;
            for j in 0..n {
                ws.kin.moment_arms[(i, j)] = ws.arms_real[j];
                rate -= ws.arms_real[j] * qd[j];
            }
            ws.kin.length_rate[i] = rate;
        }
    }

    /// The muscle lengths `L(q)` alone into `ws.kin.length` (the joint frames into
    /// `ws.frames`): the lengths of [`Model::muscle_geometry_into`], bit for bit, without the
    /// moment arms (`ws.kin`'s other fields are left as they were).
    pub fn muscle_lengths_into(&self, q: &[f64], ws: &mut Workspace) {
        self.tree.frames_into(q, &mut ws.frames);
        for (i, mu) in self.muscles.iter().enumerate() {
            ws.kin.length[i] = mu.geometry.length(q, &ws.frames, &mut ws.path_real);
        }
    }

    /// `Ψ = M a + c + g` and its exact time derivative `Ψ̇` along `(q̇, q̈, ȧ)`, using the dual
    /// frames of the last [`Model::evaluate_into`] (whose tangent is `q̇`).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn psi_into(
        &self,
        ws: &mut Workspace,
        qd: &[f64],
        qdd: &[f64],
        a: &[f64],
        a_rate: &[f64],
        psi: &mut DVec,
        psi_rate: &mut DVec,
    ) {
        let n = self.dof();
        for i in 0..n {
            ws.vv[i] = Dual::new(qd[i], qdd[i]);
            ws.aa[i] = Dual::new(a[i], a_rate[i]);
        }
        self.tree.inverse_dynamics_into(&ws.frames_dual, &ws.vv, &ws.aa, true, &mut ws.rnea_dual, &mut ws.tau_dual);
        for i in 0..n {
            psi[i] = ws.tau_dual[i].re;
            psi_rate[i] = ws.tau_dual[i].du;
        }
    }

    /// Total mechanical energy `T + U` (J) of the passive linkage.
    pub fn mechanical_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        self.tree.kinetic_energy(q, qd) + self.tree.potential_energy(q)
    }
}
