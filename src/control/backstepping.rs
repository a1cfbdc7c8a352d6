//! Backstepping outer loop (method.md §2).
//!
//! With `e = (q − q_d, q̇ − q̇_d)`, synthetic acceleration
//! `a = q̈_d − K_d (q̇ − q̇_d) − K_p (q − q_d)`, feedback law `Ψ = M(q) a + c(q, q̇) + g(q)`,
//! synthetic control `ζ = τ = Rᵀ Φ` and control error `w = ζ − Ψ`, the error dynamics are
//! `ė = A e + B w`, `A = [[0, I], [−K_p, −K_d]]`, `B = [[0], [M⁻¹]]`.
//! The Lyapunov function `V = eᵀ P e + wᵀ Λ w` with `AᵀP + PA = −Q` has
//! `V̇ = −eᵀQe + 2wᵀ(BᵀPe + Λ(ζ̇ − Ψ̇))`; the required torque rate
//! `ζ̇_req = Ψ̇ − Λ⁻¹(Γ w + BᵀPe)` makes `V̇ = −eᵀQe − 2wᵀΓw < 0`.
//!
//! `Ψ̇` is the exact total derivative along the actual motion (`q̇`, `q̈ = M⁻¹(τ − c − g)`,
//! `ȧ = q⃛_d − K_d(q̈ − q̈_d) − K_p(q̇ − q̇_d)`), by dual numbers through Newton–Euler.
//!
//! **The plant's state is an input**, as pinocchio's `aba(model, data, q, v, tau, fext)`
//! takes `fext`: the closed loop ([`crate::sim`]) computes the plant once per evaluation —
//! `M(q)`'s Cholesky factor, every external load once, and the acceleration of the
//! controller's model `q̈ = M⁻¹(τ + τ_ext − c − g)` with the loads it knows
//! ([`crate::model::loads`]) — and hands the controller a [`PlantState`]. Known loads enter
//! the law as `Ψ = M a + c + g − τ_ext` with `Ψ̇ = d/dt(M a + c + g) − τ̇_ext`,
//! `τ̇_ext = ∂τ_ext/∂t + ∂τ_ext/∂q q̇ + ∂τ_ext/∂q̇ q̈` (dual numbers again). Then
//! `M(q̈ − a) = w` as without loads: the error dynamics, `V` and `q(t)` are those of the
//! unloaded model.

use super::{ControllerSettings, ReferenceSample};
use crate::error::FieldError;
use crate::math::{cholesky_solve_in_place, lyapunov_decoupled_joints, quadratic_form, DMat, DVec};
use crate::model::{Model, Workspace};

/// What the controller is told of the plant at one instant (computed once per evaluation by
/// the closed loop, [`crate::sim::ClosedLoop::evaluate_into`]).
#[derive(Clone, Copy, Debug)]
pub struct PlantState<'a> {
    /// Cholesky factor `L` of `M(q) = L Lᵀ` (the identity when `M` is singular).
    pub chol: &'a DMat,
    /// The acceleration of the controller's model `q̈ = M⁻¹(τ + τ_ext − c − g)` (rad/s²; `τ_ext`
    /// of the known loads).
    pub qdd: &'a DVec,
    /// The known loads' generalized force `τ_ext` (N·m) and its rate `τ̇_ext` along the
    /// motion (N·m/s); `None` without known loads.
    pub known_loads: Option<(&'a DVec, &'a DVec)>,
}

/// The controller with its gains and the Lyapunov matrix `P`.
#[derive(Clone, Debug)]
pub struct Backstepping {
    /// `K_p` diagonal (1/s²).
    pub kp: DVec,
    /// `K_d` diagonal (1/s).
    pub kd: DVec,
    /// `Q` (2n × 2n).
    pub q: DMat,
    /// `P` solving `AᵀP + PA = −Q` (2n × 2n).
    pub p: DMat,
    /// `Λ` diagonal.
    pub lambda: DVec,
    /// `Γ` diagonal.
    pub gamma: DVec,
}

/// Everything the controller computes at one state.
#[derive(Clone, Debug)]
pub struct ControlOutput {
    /// `P e` (scratch).
    pub pe: DVec,
    /// Synthetic acceleration `a` (rad/s²).
    pub a: DVec,
    /// `ȧ` (rad/s³).
    pub a_rate: DVec,
    /// Tracking error `e = (q − q_d, q̇ − q̇_d)` (rad, rad/s).
    pub e: DVec,
    /// Feedback law `Ψ = M a + c + g − τ_ext` (N·m).
    pub psi: DVec,
    /// `Ψ̇` (N·m/s).
    pub psi_rate: DVec,
    /// Control error `w = ζ − Ψ` (N·m).
    pub w: DVec,
    /// `BᵀPe = M⁻¹ (P e)_{n..2n}`.
    pub bt_p_e: DVec,
    /// Required torque rate `ζ̇_req` (N·m/s).
    pub zeta_rate_req: DVec,
    /// Lyapunov function `V`.
    pub v: f64,
    /// Design derivative `−eᵀQe − 2wᵀΓw`.
    pub v_rate_design: f64,
    /// `eᵀQe` (kept for [`Backstepping::v_rate_actual`]).
    pub e_q_e: f64,
}

/// `A = [[0, I], [−K_p, −K_d]]` for diagonal gains.
fn closed_loop_matrix(kp: &DVec, kd: &DVec) -> DMat {
    let n = kp.len();
    let mut a = DMat::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        a[(n + i, i)] = -kp[i];
        a[(n + i, n + i)] = -kd[i];
    }
    a
}

