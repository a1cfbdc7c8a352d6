//! De Groote–Fregly 2016: smooth closed-form curves, every one invertible in closed form —
//! exactly as OpenSim 4.6's `DeGrooteFregly2016Muscle` implements them (including OpenSim's
//! corrections of the paper's constants, noted below).
//!
//! De Groote, F., Kinney, A.L., Rao, A.V., Fregly, B.J. *Evaluation of direct collocation
//! optimal control problem formulations for solving the muscle redundancy problem.*
//! Ann. Biomed. Eng. 44:2922–2936 (2016), supplementary material.
//!
//! ## Tendon (`calcTendonForceMultiplier`)
//! `f̃_T(ε) = c₁ exp(k_T (1 + ε − c₂)) − c₃` with `c₁ = 0.2`, `c₂ = 1`, `c₃ = 0.2` and
//! `k_T = ln((1 + c₃)/c₁)/(1 + ε₀ − c₂)` so that `f̃_T(ε₀) = 1`, `ε₀` =
//! [`DeGroote2016::tendon_strain_at_one_norm_force`]. Zero at `ε = 0`; negative (down to
//! `−c₃`) for a compressed tendon, as in OpenSim. Inverse
//! `ε = ln((f̃_T + c₃)/c₁)/k_T + c₂ − 1`.
//!
//! ## Active force–length (`calcActiveForceLengthMultiplier`)
//! A sum of three Gaussian-like terms `Σᵢ b₁ᵢ exp(−½ (x − b₂ᵢ)²/(b₃ᵢ + b₄ᵢ x)²)` evaluated at
//! `x = (l̃ − 1)/w + 1`, `w` = [`DeGroote2016::active_force_width_scale`].
//!
//! ## Passive fibre (`calcPassiveForceMultiplier`)
//! `f_PE = (e^{k_PE (l̃ − 1)/ε₀ᴹ} − o)/(e^{k_PE} − o)`, `o = e^{k_PE (l̃_min − 1)/ε₀ᴹ}`,
//! `k_PE = 4`, `l̃_min = 0.2`, `ε₀ᴹ` = [`DeGroote2016::passive_fiber_strain_at_one_norm_force`]:
//! OpenSim shifts the paper's curve so that it is zero at `l̃_min` (negative below).
//!
//! ## Force–velocity (`calcForceVelocityMultiplier`, `calcForceVelocityInverseCurve`)
//! `f_V(ṽ) = d₁ ln(d₂ṽ + d₃ + √((d₂ṽ + d₃)² + 1)) + d₄` (an `asinh`), with inverse
//! `ṽ = (sinh((f_V − d₄)/d₁) − d₃)/d₂`; `f_V(−1) = 0`, `f_V(0) = 1`, `f_V(1) ≈ 1.794`.
//! Both are defined for every real argument (OpenSim documents the domain `ṽ ∈ [−1, 1]`).

