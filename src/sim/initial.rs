//! Initial state (method.md §4): at rest at `q₀`, with initial muscle forces from static
//! optimisation
//!
//! `minimise Σ (Φ_i/F_max,i)²  subject to  R(q₀)ᵀ Φ = g(q₀),  Φ_min ≤ Φ ≤ Φ_cap`,
//!
//! where the cap is physiological: at rest (`u = 0`, `g = 1`)
//! `Φ_cap = a_max F_max f_L(L_CE) + F_PE(L_CE)` with `L_CE = L(q₀) − Φ⁻¹(Φ)`. The tendon
//! stretch is small, so a few fixed-point passes (evaluating `f_L` at the previous pass's
//! `S`) converge. Then `S₀ = Φ⁻¹(Φ₀)`.

use crate::error::{Result, SinewError};
use crate::math::{DMat, DVec};
use crate::model::Model;
use crate::qp::{BoxEqQp, BoxEqQpSolver, ClarabelQp, QpSettings, QpStatus};
use crate::resolver::MuscleLimits;
use serde::{Deserialize, Serialize};

/// Default half-width of the random initial posture around the target (deg), as in the
/// paper's experiment (±10° per joint).
pub const DEFAULT_SPREAD_DEG: f64 = 10.0;
/// Fixed-point passes for the force cap (tendon stretch is ≤ 4 % of `L_slack`).
pub const CAP_PASSES: usize = 4;

/// How the initial posture is chosen (the model always starts at rest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialPosture {
    /// Uniformly within `±spread_deg` of the reference's target, per joint, from the seed.
    RandomAroundTarget {
        /// Half-width (deg).
        spread_deg: f64,
    },
    /// A given posture (deg).
    Fixed {
        /// Joint angles (deg).
        q_deg: Vec<f64>,
    },
    /// The reference's own starting posture `q_d(0)` (written `{"type": "reference_start"}`;
    /// a struct variant so that unknown fields are rejected).
    ReferenceStart {},
}

impl Default for InitialPosture {
    fn default() -> Self {
        InitialPosture::RandomAroundTarget { spread_deg: DEFAULT_SPREAD_DEG }
    }
}

/// SplitMix64: a tiny, well-known deterministic generator (Steele, Lea & Flood 2014), so that
/// a seed gives the same initial posture on every platform.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Seeded generator.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The state the simulation starts from.
#[derive(Clone, Debug)]
pub struct InitialState {
    /// Joint angles (rad).
    pub q: DVec,
    /// Joint velocities (rad/s), zero.
    pub qd: DVec,
    /// Muscle forces from static optimisation (N).
    pub phi: DVec,
    /// Tendon lengths `S₀ = Φ⁻¹(Φ₀)` (m).
    pub s: DVec,
}

/// Static optimisation at `q` with per-muscle limits: the forces (N) that hold the posture.
/// `context` names the problem in errors.
pub fn static_optimisation(model: &Model, q: &[f64], limits: &[MuscleLimits], context: &str) -> Result<DVec> {
    let n = model.dof();
    let m = model.n_muscles();
    let dynm = model.dynamics(q, &vec![0.0; n]);
    let lengths = model.muscle_lengths(q);
    let arms = model.moment_arms(q);
    let f_max = DVec::from_iterator(m, model.muscles.iter().map(|mu| mu.hill.f_max));
    // Normalised variables x = Φ/F_max: minimise ½ xᵀ(2I)x, (Rᵀ diag(F_max)) x = g.
    let mut bm = DMat::zeros(n, m);
    for j in 0..m {
        for i in 0..n {
            bm[(i, j)] = arms[(j, i)] * f_max[j];
        }
    }
    let w = vec![2.0; m];
    let c = vec![0.0; m];
    let lo: Vec<f64> = (0..m).map(|j| limits[j].force_min_frac).collect();
    let mut phi = DVec::zeros(m);
    let mut solver = ClarabelQp::default();
    for _pass in 0..CAP_PASSES {
        let hi: Vec<f64> = (0..m)
            .map(|j| {
                let h = &model.muscles[j].hill;
                let l_ce = lengths[j] - h.tendon_length(phi[j]);
                (limits[j].a_max * h.f_max * h.force_length(l_ce) + h.parallel_force(l_ce)) / h.f_max
            })
            .collect();
        if let Some(j) = (0..m).find(|&j| hi[j] < lo[j]) {
            return Err(SinewError::Infeasible {
                context: format!("{context}: initial posture"),
                reason: format!(
                    "muscle {} cannot even reach its minimum force {:.1} N at q0 (cap {:.1} N)",
                    model.muscles[j].name,
                    lo[j] * f_max[j],
                    hi[j] * f_max[j]
                ),
            });
        }
        let p = BoxEqQp { w: &w, c: &c, b_mat: &bm, b: dynm.gravity.as_slice(), lo: &lo, hi: &hi };
        let sol = solver.solve(&p, &QpSettings::default());
        match sol.status {
            QpStatus::Solved => {}
            QpStatus::Saturated => {
                return Err(SinewError::Infeasible {
                    context: format!("{context}: initial posture"),
                    reason: format!(
                        "q0 = {:?} deg cannot be held within the muscle limits: the best forces leave a torque error of {:.3} N·m (gravity torque {:?} N·m)",
                        q.iter().map(|x| (x.to_degrees() * 100.0).round() / 100.0).collect::<Vec<_>>(),
                        sol.residual,
                        dynm.gravity.iter().map(|x| (x * 1000.0).round() / 1000.0).collect::<Vec<_>>()
                    ),
                })
            }
            QpStatus::Failed { reason } => {
                return Err(SinewError::Infeasible { context: format!("{context}: static optimisation"), reason })
            }
        }
        phi = sol.u.component_mul(&f_max);
    }
    Ok(phi)
}

impl InitialState {
    /// Rest at `q` with forces from static optimisation.
    pub fn at_rest(model: &Model, q: DVec, limits: &[MuscleLimits], context: &str) -> Result<Self> {
        let phi = static_optimisation(model, q.as_slice(), limits, context)?;
        let s = DVec::from_iterator(
            model.n_muscles(),
            model.muscles.iter().zip(phi.iter()).map(|(mu, f)| mu.hill.tendon_length(*f)),
        );
        Ok(InitialState { qd: DVec::zeros(q.len()), q, phi, s })
    }
}