impl ControlOutput {
    /// Zeroed output for `n` joints.
    pub fn zeros(n: usize) -> Self {
        ControlOutput {
            pe: DVec::zeros(2 * n),
            a: DVec::zeros(n),
            a_rate: DVec::zeros(n),
            e: DVec::zeros(2 * n),
            psi: DVec::zeros(n),
            psi_rate: DVec::zeros(n),
            w: DVec::zeros(n),
            bt_p_e: DVec::zeros(n),
            zeta_rate_req: DVec::zeros(n),
            v: 0.0,
            v_rate_design: 0.0,
            e_q_e: 0.0,
        }
    }
}

impl Backstepping {
    /// Build from settings for `n` joints. Errors name the offending field.
    pub fn new(s: &ControllerSettings, n: usize) -> std::result::Result<Self, FieldError> {
        let get = |name: &str, v: &super::PerJoint| -> std::result::Result<DVec, FieldError> {
            let x = v.expand(n).ok_or_else(|| {
                FieldError::new(format!("controller.{name}"), format!("needs one value or {n} values"))
            })?;
            // (A subnormal gain has an infinite reciprocal: every solve would fail.)
            if let Some(i) = x.iter().position(|g| !crate::math::usable_gain(*g)) {
                return Err(FieldError::new(
                    format!("controller.{name}[{i}]"),
                    format!(
                        "gains must be positive and finite, at least {:e} (their reciprocals must stay finite), got {:e}",
                        crate::math::MIN_POSITIVE_SETTING,
                        x[i]
                    ),
                ));
            }
            Ok(DVec::from_vec(x))
        };
        let kp = get("kp", &s.kp)?;
        let kd = get("kd", &s.kd)?;
        let qp = get("q_position", &s.q_position)?;
        let qv = get("q_velocity", &s.q_velocity)?;
        let lambda = get("lambda", &s.lambda)?;
        let gamma = get("gamma", &s.gamma)?;
        let mut q = DMat::zeros(2 * n, 2 * n);
        for i in 0..n {
            q[(i, i)] = qp[i];
            q[(n + i, n + i)] = qv[i];
        }
        // The gains are diagonal, so `P` has its closed form per joint (exact, and never
        // fails for positive gains).
        let p = lyapunov_decoupled_joints(kp.as_slice(), kd.as_slice(), qp.as_slice(), qv.as_slice());
        Ok(Backstepping { kp, kd, q, p, lambda, gamma })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.kp.len()
    }

    /// Closed-loop matrix `A = [[0, I], [−K_p, −K_d]]`.
    pub fn a_matrix(&self) -> DMat {
        closed_loop_matrix(&self.kp, &self.kd)
    }

    /// Evaluate the outer loop at state `(q, q̇)` with muscle torque `tau = RᵀΦ`, the plant's
    /// state `plant` and the model quantities of the last [`Model::evaluate_into`] in `ws`
    /// (`M`, `c + g` and the dual frames). Writes into `out` without allocating.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_into(
        &self,
        model: &Model,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        tau: &DVec,
        r: &ReferenceSample,
        plant: &PlantState,
        out: &mut ControlOutput,
    ) {
        let n = self.dof();
        let qdd = plant.qdd;
        for i in 0..n {
            let ep = q[i] - r.q[i];
            let ev = qd[i] - r.qd[i];
            out.e[i] = ep;
            out.e[n + i] = ev;
            out.a[i] = r.qdd[i] - self.kd[i] * ev - self.kp[i] * ep;
            out.a_rate[i] = r.qddd[i] - self.kd[i] * (qdd[i] - r.qdd[i]) - self.kp[i] * ev;
        }
        model.psi_into(
            ws,
            qd,
            qdd.as_slice(),
            out.a.as_slice(),
            out.a_rate.as_slice(),
            &mut out.psi,
            &mut out.psi_rate,
        );
        if let Some((known, known_rate)) = plant.known_loads {
            out.psi -= known;
            out.psi_rate -= known_rate;
        }
        out.pe.gemv(1.0, &self.p, &out.e, 0.0);
        let (mut v, mut vq, mut vw) = (out.e.dot(&out.pe), 0.0, 0.0);
        for i in 0..n {
            out.w[i] = tau[i] - out.psi[i];
            out.bt_p_e[i] = out.pe[n + i];
        }
        cholesky_solve_in_place(plant.chol, &mut out.bt_p_e);
        for i in 0..n {
            out.zeta_rate_req[i] = out.psi_rate[i] - (self.gamma[i] * out.w[i] + out.bt_p_e[i]) / self.lambda[i];
            v += self.lambda[i] * out.w[i] * out.w[i];
            vw += self.gamma[i] * out.w[i] * out.w[i];
        }
        vq += quadratic_form(&self.q, &out.e);
        out.e_q_e = vq;
        out.v = v;
        out.v_rate_design = -vq - 2.0 * vw;
    }

    /// The actual `V̇ = −eᵀQe + 2wᵀ(BᵀPe + Λ(ζ̇ − Ψ̇))` for the torque rate `zeta_rate`
    /// actually delivered by the muscles (`eᵀQe` from `out`, as the evaluation computed it).
    pub fn v_rate_actual(&self, out: &ControlOutput, zeta_rate: &DVec) -> f64 {
        let n = self.dof();
        let s: f64 =
            (0..n).map(|i| out.w[i] * (out.bt_p_e[i] + self.lambda[i] * (zeta_rate[i] - out.psi_rate[i]))).sum();
        -out.e_q_e + 2.0 * s
    }
}