use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Active force–length term 1 `(b₁₁, b₂₁, b₃₁, b₄₁)` (OpenSim `DeGrooteFregly2016Muscle`;
/// values from simtk.org/projects/optcntrlmuscle with `b₁₁` adjusted so that `f_L(1) = 1`).
pub const ACTIVE_TERM_1: [f64; 4] =
    [0.815_067_113_424_354_2, 1.055_033_428_970_575, 0.162_384_573_599_574, 0.063_303_448_465_465];
/// Active force–length term 2 `(b₁₂, b₂₂, b₃₂, b₄₂)` (De Groote et al. 2016 supplement).
pub const ACTIVE_TERM_2: [f64; 4] =
    [0.433_004_984_392_647, 0.716_775_413_397_760, -0.029_947_116_970_696, 0.200_356_847_296_188];
/// Active force–length term 3 `(b₁₃, b₂₃, b₃₃, b₄₃)`, `b₃₃ = ½√½` (De Groote et al. 2016).
pub const ACTIVE_TERM_3: [f64; 4] = [0.1, 1.0, 0.353_553_390_593_274, 0.0];
/// Passive exponential shape `k_PE` (De Groote et al. 2016; OpenSim `kPE`).
pub const K_PE: f64 = 4.0;
/// Normalised fibre length at which OpenSim's passive curve is zero (`m_minNormFiberLength`).
pub const MIN_NORM_FIBER_LENGTH: f64 = 0.2;
/// Tendon curve `c₁` (De Groote et al. 2016).
pub const C1: f64 = 0.2;
/// Tendon curve `c₂` (OpenSim uses 1.0 instead of the paper's 0.995 so that `f̃_T(0) = 0`).
pub const C2: f64 = 1.0;
/// Tendon curve `c₃` (OpenSim uses 0.2 instead of the paper's 0.25).
pub const C3: f64 = 0.2;
/// Force–velocity `d₁` (OpenSim re-solved `d₁`, `d₄` so that the curve passes through
/// (−1, 0) and (0, 1)).
pub const D1: f64 = -0.321_134_612_798_980_8;
/// Force–velocity `d₂` (De Groote et al. 2016).
pub const D2: f64 = -8.149;
/// Force–velocity `d₃` (De Groote et al. 2016).
pub const D3: f64 = -0.374;
/// Force–velocity `d₄` (OpenSim, see [`D1`]).
pub const D4: f64 = 0.882_532_773_324_991_2;

/// Parameters of the De Groote–Fregly 2016 curves; `Default` is OpenSim 4.6's
/// `DeGrooteFregly2016Muscle`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeGroote2016 {
    /// Tendon strain at `F_max`, `ε₀` (dimensionless; OpenSim
    /// `tendon_strain_at_one_norm_force`, default 0.049).
    pub tendon_strain_at_one_norm_force: f64,
    /// Passive fibre strain at `F_max`, `ε₀ᴹ` (dimensionless; OpenSim
    /// `passive_fiber_strain_at_one_norm_force`, default 0.6).
    pub passive_fiber_strain_at_one_norm_force: f64,
    /// Horizontal stretch `w ≥ 1` of the active force–length curve about `l̃ = 1`
    /// (dimensionless; OpenSim `active_force_width_scale`, default 1).
    pub active_force_width_scale: f64,
    /// Fibre damping `β`: adds `β ṽ F_max` to the fibre force (dimensionless, ≥ 0; OpenSim
    /// `fiber_damping`, default 0).
    pub fiber_damping: f64,
    /// Drop the passive fibre force (OpenSim `ignore_passive_fiber_force`, default false).
    pub ignore_passive_fiber_force: bool,
    /// Lowest activation (dimensionless, in [0, 1); OpenSim's `min_control`, default 0).
    pub minimum_activation: f64,
}

impl Default for DeGroote2016 {
    fn default() -> Self {
        DeGroote2016 {
            tendon_strain_at_one_norm_force: 0.049,
            passive_fiber_strain_at_one_norm_force: 0.6,
            active_force_width_scale: 1.0,
            fiber_damping: 0.0,
            ignore_passive_fiber_force: false,
            minimum_activation: 0.0,
        }
    }
}

/// `(field, reason)` when `value` is not finite or fails `ok`.
fn check(field: &str, value: f64, ok: bool, reason: &str) -> Result<(), FieldError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("{reason} (got {value})")))
    }
}

/// One Gaussian-like term `b₁ exp(−½ (x − b₂)²/(b₃ + b₄ x)²)` and its derivative.
fn gaussian_like(x: f64, [b1, b2, b3, b4]: [f64; 4]) -> (f64, f64) {
    let den = b3 + b4 * x;
    let d = x - b2;
    let value = b1 * (-0.5 * d * d / (den * den)).exp();
    // d/dx of the exponent: −(x − b₂)/den² + (x − b₂)² b₄/den³ = −(x − b₂)(b₃ + b₂ b₄)/den³.
    (value, -value * d * (b3 + b2 * b4) / (den * den * den))
}

impl DeGroote2016 {
    /// Checks every parameter against the ranges OpenSim accepts
    /// (`DeGrooteFregly2016Muscle::extendFinalizeFromProperties`); `Err(FieldError::new(field, reason))`.
    pub fn validate(&self) -> Result<(), FieldError> {
        let e = self.tendon_strain_at_one_norm_force;
        check("tendon_strain_at_one_norm_force", e, e > 0.0, "must be > 0")?;
        let p = self.passive_fiber_strain_at_one_norm_force;
        check("passive_fiber_strain_at_one_norm_force", p, p > 0.0, "must be > 0")?;
        let w = self.active_force_width_scale;
        check("active_force_width_scale", w, w >= 1.0, "must be ≥ 1")?;
        check("fiber_damping", self.fiber_damping, self.fiber_damping >= 0.0, "must be ≥ 0")?;
        let m = self.minimum_activation;
        check("minimum_activation", m, (0.0..1.0).contains(&m), "must be in [0, 1)")
    }

    /// Tendon exponential stiffness `k_T = ln((1 + c₃)/c₁)/(1 + ε₀ − c₂)`.
    pub(crate) fn k_t(&self) -> f64 {
        ((1.0 + C3) / C1).ln() / (1.0 + self.tendon_strain_at_one_norm_force - C2)
    }

