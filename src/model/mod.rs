//! The musculoskeletal model: a rigid serial chain ([`rigid`]), muscle paths ([`geometry`])
//! and Hill-type muscles ([`muscle`]).
//!
//! Everything here is exact: dynamics by recursive Newton–Euler, moment arms from the
//! geometric Jacobian, and time derivatives (`dL/dt`, `dR/dt`, `Ψ̇`) by forward-mode dual
//! numbers through the same kernels.

pub mod geometry;
pub mod muscle;
pub mod rigid;

use crate::math::{DMat, DVec, Dual};
pub use geometry::{Geometry, PathPoint};
pub use muscle::{HillMuscle, ParallelElement};
pub use rigid::{Body, Chain, Joint};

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

/// A validated model: chain plus muscles.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Problem name.
    pub name: String,
    /// The rigid-body chain.
    pub chain: Chain,
    /// The muscles, in file order.
    pub muscles: Vec<Muscle>,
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
    /// `R(q) = −∂L/∂q` (m × n, m).
    pub moment_arms: DMat,
    /// `dR/dt` along `q̇` (m × n, m/s).
    pub moment_arm_rate: DMat,
}

impl Model {
    /// Degrees of freedom `n`.
    pub fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// Number of muscles `m`.
    pub fn n_muscles(&self) -> usize {
        self.muscles.len()
    }

    /// Index of the muscle called `name`.
    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.muscles.iter().position(|m| m.name == name)
    }

    /// Joint-space inertia `M(q)` (kg·m²): column `j` is the gravity-free inverse dynamics at
    /// rest with unit acceleration of joint `j`.
    pub fn mass_matrix(&self, q: &[f64]) -> DMat {
        let n = self.dof();
        let f = self.chain.frames(q);
        let zero = vec![0.0; n];
        let mut m = DMat::zeros(n, n);
        let mut e = vec![0.0; n];
        for j in 0..n {
            e[j] = 1.0;
            let col = self.chain.inverse_dynamics_in(&f, &zero, &e, false);
            m.set_column(j, &DVec::from_vec(col));
            e[j] = 0.0;
        }
        (&m + m.transpose()) * 0.5
    }

    /// `M`, `c` and `g` at `(q, q̇)`.
    pub fn dynamics(&self, q: &[f64], qd: &[f64]) -> Dynamics {
        let n = self.dof();
        let f = self.chain.frames(q);
        let zero = vec![0.0; n];
        let c = self.chain.inverse_dynamics_in(&f, qd, &zero, false);
        let g = self.chain.inverse_dynamics_in(&f, &zero, &zero, true);
        Dynamics { mass_matrix: self.mass_matrix(q), coriolis: DVec::from_vec(c), gravity: DVec::from_vec(g) }
    }

    /// Inverse dynamics `Ψ = M(q) a + c(q, q̇) + g(q)` (N·m) and its exact total time
    /// derivative `Ψ̇` along `(q̇, q̈, ȧ)` (forward-mode dual numbers).
    pub fn inverse_dynamics_with_rate(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        a: &[f64],
        a_rate: &[f64],
    ) -> (DVec, DVec) {
        let n = self.dof();
        let qq: Vec<Dual> = (0..n).map(|i| Dual::new(q[i], qd[i])).collect();
        let vv: Vec<Dual> = (0..n).map(|i| Dual::new(qd[i], qdd[i])).collect();
        let aa: Vec<Dual> = (0..n).map(|i| Dual::new(a[i], a_rate[i])).collect();
        let tau = self.chain.inverse_dynamics(&qq, &vv, &aa, true);
        (DVec::from_iterator(n, tau.iter().map(|t| t.re)), DVec::from_iterator(n, tau.iter().map(|t| t.du)))
    }

    /// Muscle lengths `L(q)` (m).
    pub fn muscle_lengths(&self, q: &[f64]) -> DVec {
        self.muscle_kinematics(q, &vec![0.0; self.dof()]).length
    }

    /// Moment arms `R(q) = −∂L/∂q` (m × n, m).
    pub fn moment_arms(&self, q: &[f64]) -> DMat {
        self.muscle_kinematics(q, &vec![0.0; self.dof()]).moment_arms
    }

    /// Lengths, moment arms and their exact time derivatives along `q̇`.
    pub fn muscle_kinematics(&self, q: &[f64], qd: &[f64]) -> MuscleKinematics {
        let n = self.dof();
        let m = self.n_muscles();
        let qq: Vec<Dual> = (0..n).map(|i| Dual::new(q[i], qd[i])).collect();
        let f = self.chain.frames(&qq);
        let mut out = MuscleKinematics {
            length: DVec::zeros(m),
            length_rate: DVec::zeros(m),
            moment_arms: DMat::zeros(m, n),
            moment_arm_rate: DMat::zeros(m, n),
        };
        let mut arms = vec![Dual::default(); n];
        for (i, mu) in self.muscles.iter().enumerate() {
            let l = mu.geometry.length_and_arms(&qq, &f, &mut arms);
            out.length[i] = l.re;
            out.length_rate[i] = l.du;
            for j in 0..n {
                out.moment_arms[(i, j)] = arms[j].re;
                out.moment_arm_rate[(i, j)] = arms[j].du;
            }
        }
        out
    }

    /// Total mechanical energy `T + U` (J) of the passive linkage.
    pub fn mechanical_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        self.chain.kinetic_energy(q, qd) + self.chain.potential_energy(q)
    }
}