    /// Normalised tendon force `f̃_T(ε)`.
    pub fn tendon_force(&self, strain: f64) -> f64 {
        C1 * (self.k_t() * (1.0 + strain - C2)).exp() - C3
    }

    /// Tendon stiffness `df̃_T/dε`.
    pub fn tendon_force_slope(&self, strain: f64) -> f64 {
        let k = self.k_t();
        C1 * k * (k * (1.0 + strain - C2)).exp()
    }

    /// Inverse of [`Self::tendon_force`] in closed form; `−∞` for `force ≤ −c₃` (the
    /// curve's lower asymptote, never reached).
    pub fn tendon_strain(&self, force: f64) -> f64 {
        if force > -C3 {
            ((force + C3) / C1).ln() / self.k_t() + C2 - 1.0
        } else {
            f64::NEG_INFINITY
        }
    }

    /// `(f_L, df_L/dl̃)` at `l`.
    fn active(&self, l: f64) -> (f64, f64) {
        let w = self.active_force_width_scale;
        let x = (l - 1.0) / w + 1.0;
        let (v1, d1) = gaussian_like(x, ACTIVE_TERM_1);
        let (v2, d2) = gaussian_like(x, ACTIVE_TERM_2);
        let (v3, d3) = gaussian_like(x, ACTIVE_TERM_3);
        (v1 + v2 + v3, (d1 + d2 + d3) / w)
    }

    /// Active force–length multiplier `f_L(l̃)`.
    pub fn active_force_length(&self, l: f64) -> f64 {
        self.active(l).0
    }

    /// `df_L/dl̃`.
    pub fn active_force_length_slope(&self, l: f64) -> f64 {
        self.active(l).1
    }

    /// OpenSim's offset `o` and denominator `e^{k_PE} − o` of the passive curve.
    fn passive_offset(&self) -> (f64, f64) {
        let o = (K_PE * (MIN_NORM_FIBER_LENGTH - 1.0) / self.passive_fiber_strain_at_one_norm_force).exp();
        (o, K_PE.exp() - o)
    }

    /// Passive fibre force `f_PE(l̃)` (zero at `l̃ = 0.2`, zero everywhere if
    /// `ignore_passive_fiber_force`).
    pub fn passive_force_length(&self, l: f64) -> f64 {
        if self.ignore_passive_fiber_force {
            return 0.0;
        }
        let (o, den) = self.passive_offset();
        ((K_PE * (l - 1.0) / self.passive_fiber_strain_at_one_norm_force).exp() - o) / den
    }

    /// `df_PE/dl̃`.
    pub fn passive_force_length_slope(&self, l: f64) -> f64 {
        if self.ignore_passive_fiber_force {
            return 0.0;
        }
        let e0 = self.passive_fiber_strain_at_one_norm_force;
        let (_, den) = self.passive_offset();
        K_PE * (K_PE * (l - 1.0) / e0).exp() / (e0 * den)
    }

    /// Force–velocity multiplier `f_V(ṽ) = d₁ asinh(d₂ṽ + d₃) + d₄`.
    pub fn force_velocity(&self, v: f64) -> f64 {
        D1 * (D2 * v + D3).asinh() + D4
    }

    /// `df_V/dṽ = d₁ d₂/√((d₂ṽ + d₃)² + 1)`.
    pub fn force_velocity_slope(&self, v: f64) -> f64 {
        D1 * D2 / (D2 * v + D3).hypot(1.0)
    }

    /// `(f_V(ṽ), df_V/dṽ)`.
    pub fn force_velocity_value_slope(&self, v: f64) -> (f64, f64) {
        (self.force_velocity(v), self.force_velocity_slope(v))
    }

    /// Inverse of [`Self::force_velocity`]: `ṽ = (sinh((f_V − d₄)/d₁) − d₃)/d₂`, defined for
    /// every `f_V` (±∞ only on overflow, far outside the muscle's range).
    pub fn force_velocity_inverse(&self, fv: f64) -> f64 {
        (((fv - D4) / D1).sinh() - D3) / D2
    }

    /// Lowest activation (OpenSim's `min_control`, 0 by default).
    pub fn minimum_activation(&self) -> f64 {
        self.minimum_activation
    }

    /// `f_V(1) ≈ 1.794`, the multiplier at `V_max` lengthening (OpenSim documents the curve's
    /// range as [0, 1.794] on its domain [−1, 1]; it keeps growing slowly beyond).
    pub fn max_eccentric_multiplier(&self) -> f64 {
        self.force_velocity(1.0)
    }

    /// Fibre damping `β` (OpenSim `fiber_damping`).
    pub fn fiber_damping(&self) -> f64 {
        self.fiber_damping
    }
}
